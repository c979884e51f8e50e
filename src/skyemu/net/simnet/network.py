"""SimNetwork: the simulated-mode network — link tables, association, and datagrams as timed events.

Every network tick (:meth:`SimNetwork.update`) recomputes the vehicle ↔ base-station link table in one
batched :func:`~skyemu.net.channel.compute_links` call (line of sight on the building grid, shadowing) and
steps the :class:`~skyemu.net.channel.Associator` (events ``attach``, ``handover``, ``coverage_lost``,
``coverage_regained``). Datagrams (:meth:`send`) travel hop by hop:

* vehicle → base station: over the air to the sender's serving station (none: lost, ``not_associated``),
  then over the wired backhaul (``mac.backhaulLatency``) if the destination is another station;
* base station → vehicle: backhaul to the vehicle's serving station, then over the air;
* vehicle → vehicle: direct (ad hoc) when ``adhoc`` is on, else up and down through the stations;
* broadcast: one transmission, every receiver draws its own loss (no ACK, no retry).

An air hop takes the link at the moment it is transmitted: SNR → best-goodput rate and PER for the frame's
length (:func:`~skyemu.net.per.per_table`), then :func:`~skyemu.net.mac.simulate_delivery` draws the
attempts (backoff, retries, ACKs) from the network's seeded generator. Channel access is spatial
(:mod:`skyemu.net.access`, :attr:`SimNetwork.access`): every transmitter has its own queue; it defers to
the attempt on the air of each node it senses and shares the channel with the duty its sensed
neighbours had in the last network tick; hidden transmitters add a collision probability at the receiver
(SINR against ``mac.captureThreshold``) to every attempt's loss. Delivery time = queueing + deferral +
airtime + retries (+ backhaul).
Events run in (time, sequence) order, so a seed gives the same log.

Pure NumPy + the channel library; no import of sim, viewer or cli (the extension wires it into a run).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skyemu.net.access import DEFAULT_CAPTURE_DB, AirtimeModel, channel_domains
from skyemu.net.channel import BuildingGrid, PropagationConfig, Radio
from skyemu.net.linkstate import LinkParams, LinkState
from skyemu.net.mac import UniformStream, attempt_times_s, contention, draw_broadcast, draw_exchange
from skyemu.net.per import per_table, rates_mbit_s
from skyemu.net.transport import BROADCAST, GATEWAY, Address, Callback, Datagram, Timer, Transport, encode

LENGTH_BUCKET = 64  #: frame lengths are rounded up to this many bytes for the PER tables


Emit = Callable[..., None]


@dataclass
class NetParams:
    """Numbers the network needs (from the scenario's ``network`` section, or set directly in tests)."""

    tick_rate_hz: float = 20.0
    threshold_dbm: float = -90.0
    hysteresis_db: float = 3.0
    min_dwell_s: float = 1.0
    retry_limit: int = 7
    backoff: str = "random"
    backhaul_latency_s: float = 0.001
    header_bytes: int = 64
    queue_limit: int = 1000
    adhoc: bool = True
    compat: str | None = None
    shadowing: bool = False
    capture_db: float = DEFAULT_CAPTURE_DB
    #: free-form extras the caller wants in the summary
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class _Msg:
    mid: int
    src: int
    dst: int  # final destination (BROADCAST for broadcasts)
    port: int
    payload: Any
    size: int
    sent_t: float
    hops: list[tuple[str, int, int]]  # ("air" | "wire", tx, rx); rx = BROADCAST for a broadcast hop
    attempts: int = 0
    first_dist_m: float = math.nan
    quiet: bool = False  # a loss goes to the message log and the counters, not to the event log


class SimNetwork(Transport):
    """Discrete-event network in simulation time.

    Args:
        vehicle_names (N), station_names (M), station_pos (M, 3) m (antenna base: the mast top).
        vehicle_radio (N nodes), station_radio (M nodes): channel-library radios.
        config: propagation; grid: building grid for line of sight (None: open field).
        params: :class:`NetParams`; seed: seed (int or SeedSequence) of the loss / backoff / shadowing draws.
        emit: ``emit(kind, **fields)`` for network events (default: kept in :attr:`events`).
        links: a shared :class:`~skyemu.net.linkstate.LinkState` (default: one made from the arguments above;
            :meth:`update` updates it either way).

    Arrays updated every tick (vehicles, (N,)): ``rssi_dbm`` (serving station, or the best one when not
    connected), ``snr_db``, ``serving`` (station index, -1 none), ``connected``, ``rate_mbit_s``,
    ``distance_m`` (to the serving / best station). ``coverage_radius_m`` (M,) per station.
    """

    def __init__(
        self,
        vehicle_names: list[str],
        station_names: list[str],
        station_pos: np.ndarray,
        vehicle_radio: Radio,
        station_radio: Radio,
        config: PropagationConfig | None = None,
        grid: BuildingGrid | None = None,
        params: NetParams | None = None,
        seed: int | np.random.SeedSequence = 0,
        emit: Emit | None = None,
        links: LinkState | None = None,
    ) -> None:
        self.p = params or NetParams()
        self.names = list(vehicle_names) + list(station_names)
        self.n_vehicles = n = len(vehicle_names)
        self.n_stations = m = len(station_names)
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
        s_mac, s_shadow = ss.spawn(2)
        self.rng = np.random.default_rng(s_mac)
        self.uniform = UniformStream(self.rng)
        self.events: list[dict[str, Any]] = []
        self._emit = emit or (lambda kind, **f: self.events.append({"event": kind, **f}))
        self.links = links or LinkState(
            vehicle_names, station_names, station_pos, vehicle_radio, station_radio, config, grid,
            LinkParams(self.p.threshold_dbm, self.p.hysteresis_db, self.p.min_dwell_s, self.p.compat,
                       self.p.shadowing),
            np.random.default_rng(s_shadow), self._emit,
        )  # fmt: skip
        self.mode = self.links.mode
        self.station_pos = self.links.station_pos
        radios = self.links.radio_all
        #: spatial channel access (carrier sense, hidden-terminal collisions, airtime per tick)
        self.access = AirtimeModel(
            radios.cca_dbm, radios.noise_dbm, channel_domains(radios.freq_hz), self.links.rssi_from,
            self.p.capture_db,
        )  # fmt: skip
        self.t = 0.0
        self._heap: list[tuple[float, int, Callable[..., object], tuple]] = []
        self._seq = 0
        self._mid = 0
        self._handlers: dict[int, list[tuple[int | None, Callback]]] = {}
        self._busy = np.zeros(n + m)  #: per transmitter: when its last queued frame leaves the air (s)
        self._pending = np.zeros(n + m, dtype=np.int64)  #: per transmitter: frames queued or on the air
        # statistics
        self.sent = np.zeros(n + m, dtype=np.int64)  # unicast, by sender
        self.broadcasts = np.zeros(n + m, dtype=np.int64)
        self.delivered = np.zeros(n + m, dtype=np.int64)  # by sender, end to end (unicast)
        self.received = np.zeros(n + m, dtype=np.int64)  # by receiver (unicast + broadcast)
        self.lost = np.zeros(n + m, dtype=np.int64)
        self.link_counters: dict[
            tuple[int, int], list[int]
        ] = {}  # (src, dst): sent, delivered, lost, attempts, bytes
        self.latencies: list[float] = []
        #: one row per unicast message (and per broadcast receiver): see :meth:`message_log`
        self.log: list[tuple] = []
        self._inflight: dict[int, _Msg] = {}  #: unicast messages neither delivered nor lost yet
        #: ``tap(t, tx, rx, msg, rate_mbit_s, snr_db, broadcast)`` for every frame a receiver heard (pcap)
        self.tap: Callable[..., None] | None = None

    # ------------------------------------------------------------------------------- link state (views)
    rssi_dbm = property(lambda self: self.links.rssi_dbm, doc="(N,) RSSI to the serving / best station, dBm")
    snr_db = property(lambda self: self.links.snr_db, doc="(N,) SNR to the serving / best station, dB")
    serving = property(lambda self: self.links.serving, doc="(N,) serving station index, -1 none")
    connected = property(lambda self: self.links.connected, doc="(N,) associated to a station")
    rate_mbit_s = property(lambda self: self.links.rate_mbit_s, doc="(N,) rate of a 1500 B frame, Mbit/s")
    distance_m = property(lambda self: self.links.distance_m, doc="(N,) distance to that station, m")
    los = property(lambda self: self.links.los, doc="(N,) line of sight to that station")
    handovers = property(lambda self: self.links.handovers, doc="(N,) handovers so far")
    time_out_s = property(lambda self: self.links.time_out_s, doc="(N,) time out of coverage, s")
    veh_pos = property(lambda self: self.links.veh_pos, doc="(N, 3) positions at the last tick, m")
    coverage_radius_m = property(lambda self: self.links.coverage_radius_m, doc="(M,) coverage radius, m")
    pair_dist = property(lambda self: self.links.pair_dist, doc="(N, M) vehicle-station distances, m")
    radio_all = property(lambda self: self.links.radio_all, doc="radios of every node (vehicles, stations)")

    # ------------------------------------------------------------------------------------ channel
    def update(self, t: float, veh_pos: np.ndarray) -> None:
        """Network tick at time t (s): the link state from vehicle positions (N, 3) m (association, events).

        Events due before t run first; those due exactly at t run after the update (call :meth:`advance`).
        """
        self.advance(t - 1e-9)
        self.links.update(t, veh_pos)
        self.access.tick(t)

    def _positions(self) -> np.ndarray:
        return self.links._positions()

    # ------------------------------------------------------------------------------------ events
    def now(self) -> float:
        """Network clock (s): the time of the event being processed, else of the last advance/update."""
        return self.t

    def _at(self, t: float, fn: Callable[..., object], *args: Any) -> None:
        self._seq += 1
        heapq.heappush(self._heap, (t, self._seq, fn, args))

    def call_later(self, delay_s: float, fn: Callable[[], None]) -> Timer:
        """Run ``fn()`` at now + delay_s (simulation time)."""
        if delay_s < 0:
            raise ValueError(f"delay_s must be >= 0, got {delay_s}")
        handle = Timer()
        self._at(self.t + delay_s, self._timer, handle, fn)
        return handle

    @staticmethod
    def _timer(handle: Timer, fn: Callable[[], None]) -> None:
        if not handle.cancelled:
            fn()

    def next_event_time(self) -> float:
        """Time of the next pending event (inf if none)."""
        return self._heap[0][0] if self._heap else math.inf

    def advance(self, t: float) -> int:
        """Run every event due at or before t (s) in (time, sequence) order; returns how many ran."""
        heap = self._heap
        k = 0
        while heap and heap[0][0] <= t + 1e-12:
            te, _, fn, args = heapq.heappop(heap)
            self.t = max(self.t, te)
            fn(*args)
            k += 1
        self.t = max(self.t, t)
        return k

    # ------------------------------------------------------------------------------------ sending
    def on_receive(self, node: Address, callback: Callback, port: int | None = None) -> None:
        """Register ``callback(datagram)`` for datagrams received by ``node`` (on ``port`` or any)."""
        self._handlers.setdefault(self.index(node), []).append((port, callback))

    def send(
        self,
        src: Address,
        dst: Address,
        payload: Any,
        *,
        port: int = 0,
        size_bytes: int | None = None,
        quiet: bool = False,
    ) -> int:
        """Send a datagram now; returns its id. Loss is recorded (the message log, the counters and an event
        ``message_lost``), never raised; ``quiet`` leaves out the event (high-rate streams such as MAVLink,
        whose every lost datagram would otherwise be one line of ``events.jsonl``)."""
        s, d = self.endpoints(src, dst)
        n = self.n_vehicles
        size = (len(encode(payload)) if size_bytes is None else int(size_bytes)) + self.p.header_bytes
        self._mid += 1
        msg = _Msg(self._mid, s, d, port, payload, size, self.t, [], quiet=quiet)
        if d == BROADCAST:
            self.broadcasts[s] += 1
        else:
            self.sent[s] += 1
            self._inflight[msg.mid] = msg
        if d == GATEWAY:
            if s >= n:
                raise ValueError("GATEWAY is a vehicle's destination; base stations address nodes directly")
            if self.serving[s] < 0:
                return self._lose(msg, "not_associated")
            msg.dst = d = n + int(self.serving[s])
        if d != BROADCAST:
            self._counter(s, d)[0] += 1
        if d == BROADCAST:
            msg.hops = [("air", s, BROADCAST)]
        elif s < n and d < n:
            if self.p.adhoc:
                msg.hops = [("air", s, d)]
            else:
                msg.hops = [("air", s, GATEWAY), ("route", GATEWAY, d)]
        elif s < n:  # vehicle -> station
            msg.hops = [("air", s, GATEWAY), ("wire", GATEWAY, d)]
        elif d < n:  # station -> vehicle
            msg.hops = [("wire", s, GATEWAY), ("air", GATEWAY, d)]
        else:
            msg.hops = [("wire", s, d)]
        self._hop(msg, 0, s)
        return msg.mid

    def _counter(self, s: int, d: int) -> list[int]:
        c = self.link_counters.get((s, d))
        if c is None:
            c = self.link_counters[(s, d)] = [0, 0, 0, 0, 0]
        return c

    def _nearest_station_m(self, msg: _Msg) -> float:
        """Distance (m) of the message's vehicle (sender, else destination) to its nearest station."""
        n = self.n_vehicles
        veh = msg.src if msg.src < n else (msg.dst if 0 <= msg.dst < n else -1)
        if veh < 0 or self.n_stations == 0 or not np.isfinite(self.pair_dist[veh]).any():
            return math.nan
        return float(np.nanmin(self.pair_dist[veh]))

    def _lose(self, msg: _Msg, reason: str) -> int:
        self._inflight.pop(msg.mid, None)
        if math.isnan(msg.first_dist_m) and msg.dst != BROADCAST:  # never on the air (not associated)
            msg.first_dist_m = self._nearest_station_m(msg)
        if msg.dst != BROADCAST:
            self.lost[msg.src] += 1
            if msg.dst >= 0:
                self._counter(msg.src, msg.dst)[2] += 1
        self.log.append((msg.mid, msg.src, msg.dst, msg.port, msg.size, msg.sent_t, math.nan, msg.attempts,
                         reason, msg.first_dist_m, msg.dst == BROADCAST))  # fmt: skip
        if msg.quiet:
            return msg.mid
        self._emit(
            "message_lost", msg=msg.mid, src=self.names[msg.src],
            dst="*" if msg.dst == BROADCAST else (self.names[msg.dst] if msg.dst >= 0 else "gateway"),
            port=msg.port, reason=reason, sent_t=round(msg.sent_t, 6), at=round(self.t, 6),
        )  # fmt: skip
        return msg.mid

    def _resolve(self, msg: _Msg, k: int, at: int) -> tuple[str, int, int] | None:
        """Hop k with GATEWAY replaced by the serving station; None if that vehicle is not associated."""
        kind, tx, rx = msg.hops[k]
        n = self.n_vehicles
        if kind == "route":  # via the destination's serving station (infrastructure vehicle -> vehicle)
            srv = int(self.serving[rx])
            if srv < 0:
                return None
            msg.hops[k + 1 : k + 1] = [("air", n + srv, rx)]
            return ("wire", at, n + srv) if at != n + srv else ("wire", at, at)
        if tx == GATEWAY:
            tx = at
        if rx == GATEWAY:
            veh = tx if kind == "air" else msg.dst
            srv = int(self.serving[veh])
            if srv < 0:
                return None
            rx = n + srv
        return kind, tx, rx

    def _hop(self, msg: _Msg, k: int, at: int) -> None:
        """Start hop k of msg at node ``at`` (now)."""
        if k == len(msg.hops):
            self._arrive(msg, at, self.t)
            return
        hop = self._resolve(msg, k, at)
        if hop is None:
            self._lose(msg, "not_associated")
            return
        kind, tx, rx = hop
        if kind == "wire":
            if tx == rx:
                self._hop(msg, k + 1, rx)
            else:
                self._at(self.t + self.p.backhaul_latency_s, self._hop, msg, k + 1, rx)
            return
        n = self.n_vehicles
        if rx == BROADCAST:
            receivers = np.array(
                [r for r in range(self.n_nodes) if r != tx and (self.p.adhoc or (r < n) != (tx < n))]
            )
        else:
            receivers = np.array([rx])
        if len(receivers) == 0:
            return
        snr, dist = self.links.air(tx, receivers)
        if k == 0 or math.isnan(msg.first_dist_m):
            msg.first_dist_m = float(dist[0]) if rx != BROADCAST else math.nan
        length = LENGTH_BUCKET * max(1, math.ceil(msg.size / LENGTH_BUCKET))
        table = per_table(self.mode, length)
        idx, rate, per = table.lookup(snr)
        rate = np.where(idx >= 0, rate, float(rates_mbit_s(self.mode).min()))
        broadcast = rx == BROADCAST
        if broadcast:  # sent once at the lowest (basic) rate
            low = int(np.argmin(table.rates))
            rate = np.full(len(snr), float(table.rates[low]))
            per = table.per[table.index(snr), low]
        if self._pending[tx] >= self.p.queue_limit:
            self._lose(msg, "queue_full")
            return
        acc = self.access
        start = acc.defer_until(tx, max(self.t, float(self._busy[tx])))
        ok_t, _ = attempt_times_s(self.mode, length, float(rate[0]), broadcast)
        p_coll = acc.collision_probability(tx, receivers, ok_t) if acc.active.size else None
        if p_coll is not None and p_coll.any():  # hidden transmitters: a collided attempt fails like PER
            per = np.where(p_coll > 0, per + p_coll - per * p_coll, per)
        if broadcast:
            ok, busy = self._draw_broadcast(per, length, float(rate[0]))
            attempts = 1
        else:
            good, busy, attempts = self._draw_unicast(float(per[0]), length, float(rate[0]))
            ok = [good]
            msg.attempts += attempts
            if msg.dst >= 0:
                self._counter(msg.src, msg.dst)[3] += attempts
        air = busy
        busy = busy / acc.share(tx)  # the sensed neighbours' share of the channel defers this node
        delay = np.full(len(per), busy)
        self._busy[tx] = start + busy
        acc.transmit(tx, start, start + busy, attempts, air)  # on the air for the last `air` of it
        self._pending[tx] += 1
        self._at(start + busy, self._release, tx, air, attempts)
        if broadcast:
            for r, good, dly, d, sn in zip(receivers, ok, delay, dist, snr, strict=True):
                if good:
                    if self.tap is not None:
                        rt = float(rate[0])
                        self._at(start + float(dly), self._tap, tx, int(r), msg, rt, float(sn), True)
                    self._at(start + float(dly), self._arrive_broadcast, msg, int(r), float(d))
                else:
                    self.log.append((msg.mid, msg.src, int(r), msg.port, msg.size, msg.sent_t, math.nan, 1,
                                     "per", float(d), True))  # fmt: skip
            return
        if ok[0]:
            if self.tap is not None:
                t_rx, rt, sn0 = start + float(delay[0]), float(rate[0]), float(snr[0])
                self._at(t_rx, self._tap, tx, rx, msg, rt, sn0, False)
            self._at(start + float(delay[0]), self._hop, msg, k + 1, rx)
        else:
            self._at(start + float(delay[0]), self._lose, msg, "retries_exhausted")

    def _draw_unicast(self, per: float, length: int, rate: float) -> tuple[bool, float, int]:
        """One unicast exchange (:func:`skyemu.net.mac.draw_exchange`): (delivered, delay s, attempts)."""
        ok_t, fail_t = attempt_times_s(self.mode, length, rate, False)
        cw, slot = contention(self.mode, self.p.retry_limit)
        return draw_exchange(per, ok_t, fail_t, cw, slot, self.uniform, self.p.backoff)

    def _draw_broadcast(self, per: np.ndarray, length: int, rate: float) -> tuple[np.ndarray, float]:
        """One transmission (one backoff), a loss draw per receiver: (delivered (K,), delay s)."""
        ok_t, _ = attempt_times_s(self.mode, length, rate, True)
        cw, slot = contention(self.mode, 1)
        busy = draw_broadcast(ok_t, cw[0], slot, self.uniform, self.p.backoff)
        return np.array([self.uniform() >= p for p in per], dtype=bool), busy

    def _tap(self, tx: int, rx: int, msg: _Msg, rate: float, snr: float, broadcast: bool) -> None:
        assert self.tap is not None
        self.tap(self.t, tx, rx, msg, rate, snr, broadcast)

    def _release(self, node: int, air_s: float, attempts: int) -> None:
        """A frame of ``node`` has left the air: its airtime counts in this tick's duty."""
        self._pending[node] -= 1
        self.access.release(node)
        self.access.offer(node, air_s, attempts)

    def _arrive(self, msg: _Msg, at: int, t: float) -> None:
        self._inflight.pop(msg.mid, None)
        self.delivered[msg.src] += 1
        self.received[at] += 1
        c = self._counter(msg.src, msg.dst)
        c[1] += 1
        c[4] += msg.size
        self.latencies.append(t - msg.sent_t)
        self.log.append((msg.mid, msg.src, msg.dst, msg.port, msg.size, msg.sent_t, t, msg.attempts, "",
                         msg.first_dist_m, False))  # fmt: skip
        dg = Datagram(msg.src, msg.dst, msg.port, msg.payload, msg.size, msg.sent_t, t, msg.mid, msg.attempts)
        self._dispatch(at, dg)

    def _arrive_broadcast(self, msg: _Msg, r: int, dist: float) -> None:
        self.received[r] += 1
        self.log.append((msg.mid, msg.src, r, msg.port, msg.size, msg.sent_t, self.t, 1, "", dist, True))
        dg = Datagram(msg.src, BROADCAST, msg.port, msg.payload, msg.size, msg.sent_t, self.t, msg.mid, 1)
        self._dispatch(r, dg)

    def _dispatch(self, node: int, dg: Datagram) -> None:
        for port, cb in self._handlers.get(node, ()):
            if port is None or port == dg.port:
                cb(dg)

    # ------------------------------------------------------------------------------------ results
    LOG_COLUMNS = ("msg", "src", "dst", "port", "size_bytes", "sent_t", "recv_t", "attempts", "lost_reason",
                   "distance_m", "broadcast")  # fmt: skip

    def message_log(self) -> dict[str, list]:
        """Columns of the message log: one row per unicast message (per receiver for broadcasts).

        Unicast messages still travelling at the time of the call have ``lost_reason`` ``"in_flight"``, so the
        unicast rows add up to ``messages_sent`` of :meth:`stats`.
        """
        rows = list(self.log)
        for m in sorted(self._inflight.values(), key=lambda m: m.mid):
            rows.append((m.mid, m.src, m.dst, m.port, m.size, m.sent_t, math.nan, m.attempts, "in_flight",
                         m.first_dist_m, False))  # fmt: skip
        rows.sort(key=lambda r: (r[0], r[2]))
        cols = list(zip(*rows, strict=True)) if rows else [[] for _ in self.LOG_COLUMNS]
        out = {k: list(v) for k, v in zip(self.LOG_COLUMNS, cols, strict=True)}
        names = self.names
        out["src"] = [names[i] for i in out["src"]]
        out["dst"] = [names[i] if i >= 0 else ("*" if i == BROADCAST else "gateway") for i in out["dst"]]
        return out

    def stats(self) -> dict[str, Any]:
        """Summary: PDR per node and overall, latency percentiles (ms), handovers, time out of coverage."""
        n = self.n_vehicles
        lat = np.asarray(self.latencies) * 1e3
        sent_u = int(self.sent.sum())  # every unicast message, also those lost before having a destination
        deliv_u = int(self.delivered.sum())
        per_node = {}
        for i, name in enumerate(self.names):
            s = int(self.sent[i])
            if s == 0 and self.received[i] == 0 and i >= n:
                continue
            entry: dict[str, Any] = {
                "sent": s,
                "delivered": int(self.delivered[i]),
                "lost": int(self.lost[i]),
                "received": int(self.received[i]),
                "pdr": round(float(self.delivered[i]) / s, 4) if s else None,
            }
            if i < n:
                entry["handovers"] = int(self.handovers[i])
                entry["time_out_of_coverage_s"] = round(float(self.time_out_s[i]), 3)
            per_node[name] = entry
        pct = {f"p{q}": round(float(np.percentile(lat, q)), 4) if lat.size else None for q in (50, 95, 99)}
        return {
            "messages_sent": sent_u,
            "messages_delivered": deliv_u,
            "messages_lost": int(self.lost.sum()),
            "messages_in_flight": len(self._inflight),
            "pdr": round(deliv_u / sent_u, 4) if sent_u else None,
            "latency_ms": pct | {"mean": round(float(lat.mean()), 4) if lat.size else None},
            "handovers": int(self.handovers.sum()),
            "time_out_of_coverage_s": round(float(self.time_out_s.sum()), 3),
            "coverage_radius_m": {
                self.names[n + j]: (round(float(r), 2) if math.isfinite(r) else None)
                for j, r in enumerate(self.coverage_radius_m)
            },
            "nodes": per_node,
        }

    def link_rows(self) -> dict[str, list]:
        """Per-link counters (end-to-end src -> dst): sent, delivered, lost, MAC attempts, bytes delivered."""
        keys = sorted(self.link_counters)
        c = [self.link_counters[k] for k in keys]
        return {
            "src": [self.names[s] for s, _ in keys],
            "dst": [self.names[d] for _, d in keys],
            "sent": [x[0] for x in c],
            "delivered": [x[1] for x in c],
            "lost": [x[2] for x in c],
            "attempts": [x[3] for x in c],
            "bytes_delivered": [x[4] for x in c],
        }
