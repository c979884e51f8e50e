"""Coverage monitor: per-vehicle online flags and callbacks — the fourth scenario's reaction hook.

The original's ``VehicleCommunication.flagOnlineCommunication`` went false when a station's ACK came back
through the backup interface, and never back to true (reference §6.4, §8.2). Here the flag follows the
association (``connected``) at every network tick; with ``sticky=True`` it stays false once lost, as the
original. A behaviour reacts by registering ``on_change(callback)``: ``callback(vehicle_index, online, t)``
— e.g. brake, replan to the truck pad and land (``DronePathPlanning`` of the fourth scenario), or read
:attr:`online` in its update.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


class CoverageMonitor:
    """Online flags (N,) bool of the vehicles, updated from the network's ``connected`` array."""

    def __init__(self, n: int, sticky: bool = False) -> None:
        self.online = np.zeros(n, dtype=bool)
        self.sticky = sticky
        self._seen = np.zeros(n, dtype=bool)
        self._callbacks: list[Callable[[int, bool, float], None]] = []

    def on_change(self, callback: Callable[[int, bool, float], None]) -> None:
        """Call ``callback(vehicle_index, online, t)`` whenever a vehicle's flag changes."""
        self._callbacks.append(callback)

    def update(self, connected: np.ndarray, t: float) -> None:
        """New association state (N,) bool at time t (s)."""
        new = np.asarray(connected, dtype=bool)
        if self.sticky:
            new = new & ~(self._seen & ~self.online)
        changed = np.flatnonzero(new != self.online)
        self._seen |= new
        self.online[:] = new
        for i in changed:
            for cb in self._callbacks:
                cb(int(i), bool(new[i]), t)
