"""``DroneSimpleRoutePlanning``: a looping waypoint route at a set speed with a depth photo every
``photoInterval`` seconds (the original's second-scenario group C, §6.2).

As the original, the *target* runs along the route at ``speed`` (ramping up at ``acceleration``) and turns
to the next waypoint once it is within ``tolerance`` of the current one; the heading turns towards the
direction of travel (``Slerp(…, 5·dt)`` in the original). Unlike the original, the target never runs more
than ``maxLead`` m ahead of a drone that lags behind (heavy drones brake and turn slowly), and the route
can end (``loop: false``): the drone then hovers at the last waypoint (task ``RouteDone``).

Task labels: ``Route`` while flying, ``RouteDone`` at the end. Events: ``waypoint`` (vehicle, index),
``route_done``; photos emit ``photo`` (see :mod:`skyemu.sensors.camera`).
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from skyemu.behaviors.base import Behavior
from skyemu.behaviors.registry import register
from skyemu.scenario.checks import register_check
from skyemu.scenario.errors import Problem
from skyemu.scenario.schema import NonNeg, PosF, Scenario, Strict, Vec3
from skyemu.sensors import checks as _sensor_checks  # noqa: F401  (sensor scenario rules)

YAW_GAIN = 5.0  #: 1/s, heading approach rate towards the direction of travel (the original's Slerp factor)

#: The original's hard-coded routes (§6.2, §6.3; Unity (x, y, z) → ENU (x, z, y)), the defaults of
#: ``waypoints``: group C's looping photo route and group D's route across the city block.
ORIGINAL_ROUTE_C: list[tuple[float, float, float]] = [
    (374.1, 245.6, 40.0), (336.0, 277.5, 40.0), (292.0, 258.4, 10.0), (247.7, 220.1, 30.0),
    (169.6, 243.1, 50.0), (258.0, 359.2, 50.0), (320.9, 306.4, 30.0), (280.6, 258.3, 20.0),
    (336.8, 216.4, 10.0),
]  # fmt: skip
ORIGINAL_ROUTE_D: list[tuple[float, float, float]] = [
    (292.8, 167.6, 70.0), (204.6, 244.2, 40.0), (176.2, 315.6, 20.0), (200.29, 343.35, 20.0),
    (287.8, 291.4, 30.0), (344.0, 242.5, 60.0),
]  # fmt: skip


class RouteParams(Strict):
    """Parameters of ``DroneSimpleRoutePlanning`` (ENU metres, seconds)."""

    waypoints: list[Vec3] = Field(default_factory=lambda: list(ORIGINAL_ROUTE_C), min_length=1)  # ENU m
    speed: PosF = 5.0  # m/s, target speed along the route (original 5)
    acceleration: PosF = 1.5  # m/s², target speed ramp
    tolerance: PosF = 0.5  # m, the target switches to the next waypoint this close (original 0.5)
    maxLead: PosF = 3.0  # m, the target waits when this far ahead of the drone
    loop: bool = True  # start again at the first waypoint after the last (original)
    start: NonNeg = 0.0  # s, simulation time the route starts
    photoInterval: Annotated[float, Field(ge=0)] = 30.0  # s between depth photos (0 = none; original 30)


def heading_step(yaw: float, want: float, dt: float) -> float:
    """Turn ``yaw`` towards ``want`` (rad) by the fraction ``YAW_GAIN·dt`` of the wrapped error."""
    err = (want - yaw + math.pi) % (2 * math.pi) - math.pi
    return yaw + err * min(1.0, YAW_GAIN * dt)


class RouteFollower:
    """Moves one target row along a polyline of waypoints (shared by the route and avoidance behaviours)."""

    def __init__(self, p: RouteParams) -> None:
        self.p = p
        self.wps = np.asarray(p.waypoints, dtype=float)
        self.k = 0  #: index of the waypoint being approached
        self.v = 0.0  #: current target speed, m/s
        self.done = False
        self.passed: list[int] = []  #: waypoints reached since the last call of :meth:`pop_passed`

    @property
    def waypoint(self) -> np.ndarray:
        """The waypoint being approached (3,)."""
        return self.wps[self.k]

    def next_waypoint(self) -> None:
        """Switch to the next waypoint (or finish / loop)."""
        self.passed.append(self.k)
        if self.k + 1 < len(self.wps):
            self.k += 1
        elif self.p.loop:
            self.k = 0
        else:
            self.done = True

    def pop_passed(self) -> list[int]:
        out, self.passed = self.passed, []
        return out

    def advance(self, row: np.ndarray, drone_pos: np.ndarray, dt: float) -> None:
        """Move the target ``row`` (7,: pos, vel, yaw) by one behaviour period ``dt``."""
        p = self.p
        if self.done:
            row[0:3] = self.wps[-1]
            row[3:6] = 0.0
            return
        lead = float(np.linalg.norm(row[0:3] - drone_pos))
        self.v = min(self.v + p.acceleration * dt, p.speed)
        last = not p.loop and self.k == len(self.wps) - 1
        budget = self.v * dt if lead < p.maxLead else 0.0
        moved = np.zeros(3)
        for _ in range(len(self.wps) + 1):  # a step may pass several close waypoints
            delta = self.wps[self.k] - row[0:3]
            dist = float(np.sqrt(delta @ delta))
            if last:
                budget = min(budget, math.sqrt(2 * p.acceleration * dist) * dt)
            if dist <= p.tolerance and not last:
                self.next_waypoint()
                last = not p.loop and self.k == len(self.wps) - 1
                continue
            if dist < 1e-9:
                if last and float(np.linalg.norm(drone_pos - row[0:3])) < max(p.tolerance, 1.0):
                    self.next_waypoint()
                break
            step = min(budget, dist)
            u = delta / dist
            row[0:3] += u * step
            moved += u * step
            budget -= step
            if budget <= 1e-12:
                break
        row[3:6] = moved / dt
        hv = math.hypot(moved[0], moved[1])
        if hv > 1e-6:
            row[6] = heading_step(float(row[6]), math.atan2(moved[1], moved[0]), dt)


@register(
    "DroneSimpleRoutePlanning",
    description="looping waypoint route at a set speed with a depth photo every photoInterval s",
    params=RouteParams,
)
class DroneSimpleRoutePlanning(Behavior):
    """Each drone of the group flies ``waypoints`` (the same list for every drone of the group)."""

    def start(self) -> None:
        from skyemu.sensors.extension import sensors_of  # run-time import: sensors imports sim

        self.p: RouteParams = self.params
        self.followers = [RouteFollower(self.p) for _ in self.idx]
        self.started = False
        self.sensors = sensors_of(self.sim)
        cams = self.sensors.cameras if self.sensors is not None else None
        self.has_cam = [cams is not None and cams.has(int(i)) for i in self.idx]
        self.next_photo = np.full(len(self.idx), math.inf)
        self.sim.set_tasks(self.idx, "StandBy")

    def update(self, t: float, dt: float) -> None:
        p = self.p
        st = self.sim.state
        if not self.started:
            if t < p.start:
                return
            self.started = True
            self.sim.set_tasks(self.idx, "Route")
            if p.photoInterval > 0:
                self.next_photo[:] = t + p.photoInterval
        for j, i in enumerate(self.idx):
            f = self.followers[j]
            was_done = f.done
            f.advance(st.target[i], st.pos_w[i], dt)
            for k in f.pop_passed():
                self.sim.emit("waypoint", vehicle=self.sim.model.names[i], index=k)
            if f.done and not was_done:
                self.sim.set_task(int(i), "RouteDone")
                self.sim.emit("route_done", vehicle=self.sim.model.names[i])
            if t >= self.next_photo[j] - 1e-9:
                self.next_photo[j] += p.photoInterval
                if self.has_cam[j] and self.sensors is not None:
                    self.sensors.capture(int(i))


def _check_route(scn: Scenario) -> tuple[list[Problem], list[Problem]]:
    """Photos need a depth camera (warning)."""
    warnings: list[Problem] = []
    for k, pl in enumerate(scn.players):
        if "DroneSimpleRoutePlanning" in pl.algorithmScripts and not pl.has_depth_camera():
            raw = pl.behaviorParams.get("DroneSimpleRoutePlanning", {})
            if raw.get("photoInterval", 30.0) > 0:
                warnings.append(
                    Problem(
                        f"players[{k}].behaviorParams.DroneSimpleRoutePlanning.photoInterval",
                        "no depth camera on this player (needs a prefab with 'Camera' and "
                        "depthCameraFeatures):"
                        " no photos are taken; set photoInterval to 0 to silence this",
                    )
                )
    return [], warnings


register_check(_check_route)
