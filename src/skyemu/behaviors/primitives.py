"""Target-motion primitives: take-off, go-to and land with the original's trapezoidal speed profile.

The original ``DroneRouthPlanning`` moves the target sphere towards the goal with
``d_dec = v²/(2·dec)``: accelerate (``acc``) while farther than ``d_dec``, else decelerate; the step is
reached when the target is at the goal, its speed is 0 and the drone is within ``tolerance``. These
primitives do the same per vehicle (they run at the behaviour rate, not on the physics hot path) and set the
target's feed-forward velocity so the controller does not lag a moving target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: (acc, dec) m/s² per motion mode, as the original (§6.1 item 9).
PROFILE = {
    "RouthToTarget": (1.5, 3.0),
    "RouthToTargetPickDeliver": (0.5, 0.5),
    "RouthToTargetLand": (2.0, 0.5),
    "RouthToTargetThroughCheckPoint": (1.0, 0.0),
}


@dataclass
class Move:
    """One target motion towards ``goal`` (ENU m) at up to ``vmax`` m/s."""

    goal: np.ndarray
    vmax: float
    mode: str = "RouthToTarget"
    tolerance: float = 0.5
    yaw: float | None = None  #: goal heading, rad (None = keep)


class TargetMover:
    """Moves one vehicle's target row along successive :class:`Move` s with a trapezoidal profile."""

    def __init__(self) -> None:
        self.v = 0.0  #: current target speed, m/s (persists across moves, as the original)
        self.move: Move | None = None

    def set(self, move: Move) -> None:
        """Start a new move (the speed carries over, clamped to the new maximum)."""
        self.move = move
        self.v = min(self.v, move.vmax)

    def step(self, dt: float, target: np.ndarray, drone_pos: np.ndarray) -> bool:
        """Advance ``target`` (a (7,) row: pos, vel, yaw) by ``dt``; True once the move is reached."""
        mv = self.move
        if mv is None:
            return True
        acc, dec = PROFILE[mv.mode]
        delta = mv.goal - target[0:3]
        dist = float(np.sqrt(delta @ delta))
        if dec > 0:
            d_dec = self.v * self.v / (2 * dec)
            self.v = min(self.v + acc * dt, mv.vmax) if dist > d_dec else max(self.v - dec * dt, 0.0)
            # never overshoot: the speed that stops exactly at the goal
            self.v = min(self.v, math.sqrt(2 * dec * dist))
        else:
            self.v = min(self.v + acc * dt, mv.vmax)
        stepd = min(self.v * dt, dist)
        if dist > 1e-9:
            u = delta / dist
            target[0:3] += u * stepd
            target[3:6] = u * (stepd / dt)
        else:
            target[3:6] = 0.0
        if mv.yaw is not None:
            err = (mv.yaw - target[6] + math.pi) % (2 * math.pi) - math.pi
            target[6] += err * min(1.0, 2.0 * dt)
        at_goal = dist - stepd < 0.02
        err_drone = float(np.linalg.norm(mv.goal - drone_pos))
        if mv.mode == "RouthToTargetThroughCheckPoint":  # passed at speed
            return at_goal and err_drone < mv.tolerance
        if at_goal:  # arrived: the target stops on the goal
            target[0:3] = mv.goal
            target[3:6] = 0.0
            self.v = 0.0
        return at_goal and err_drone < mv.tolerance
