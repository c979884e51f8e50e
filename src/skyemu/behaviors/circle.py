"""``CircleTarget``: targets climb, then fly horizontal circles (batched over the group)."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.behaviors.base import Behavior
from skyemu.behaviors.registry import register
from skyemu.scenario.schema import CircleTargetParams

CLIMB_RATE = 3.0  #: m/s of the target while climbing to the circle altitude
RAMP_TILT_SHARE = (
    0.3  #: the speed ramps up at this share of the drone's tilt-limited acceleration g·tan(tilt)
)


@register("CircleTarget", description="climb, then fly a horizontal circle", params=CircleTargetParams)
class CircleTarget(Behavior):
    """Each target climbs at 3 m/s to ``altitude`` above its start, while going round a circle of ``radius``
    at ``speed`` (the start point lies on the circle; the centre is ``radius`` m west of it unless given).

    The target's speed ramps up from 0 at 0.3·g·tan(maximumTiltAngle) of its drone (so the ramp plus the
    centripetal acceleration stay within what the drone can fly), and the target carries its velocity and
    acceleration as feed-forward.
    """

    def start(self) -> None:
        p: CircleTargetParams = self.params
        self.p = p
        start = self.sim.state.target[self.idx, 0:3].copy()
        self.start_pos = start
        if p.center is not None:
            self.center = np.tile(np.array([p.center[0], p.center[1]]), (len(self.idx), 1))
        else:
            self.center = start[:, 0:2] - np.array([p.radius, 0.0])
        d = start[:, 0:2] - self.center
        self.theta = np.arctan2(d[:, 1], d[:, 0])
        self.r = np.hypot(d[:, 0], d[:, 1])
        self.r[self.r < 1e-6] = p.radius
        self.v = np.zeros(len(self.idx))  #: current target speed, m/s
        model = self.sim.model
        g = self.sim.scenario.physics.gravity
        tilt = np.array(
            [model.airframes[i].max_tilt if i < model.n_drones else math.radians(30.0) for i in self.idx]
        )
        self.a_ramp = RAMP_TILT_SHARE * g * np.tan(tilt)  #: m/s², tangential ramp
        self.t0: float | None = None
        self.sim.set_tasks(self.idx, "Circle")

    def update(self, t: float, dt: float) -> None:
        if self.t0 is None:
            self.t0 = t
        climb = min(self.p.altitude, CLIMB_RATE * (t - self.t0))
        _circle_step(
            self.idx,
            self.center,
            self.r,
            self.theta,
            self.v,
            self.a_ramp,
            self.start_pos,
            float(self.p.speed),
            float(dt),
            float(climb),
            CLIMB_RATE if climb < self.p.altitude else 0.0,
            self.sim.state.target,
        )


@nb.njit(cache=True)
def _circle_step(
    idx: np.ndarray,
    center: np.ndarray,
    r: np.ndarray,
    theta: np.ndarray,
    v: np.ndarray,
    a_ramp: np.ndarray,
    start: np.ndarray,
    speed: float,
    dt: float,
    climb: float,
    climb_rate: float,
    tg: np.ndarray,
) -> None:
    """Advance every circle by ``dt`` s and write its target rows (one compiled call: no NumPy temporaries
    per behaviour tick, which cost ~40 µs for a group of one).

    Args:
        idx: (K,) vehicle rows of the group. center (K, 2) m, r (K,) m: circles. theta (K,) rad, v (K,) m/s:
            phase and target speed (updated). a_ramp (K,) m/s²: speed ramp. start (K, 3) m: start points.
        speed: m/s cruise. climb: m above the start now; climb_rate: its rate, m/s. tg: (N, 10) targets.
    """
    for j in range(idx.shape[0]):
        i = idx[j]
        v0 = v[j]
        v1 = min(v0 + a_ramp[j] * dt, speed)
        a_t = (v1 - v0) / dt if dt > 0 else 0.0
        th = theta[j] + 0.5 * (v0 + v1) / r[j] * dt
        theta[j] = th
        v[j] = v1
        c, s = math.cos(th), math.sin(th)
        tg[i, 0] = center[j, 0] + r[j] * c
        tg[i, 1] = center[j, 1] + r[j] * s
        tg[i, 2] = start[j, 2] + climb
        tg[i, 3] = -v1 * s
        tg[i, 4] = v1 * c
        tg[i, 5] = climb_rate
        ac = v1 * v1 / r[j]  # centripetal, m/s²
        tg[i, 7] = -ac * c - a_t * s  # feed-forward acceleration, m/s²
        tg[i, 8] = -ac * s + a_t * c
        tg[i, 9] = 0.0
        tg[i, 6] = th + math.pi / 2  # face along the circle
