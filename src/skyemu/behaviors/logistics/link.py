"""Mission delivery interface between the logistics centre and the drones, and its in-process default.

The centre hands a mission to drone ``i`` only through its link's ``send(i, mission)``; the link
delivers it by calling the callback the drone registered with ``on_receive(i, callback)``. Drones report with
``report(i, status)``; the link calls every callback registered with ``on_status(callback)``. Missions and
statuses are JSON-able dicts shaped like the original's messages (``MissionInfo.Mission``, ``DroneInfo``).

:class:`InProcessLink` delivers instantly (as the original's in-Unity delegates). An extension implementing
:class:`~skyemu.ext.contracts.MissionLinkProvider` (the network: delay, loss) provides a link backed by the
radio; the logistics extension uses this one only when no extension does.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

MissionCallback = Callable[[dict[str, Any]], None]
StatusCallback = Callable[[int, dict[str, Any]], None]


class InProcessLink:
    """Instant, lossless delivery; messages are copied through JSON (as if serialised on a wire)."""

    def __init__(self) -> None:
        self._receivers: dict[int, MissionCallback] = {}
        self._status: list[StatusCallback] = []
        self.sent = 0  #: missions sent
        self.reports = 0  #: status reports delivered

    def send(self, drone_index: int, mission: dict[str, Any]) -> None:
        """Deliver ``mission`` to drone ``drone_index`` (dropped if it registered no receiver)."""
        self.sent += 1
        cb = self._receivers.get(drone_index)
        if cb is not None:
            cb(json.loads(json.dumps(mission)))

    def on_receive(self, drone_index: int, callback: MissionCallback) -> None:
        """Register drone ``drone_index``'s mission receiver (one per drone; a new one replaces it)."""
        self._receivers[drone_index] = callback

    def report(self, drone_index: int, status: dict[str, Any]) -> None:
        """Deliver a status report of drone ``drone_index`` to every status listener."""
        self.reports += 1
        msg = json.loads(json.dumps(status))
        for cb in self._status:
            cb(drone_index, msg)

    def on_status(self, callback: StatusCallback) -> None:
        """Register ``callback(drone_index, status)`` for every status report."""
        self._status.append(callback)
