"""Missions over the network: logistics centre (at a base station) ↔ drones, acknowledged and retransmitted.

:class:`NetworkMissionLink` is the mission link the network extension provides
(:class:`~skyemu.ext.contracts.MissionLinkProvider`). Its interface
(:class:`~skyemu.ext.contracts.MissionLink`, shared with the logistics package's in-process link):

* ``send(drone_index, mission: dict)`` — the centre hands a mission to a drone. The mission travels as a
  datagram (port :data:`PORT_MISSION`) through the drone's serving station; the drone acknowledges every copy
  (port :data:`PORT_ACK`); the centre retransmits every ``ack_timeout`` s until acknowledged, at most
  ``max_attempts`` times. A drone out of coverage gets the mission late (when it is back) or never.
* ``on_receive(drone_index, callback)`` — ``callback(mission)`` runs once per mission, when it reaches the
  drone (duplicates are dropped).
* ``report(drone_index, status: dict)`` — the drone reports an event (mission status change); sent reliably
  the same way (port :data:`PORT_STATUS_EVENT`); the drone also sends its periodic report right away. A new
  report with the same mission id and status (and no other reason) as one still unacknowledged replaces it
  (the centre needs the newest copy once, not every copy), so a drone out of coverage keeps at most one
  retransmitting transfer per distinct status instead of one per periodic report.
* ``on_status(callback)`` — ``callback(drone_index, status)`` runs once per reported status, when it reaches
  the centre.

Events: ``mission_sent``, ``mission_received`` (latency, attempts), ``mission_acked``,
``mission_undeliverable``, ``status_received``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from skyemu.net.transport import Datagram, Timer, Transport

PORT_STATUS = 5005
PORT_MISSION = 5006
PORT_ACK = 5007
PORT_STATUS_EVENT = 5008

Emit = Callable[..., None]


class _Reliable:
    """Retransmit a payload every ``timeout`` s until ``acked`` (at most ``max_attempts`` sends)."""

    def __init__(self, link: NetworkMissionLink, src: int, dst: int, port: int, body: dict, on_fail) -> None:
        self.link, self.src, self.dst, self.port, self.body = link, src, dst, port, body
        self.attempts = 0
        self.acked = False
        self.on_fail = on_fail
        self.timer: Timer | None = None
        self.first_t = link.transport.now()
        self._send()

    def _send(self) -> None:
        if self.acked:
            return
        if self.attempts >= self.link.max_attempts:
            self.on_fail(self)
            return
        self.attempts += 1
        self.body["attempt"] = self.attempts
        self.link.transport.send(self.src, self.dst, self.body, port=self.port)
        self.timer = self.link.transport.call_later(self.link.ack_timeout, self._send)

    def ack(self) -> None:
        self.acked = True
        if self.timer is not None:
            self.timer.cancel()


class NetworkMissionLink:
    """Mission link over a :class:`~skyemu.net.transport.Transport`.

    Args:
        transport: the network; centre: node index of the centre's base station (None: no station, so
        nothing is ever delivered); drones: vehicle indices that take missions; ack_timeout (s),
        max_attempts: retransmission; emit: event sink ``emit(kind, **fields)``; names: vehicle names.
        on_mission_arrived: optional ``fn(drone_index)`` (e.g. send a status report at once).
    """

    def __init__(
        self,
        transport: Transport,
        centre: int | None,
        drones: list[int],
        *,
        ack_timeout: float = 1.0,
        max_attempts: int = 60,
        emit: Emit | None = None,
        on_mission_arrived: Callable[[int], None] | None = None,
    ) -> None:
        self.transport = transport
        self.centre = centre
        self.drones = list(drones)
        self.ack_timeout = ack_timeout
        self.max_attempts = max_attempts
        self.emit = emit or (lambda kind, **f: None)
        self.on_mission_arrived = on_mission_arrived
        self._seq = 0
        self._out: dict[int, _Reliable] = {}  # seq -> pending transfer (both directions)
        self._seen: dict[int, set[int]] = {}  # receiver node -> seqs already delivered
        self._mission_cb: dict[int, list[Callable[[dict], None]]] = {}
        self._status_cb: list[Callable[[int, dict], None]] = []
        self._report_cb: list[Callable[[int, dict], None]] = []
        self._status_out: dict[tuple[int, Any, Any, Any], int] = {}  # (drone, mission, status, reason) -> seq
        self.statuses_superseded = 0
        self.missions_sent = 0
        self.missions_received = 0
        self.missions_undeliverable = 0
        self.statuses_received = 0
        self.latencies_s: list[float] = []
        for i in self.drones:
            transport.on_receive(i, self._drone_rx)
        if centre is not None:
            transport.on_receive(centre, self._centre_rx)

    # ---- the interface logistics uses -------------------------------------------------------------
    def send(self, drone_index: int, mission: dict[str, Any]) -> None:
        """Hand ``mission`` to drone ``drone_index`` over the network (reliably, possibly late)."""
        self._seq += 1
        self.missions_sent += 1
        mid = mission.get("missionId") if isinstance(mission, dict) else None
        name = self.transport.names[drone_index]
        self.emit("mission_sent", vehicle=name, mission=mid, seq=self._seq)
        if self.centre is None:
            self._fail_mission(None, drone_index, mid)
            return
        body = {"seq": self._seq, "sent_t": self.transport.now(), "mission": mission}
        self._out[self._seq] = _Reliable(
            self,
            self.centre,
            drone_index,
            PORT_MISSION,
            body,
            lambda r: self._fail_mission(r, drone_index, mid),
        )

    def on_receive(self, drone_index: int, callback: Callable[[dict[str, Any]], None]) -> None:
        """Run ``callback(mission)`` when a mission reaches drone ``drone_index`` (once per mission); one
        receiver per drone, a new one replaces the previous (as the in-process link)."""
        self._mission_cb[int(drone_index)] = [callback]

    def report(self, drone_index: int, status: dict[str, Any]) -> None:
        """Drone ``drone_index`` reports a status event to the centre (reliably); then the
        :meth:`on_report` listeners see it (on the drone's side)."""
        if self.centre is not None:
            self._send_report(int(drone_index), status)
        for cb in self._report_cb:
            cb(int(drone_index), status)

    def _send_report(self, drone_index: int, status: dict[str, Any]) -> None:
        assert self.centre is not None
        key = (drone_index, status.get("missionId"), status.get("missionStatus"), status.get("reason"))
        old = self._status_out.pop(key, None)
        if old is not None and old in self._out:  # still unacknowledged: the fresher copy replaces it
            self._out.pop(old).ack()
            self.statuses_superseded += 1
        self._seq += 1
        self._status_out[key] = self._seq
        body = {"seq": self._seq, "sent_t": self.transport.now(), "status": status}
        name = self.transport.names[drone_index]
        self._out[self._seq] = _Reliable(
            self, drone_index, self.centre, PORT_STATUS_EVENT, body,
            lambda r: self.emit("status_undeliverable", vehicle=name, seq=r.body["seq"]),
        )  # fmt: skip

    def on_status(self, callback: Callable[[int, dict[str, Any]], None]) -> None:
        """Run ``callback(drone_index, status)`` when a reported status reaches the centre (once each)."""
        self._status_cb.append(callback)

    def on_report(self, callback: Callable[[int, dict[str, Any]], None]) -> None:
        """Run ``callback(drone_index, status)`` on the drone's side after each report is sent."""
        self._report_cb.append(callback)

    # ---- protocol ---------------------------------------------------------------------------------
    def _fail_mission(self, r: _Reliable | None, drone_index: int, mid: Any) -> None:
        self.missions_undeliverable += 1
        if r is not None:
            self._out.pop(r.body["seq"], None)
        self.emit(
            "mission_undeliverable", vehicle=self.transport.names[drone_index], mission=mid,
            attempts=0 if r is None else r.attempts,
        )  # fmt: skip

    def _first_time(self, node: int, seq: int) -> bool:
        seen = self._seen.setdefault(node, set())
        if seq in seen:
            return False
        seen.add(seq)
        return True

    def _drone_rx(self, dg: Datagram) -> None:
        body = dg.payload
        if dg.port == PORT_MISSION:
            seq = body["seq"]
            self.transport.send(dg.dst, dg.src, {"ack": seq}, port=PORT_ACK)
            if not self._first_time(dg.dst, seq):
                return
            self.missions_received += 1
            latency = dg.recv_t - body["sent_t"]
            self.latencies_s.append(latency)
            mission = body["mission"]
            self.emit(
                "mission_received", vehicle=self.transport.names[dg.dst],
                mission=mission.get("missionId") if isinstance(mission, dict) else None,
                latency_s=round(latency, 6), attempts=body["attempt"],
            )  # fmt: skip
            for cb in self._mission_cb.get(dg.dst, ()):
                cb(mission)
            if self.on_mission_arrived is not None:
                self.on_mission_arrived(dg.dst)
        elif dg.port == PORT_ACK:
            r = self._out.pop(body["ack"], None)
            if r is not None:
                r.ack()

    def _centre_rx(self, dg: Datagram) -> None:
        body = dg.payload
        if dg.port == PORT_STATUS_EVENT:
            seq = body["seq"]
            self.transport.send(dg.dst, dg.src, {"ack": seq}, port=PORT_ACK)
            if not self._first_time(dg.dst, seq):
                return
            self.statuses_received += 1
            self.emit("status_received", vehicle=self.transport.names[dg.src], seq=seq)
            for cb in self._status_cb:
                cb(dg.src, body["status"])
        elif dg.port == PORT_ACK:
            r = self._out.pop(body["ack"], None)
            if r is not None:
                r.ack()
                self.emit("mission_acked", vehicle=self.transport.names[dg.src], seq=body["ack"],
                          attempts=r.attempts)  # fmt: skip

    def summary(self) -> dict[str, Any]:
        """Counters and mission latency (s)."""
        import numpy as np

        lat = np.asarray(self.latencies_s)
        return {
            "missions_sent": self.missions_sent,
            "missions_received": self.missions_received,
            "missions_undeliverable": self.missions_undeliverable,
            "statuses_received": self.statuses_received,
            "statuses_superseded": self.statuses_superseded,
            "mission_latency_s": {
                "p50": round(float(np.percentile(lat, 50)), 6) if lat.size else None,
                "max": round(float(lat.max()), 6) if lat.size else None,
            },
        }
