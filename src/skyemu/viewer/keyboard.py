"""Driving a drone's target from the browser: keys (as the original ``MoveDroneFromKeyboard``) and a gizmo.

Keys (chosen not to clash with viser's camera keys W/A/S/D/Q/E and the arrows):

====  ==========================================  ====  ===============================
 U    forward (along the target's heading)         O     up
 J    back                                          L     down
 H    left                                          Y     yaw left (counter-clockwise)
 K    right                                         I     yaw right (clockwise)
====  ==========================================  ====  ===============================

Each press moves the target by :data:`STEP_S` of motion (0.5 m, 10°), released smoothly at the original's
rates (5 m/s, 100 °/s); a held key (auto-repeat) therefore moves the target continuously at those rates.

**Ownership.** Only drones whose scenario entry lists ``MoveDroneFromKeyboard`` in ``dynamicScripts`` can
be driven. On the first key press (or gizmo drag) for a drone, the viewer takes its target over:
``sim.state.manual[i]`` becomes True, the task label becomes ``Manual`` (an event ``manual_control``), and
the run loop keeps every target-moving behaviour (``moves_target``) off that vehicle's target (see
``Simulation._stage_behaviors``).
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

SPEED_M_S = 5.0  #: target speed while a key is held (the original's)
YAW_RATE_DEG_S = 100.0  #: target yaw rate while a key is held (the original's)
STEP_S = 0.1  #: one press moves the target by this much motion time
SCRIPT = "MoveDroneFromKeyboard"
MANUAL_TASK = "Manual"

#: key -> (axis, sign); axes 0 forward, 1 left, 2 up (m), 3 yaw (rad)
KEYS: dict[str, tuple[int, int]] = {
    "U": (0, 1),
    "J": (0, -1),
    "H": (1, 1),
    "K": (1, -1),
    "O": (2, 1),
    "L": (2, -1),
    "Y": (3, 1),
    "I": (3, -1),
}
KEY_HELP = {
    "U": "forward",
    "J": "back",
    "H": "left",
    "K": "right",
    "O": "up",
    "L": "down",
    "Y": "yaw left",
    "I": "yaw right",
}


class TargetDriver:
    """Applies key presses and gizmo poses to targets, on the simulation thread at the behaviour rate.

    :meth:`press` and :meth:`set_pose` may be called from any thread (they only queue).
    """

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        model = sim.model
        n = model.n
        self.allowed = np.zeros(n, dtype=bool)
        for i in range(model.n_drones):
            self.allowed[i] = SCRIPT in (getattr(model.player(i), "dynamicScripts", None) or [])
        self.manual = sim.state.manual  #: (N,) bool, shared with the run loop
        self.pending = np.zeros((n, 4))  #: motion still to release: forward, left, up (m), yaw (rad)
        self.step = np.array([SPEED_M_S * STEP_S] * 3 + [math.radians(YAW_RATE_DEG_S) * STEP_S])
        self.rate = np.array([SPEED_M_S] * 3 + [math.radians(YAW_RATE_DEG_S)])
        self.queue: deque[tuple[Any, ...]] = deque()
        self.presses = 0
        self.dt = sim.behavior_every * sim.dt
        sim.fill("viewer_input", self.apply)

    # ------------------------------------------------------------------------------ any thread
    def press(self, i: int, key: str) -> None:
        """Queue a key press for vehicle ``i`` (ignored unless it may be driven)."""
        if key in KEYS and 0 <= i < len(self.allowed) and self.allowed[i]:
            self.queue.append(("key", i, key))

    def set_pose(self, i: int, pos: np.ndarray, yaw: float) -> None:
        """Queue a target pose (gizmo) for vehicle ``i``."""
        if 0 <= i < len(self.allowed) and self.allowed[i]:
            self.queue.append(("pose", i, np.asarray(pos, float).copy(), float(yaw)))

    # --------------------------------------------------------------------------- sim thread
    def apply(self) -> None:
        """Drain queued input; release pending motion of manual targets (stage at the behaviour rate)."""
        q = self.queue
        if not q and not self.pending.any():
            return
        tgt = self.sim.state.target
        while q:
            item = q.popleft()
            i = item[1]
            self._take(i)
            if item[0] == "key":
                axis, sign = KEYS[item[2]]
                self.presses += 1
                if abs(self.pending[i, axis]) < self.step[axis]:  # coalesce auto-repeat to the hold rate
                    self.pending[i, axis] += sign * self.step[axis]
            else:
                tgt[i, 0:3] = item[2]
                tgt[i, 3:6] = 0.0
                tgt[i, 6] = item[3]
                self.pending[i] = 0.0
        rows = np.nonzero(self.pending.any(axis=1))[0]
        if rows.size == 0:
            return
        p = self.pending[rows]
        d = np.sign(p) * np.minimum(np.abs(p), self.rate * self.dt)
        self.pending[rows] = p - d
        self.pending[np.abs(self.pending) < 1e-9] = 0.0
        yaw = tgt[rows, 6]
        c, s = np.cos(yaw), np.sin(yaw)
        dx = c * d[:, 0] - s * d[:, 1]
        dy = s * d[:, 0] + c * d[:, 1]
        tgt[rows, 0] += dx
        tgt[rows, 1] += dy
        tgt[rows, 2] += d[:, 2]
        tgt[rows, 3] = dx / self.dt
        tgt[rows, 4] = dy / self.dt
        tgt[rows, 5] = d[:, 2] / self.dt
        tgt[rows, 6] += d[:, 3]
        done = rows[~self.pending[rows].any(axis=1)]
        tgt[done, 3:6] = 0.0

    def _take(self, i: int) -> None:
        """Give vehicle ``i``'s target to the human."""
        if self.manual[i]:
            return
        sim = self.sim
        self.manual[i] = True
        sim.state.target[i, 3:6] = 0.0
        sim.state.target[i, 7:10] = 0.0  # no acceleration feed-forward left from a behaviour
        sim.set_task(i, MANUAL_TASK)
        sim.emit("manual_control", vehicle=sim.model.names[i], by="viewer")
