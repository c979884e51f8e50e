"""Periodic status reports: every vehicle tells its serving base station where it is and what it does.

The report is the original system's ``DroneInfo`` (§6.1 item 6 of the reference), positions in ENU:
``latitude`` = y (north, m), ``longitude`` = x (east, m), ``altitude`` = z (m), ``azimuth`` = heading (deg),
plus ``t`` (simulation s). Sent every ``interval`` s (first after ``first_in_s``) and on demand
(:meth:`StatusReporter.report_now`, e.g. when a mission arrives). Reports are unreliable datagrams: a lost
one is replaced by the next.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from skyemu.net.transport import GATEWAY, Datagram, Transport

PORT_STATUS = 5005


class StatusReporter:
    """Status reports of vehicles ``nodes`` to their serving station, received by the centre station.

    Args:
        transport: the network; nodes: vehicle node indices that report; centre: node index of the
        station that hosts the logistics centre (every station forwards to it over the backhaul).
        status_fn: ``status_fn(i) -> dict`` the current report of vehicle i; interval: s.
    """

    def __init__(
        self,
        transport: Transport,
        nodes: list[int],
        centre: int | None,
        status_fn: Callable[[int], dict[str, Any]],
        interval: float = 5.0,
        first_in_s: float = 0.0,
    ) -> None:
        self.transport = transport
        self.nodes = list(nodes)
        self.centre = centre
        self.status_fn = status_fn
        self.interval = interval
        self.sent = 0
        self.received: dict[int, dict[str, Any]] = {}  #: latest report per vehicle at the centre
        self.received_count = 0
        self._listeners: list[Callable[[int, dict[str, Any]], None]] = []
        for i in self.nodes:
            transport.call_every(interval, lambda i=i: self.report_now(i), first_in_s=first_in_s + 1e-3 * i)
        if centre is not None:
            transport.on_receive(centre, self._at_centre, PORT_STATUS)

    def on_report(self, callback: Callable[[int, dict[str, Any]], None]) -> None:
        """Call ``callback(vehicle_index, report)`` for every periodic report reaching the centre."""
        self._listeners.append(callback)

    def report_now(self, i: int) -> None:
        """Send vehicle i's report now (over the air to its serving station, then the backhaul)."""
        self.sent += 1
        dst = GATEWAY if self.centre is None else self.centre
        self.transport.send(i, dst, self.status_fn(i), port=PORT_STATUS)

    def _at_centre(self, dg: Datagram) -> None:
        self.received[dg.src] = dg.payload
        self.received_count += 1
        for cb in self._listeners:
            cb(dg.src, dg.payload)
