"""Route following with LiDAR obstacle avoidance: the original rule and a vector-field-histogram planner.

``DroneObstacleAvoidance`` (alias ``DroneSimpleRoutePlanningAndObstacleAvoidance``, the original's group D,
§6.3): the route of :mod:`skyemu.behaviors.route`; whenever the latest scan has a return closer than
``avoidDistance`` (10 m) in front of the target's heading, the target slides to its right at
``slideSpeed`` (10 m/s) and the route is suspended — the original rule, kept as the baseline.

``DroneVFHAvoidance``: a VFH+-style reactive planner (Borenstein & Koren 1991; Ulrich & Borenstein 1998)
made for heavy, slowly braking multirotors. Each behaviour tick it

1. takes the LiDAR returns within a vertical band around the drone, as horizontal points;
2. computes, for ``bins`` candidate headings, the *free distance*: how far a disc of radius
   ``safetyRadius`` can travel along that heading before touching a return (the enlarged-obstacle polar
   histogram of VFH+, exact for a disc);
3. uses a look-ahead that grows with speed — reaction distance ``v·reactionTime`` plus braking distance
   ``v²/(2·a_brake)``, with ``a_brake = brakeFraction·g·tan(maximumTiltAngle)`` — and keeps the headings
   whose free distance covers it (or reaches the waypoint);
4. picks the admissible heading closest to the waypoint direction (with a penalty for changing the previous
   choice, against dithering), and the speed that can still stop within its free distance;
5. commands it as a velocity (feed-forward) with the target just ahead of the drone, climbing or descending
   along the route's altitude profile.

If no heading is admissible the drone brakes and turns towards the freest one. Task labels: ``Route``,
``Avoid`` (heading off the waypoint direction or slowed by obstacles), ``RouteDone``; ``avoid`` events mark
the start of each avoidance manoeuvre.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from skyemu.behaviors.base import Behavior
from skyemu.behaviors.registry import register
from skyemu.behaviors.route import ORIGINAL_ROUTE_D, RouteFollower, RouteParams, heading_step
from skyemu.scenario.checks import register_check
from skyemu.scenario.errors import Problem
from skyemu.scenario.schema import PosF, Scenario, Vec3

AVOIDERS = ("DroneObstacleAvoidance", "DroneSimpleRoutePlanningAndObstacleAvoidance", "DroneVFHAvoidance")


class OriginalAvoidanceParams(RouteParams):
    """Parameters of ``DroneObstacleAvoidance``: the route plus the original rule's two constants."""

    waypoints: list[Vec3] = Field(default_factory=lambda: list(ORIGINAL_ROUTE_D), min_length=1)
    photoInterval: Annotated[float, Field(ge=0)] = 0.0  # no photos by default
    avoidDistance: PosF = 10.0  # m, a return this close in front triggers the slide (original 10)
    slideSpeed: PosF = 10.0  # m/s, speed of the target's slide to the right (original 10)


class VFHParams(RouteParams):
    """Parameters of ``DroneVFHAvoidance``."""

    waypoints: list[Vec3] = Field(default_factory=lambda: list(ORIGINAL_ROUTE_D), min_length=1)
    photoInterval: Annotated[float, Field(ge=0)] = 0.0
    safetyRadius: PosF = 3.0  # m, clearance kept from every return (drone half-size + margin)
    reactionTime: PosF = 1.5  # s, look-ahead reaction distance = v · this
    brakeFraction: Annotated[float, Field(gt=0, le=1)] = 0.5  # share of g·tan(tilt) planned for braking
    minLookAhead: PosF = 6.0  # m, look-ahead at standstill
    bins: Annotated[int, Field(ge=8, le=720)] = 72  # candidate headings (5° apart)
    verticalBand: PosF = 3.0  # m, returns within ± this of the drone's height count as obstacles
    arrivalRadius: PosF = 2.0  # m, the drone passes a waypoint this close (horizontally)
    changePenalty: Annotated[float, Field(ge=0)] = 0.5  # weight of turning away from the previous choice


def free_distance(pts: np.ndarray, dirs: np.ndarray, radius: float) -> np.ndarray:
    """How far a disc of ``radius`` can move from the origin along each unit direction ``dirs`` (B, 2)
    before touching any point of ``pts`` (P, 2): (B,) m (inf: never). 0 if it already touches."""
    if len(pts) == 0:
        return np.full(len(dirs), np.inf)
    along = dirs @ pts.T  # (B, P)
    lat = dirs[:, 0:1] * pts[None, :, 1] - dirs[:, 1:2] * pts[None, :, 0]
    r2 = radius * radius
    hit = (np.abs(lat) < radius) & (along > -radius)
    d = np.where(hit, along - np.sqrt(np.maximum(r2 - lat * lat, 0.0)), np.inf)
    return np.maximum(d.min(axis=1), 0.0)


def _angle(a: np.ndarray | float, b: float) -> np.ndarray | float:
    return np.abs((np.asarray(a) - b + np.pi) % (2 * np.pi) - np.pi)


class _AvoidBase(Behavior):
    """Shared set-up: route followers, the LiDAR, tasks and events."""

    def start(self) -> None:
        from skyemu.sensors.extension import sensors_of  # run-time import: sensors imports sim

        self.p = self.params
        self.followers = [RouteFollower(self.p) for _ in self.idx]
        sensors = sensors_of(self.sim)
        self.lidar = sensors.lidar if sensors is not None else None
        self.started = False
        self.avoiding = np.zeros(len(self.idx), dtype=np.bool_)
        self.n_avoid = np.zeros(len(self.idx), dtype=np.int64)
        self.sim.set_tasks(self.idx, "StandBy")

    def _scan_pts(self, i: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Finite returns of vehicle ``i``'s latest scan: world points (P, 3) and distances (P,)."""
        if self.lidar is None or i not in self.lidar.slot:
            return None
        sc = self.lidar.scan(i)
        ok = np.isfinite(sc["dist"])
        return sc["hit_w"][ok], sc["dist"][ok]

    def _mark(self, j: int, i: int, avoiding: bool, **info: float) -> None:
        if avoiding and not self.avoiding[j]:
            self.n_avoid[j] += 1
            self.sim.emit("avoid", vehicle=self.sim.model.names[i], **info)
        if avoiding != self.avoiding[j] and not self.followers[j].done:
            self.sim.set_task(i, "Avoid" if avoiding else "Route")
        self.avoiding[j] = avoiding

    def _events(self, j: int, i: int, was_done: bool) -> None:
        f = self.followers[j]
        for k in f.pop_passed():
            self.sim.emit("waypoint", vehicle=self.sim.model.names[i], index=k)
        if f.done and not was_done:
            self.sim.set_task(i, "RouteDone")
            self.sim.emit("route_done", vehicle=self.sim.model.names[i], avoidances=int(self.n_avoid[j]))

    def _begin(self, t: float) -> bool:
        if not self.started:
            if t < self.p.start:
                return False
            self.started = True
            self.sim.set_tasks(self.idx, "Route")
        return True


@register(
    "DroneObstacleAvoidance",
    "DroneSimpleRoutePlanningAndObstacleAvoidance",
    description="route with LiDAR obstacle avoidance: the original slide-right rule",
    params=OriginalAvoidanceParams,
)
class DroneObstacleAvoidance(_AvoidBase):
    """The original rule: a return within ``avoidDistance`` ahead → the target slides right."""

    def update(self, t: float, dt: float) -> None:
        if not self._begin(t):
            return
        st = self.sim.state
        p: OriginalAvoidanceParams = self.p
        for j, i in enumerate(self.idx):
            i = int(i)
            row = st.target[i]
            f = self.followers[j]
            was_done = f.done
            yaw = float(row[6])
            fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
            blocked = False
            scan = self._scan_pts(i)
            if scan is not None and not f.done:
                pts, dist = scan
                near = dist <= p.avoidDistance
                if near.any():
                    ahead = (pts[near] - row[0:3]) @ fwd > 0  # in front of the target's heading
                    blocked = bool(ahead.any())
            if blocked:
                right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
                row[0:3] += right * p.slideSpeed * dt
                row[3:6] = right * p.slideSpeed
                f.v = 0.0
            else:
                f.advance(row, st.pos_w[i], dt)
            self._mark(j, i, blocked)
            self._events(j, i, was_done)


@register(
    "DroneVFHAvoidance",
    description="route with LiDAR obstacle avoidance: vector field histogram, speed-scaled look-ahead",
    params=VFHParams,
)
class DroneVFHAvoidance(_AvoidBase):
    """VFH+-style reactive planner (module docstring)."""

    def start(self) -> None:
        super().start()
        p: VFHParams = self.p
        th = np.arange(p.bins) * (2 * np.pi / p.bins)
        self.theta = th
        self.dirs = np.stack([np.cos(th), np.sin(th)], axis=1)
        af = self.sim.model.airframes
        g = self.sim.g
        self.a_brake = np.array([p.brakeFraction * g * math.tan(af[int(i)].max_tilt) for i in self.idx])
        self.prev = np.full(len(self.idx), np.nan)  # previous chosen heading, rad
        self.seg_from = [self.sim.state.pos_w[int(i)].copy() for i in self.idx]
        self.last_k = [0 for _ in self.idx]
        self.v_cmd = np.zeros(len(self.idx))

    def update(self, t: float, dt: float) -> None:
        if not self._begin(t):
            return
        st = self.sim.state
        p: VFHParams = self.p
        for j, i in enumerate(self.idx):
            i = int(i)
            f = self.followers[j]
            row = st.target[i]
            pos = st.pos_w[i]
            was_done = f.done
            if f.done:
                f.advance(row, pos, dt)  # hover at the last waypoint
                self._events(j, i, was_done)
                continue
            # waypoint switching on the drone's own position
            for _ in range(len(f.wps)):
                wp = f.waypoint
                dxy = math.hypot(wp[0] - pos[0], wp[1] - pos[1])
                if dxy < p.arrivalRadius and abs(wp[2] - pos[2]) < max(p.arrivalRadius, 1.0):
                    self.seg_from[j] = wp.copy()
                    f.next_waypoint()
                    if f.done:
                        break
                else:
                    break
            if f.done:
                f.advance(row, pos, dt)
                self._events(j, i, was_done)
                continue
            wp = f.waypoint
            to = wp[0:2] - pos[0:2]
            dxy = float(math.hypot(to[0], to[1]))
            goal = math.atan2(to[1], to[0]) if dxy > 1e-6 else float(row[6])
            vel = st.vel_w[i]
            vh = math.hypot(vel[0], vel[1])
            ab = float(self.a_brake[j])
            scan = self._scan_pts(i)
            if scan is not None:
                pts3 = scan[0]
                band = np.abs(pts3[:, 2] - pos[2]) < p.verticalBand
                pts = pts3[band, 0:2] - pos[0:2]
            else:
                pts = np.zeros((0, 2))
            gdir = np.array([[math.cos(goal), math.sin(goal)]])
            free = free_distance(pts, np.concatenate([gdir, self.dirs]), p.safetyRadius)
            free_goal, free_bins = float(free[0]), free[1:]

            def need(v: float, ab: float = ab) -> float:
                return max(p.minLookAhead, v * p.reactionTime + v * v / (2 * ab))

            want = need(max(vh, p.speed))
            last = not p.loop and f.k == len(f.wps) - 1
            # a waypoint that cannot be passed yet (last, or still far above/below) is approached to a stop
            stop_at = last or abs(wp[2] - pos[2]) > max(p.arrivalRadius, 1.0)
            if free_goal >= min(want, dxy + p.safetyRadius):
                heading, free_h = goal, free_goal
            else:
                ok = free_bins >= min(want, dxy + p.safetyRadius)
                if not ok.any():
                    ok = free_bins >= need(1.0)
                if ok.any():
                    cost = _angle(self.theta, goal)
                    if not math.isnan(self.prev[j]):
                        cost = cost + p.changePenalty * _angle(self.theta, float(self.prev[j]))
                    cost = np.where(ok, cost, np.inf)
                    b = int(np.argmin(cost))
                else:
                    b = int(np.argmax(free_bins))
                heading, free_h = float(self.theta[b]), float(free_bins[b])
            self.prev[j] = heading
            # speed that still stops within the free distance (minus the reaction distance)
            room = max(free_h - 0.5, 0.0)
            v_stop = max(0.0, -ab * p.reactionTime + math.sqrt((ab * p.reactionTime) ** 2 + 2 * ab * room))
            v = min(p.speed, v_stop)
            if stop_at:
                v = min(v, math.sqrt(2 * ab * max(dxy - 0.2, 0.0)))
            # ramp the command up at the route acceleration (braking is immediate)
            v = min(v, self.v_cmd[j] + p.acceleration * dt)
            self.v_cmd[j] = v
            u = np.array([math.cos(heading), math.sin(heading)])
            # altitude along the route's profile: from the segment start height to the waypoint's
            a = self.seg_from[j]
            seg = math.hypot(wp[0] - a[0], wp[1] - a[1])
            frac = 1.0 - min(1.0, dxy / seg) if seg > 1e-6 else 1.0
            z = a[2] + (wp[2] - a[2]) * frac
            if dxy < p.arrivalRadius:  # hold the waypoint's x, y (climbing or descending to it)
                row[0:2] = wp[0:2]
                row[3:5] = 0.0
            else:
                row[0:2] = pos[0:2] + u * v * dt
                row[3:5] = u * v
            row[2] = z
            row[5] = 0.0
            row[6] = heading_step(float(row[6]), heading, dt)
            avoiding = bool(_angle(heading, goal) > math.radians(5) or v < min(p.speed, self.v_cmd[j]) - 0.5)
            avoiding = avoiding or free_goal < want
            self._mark(j, i, avoiding and dxy > p.arrivalRadius, free_m=round(free_goal, 2))
            self._events(j, i, was_done)


def _check_avoiders(scn: Scenario) -> tuple[list[Problem], list[Problem]]:
    """Avoidance behaviours without a LiDAR see nothing (warning: as the original, they only follow the
    route)."""
    warnings: list[Problem] = []
    for k, pl in enumerate(scn.players):
        for n, name in enumerate(pl.algorithmScripts):
            if name in AVOIDERS and not pl.has_lidar():
                warnings.append(
                    Problem(
                        f"players[{k}].algorithmScripts[{n}]",
                        f"{name} needs a LiDAR to avoid anything (use a prefab with 'Lidar' in its name and "
                        "set lidarFeatures); without one it only follows the route",
                    )
                )
    return [], warnings


register_check(_check_avoiders)
