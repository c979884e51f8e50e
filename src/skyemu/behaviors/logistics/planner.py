"""Route planning around the compiled world: obstacles, an exact segment test, and a 3-D grid A*.

* :class:`Obstacles`: every building, tree (crown as a square column), mast and static object of the
  compiled world as a vertical box (centre, half sizes, yaw, height), with a vectorised exact
  segment–box test (:meth:`Obstacles.segment_hits`).
* :class:`GridPlanner`: a 3-D occupancy grid (cells of ``res`` m horizontally, ``res_z`` m vertically,
  obstacles inflated by ``clearance`` m), 26-connected A* with the Euclidean heuristic below the drone's
  ceiling, then string pulling (a waypoint is dropped while the straight segment past it stays clear by the
  exact test), so the route is a few straight legs that never enter an inflated obstacle.

The original's checkpoint route (straight legs at ``maxAltitude``) is the default; A* is selected per group
(``behaviorParams.<name>.route = "astar"``).
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass

import numpy as np

from skyemu.model.world import WorldModel


class PlanningError(RuntimeError):
    """No collision-free route exists below the ceiling."""


@dataclass
class Obstacles:
    """Vertical boxes standing on the ground: (K, 2) centres, (K, 2) half sizes, (K,) yaw rad, (K,) top m."""

    center: np.ndarray
    half: np.ndarray
    yaw: np.ndarray
    top: np.ndarray

    @classmethod
    def from_world(cls, model: WorldModel) -> Obstacles:
        """Buildings, trees, masts and static objects of a compiled world."""
        rows: list[tuple[float, float, float, float, float, float]] = []
        for b in model.buildings:
            rows.append(
                (b.center[0], b.center[1], b.size[0] / 2, b.size[1] / 2, math.radians(b.yaw_deg), b.size[2])
            )
        for t in model.trees:
            r = max(t.crownRadius, t.trunkRadius)
            rows.append((t.pos[0], t.pos[1], r, r, 0.0, t.height))
        for bs in model.base_stations:
            rows.append((bs.pos[0], bs.pos[1], 0.3, 0.3, 0.0, bs.pos[2] + bs.mastHeight))
        w = model.scenario.world
        for o in w.objects if w is not None else []:
            rows.append(
                (
                    o.pos[0],
                    o.pos[1],
                    o.size[0] / 2,
                    o.size[1] / 2,
                    math.radians(o.yaw_deg),
                    o.pos[2] + o.size[2],
                )
            )
        a = np.array(rows, dtype=float).reshape(-1, 6)
        return cls(a[:, 0:2].copy(), a[:, 2:4].copy(), a[:, 4].copy(), a[:, 5].copy())

    def segment_hits(self, p: np.ndarray, q: np.ndarray, clearance: float = 0.0) -> bool:
        """True if the segment ``p`` → ``q`` (ENU m) passes within ``clearance`` m of any obstacle (boxes
        inflated by ``clearance``; exact slab test in each box's frame)."""
        return bool(self.segment_hit_mask(p, q, clearance).any())

    def segment_hit_mask(self, p: np.ndarray, q: np.ndarray, clearance: float = 0.0) -> np.ndarray:
        """(K,) bool: which obstacles the segment ``p`` → ``q`` enters (inflated by ``clearance``)."""
        if self.top.size == 0:
            return np.zeros(0, dtype=bool)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        d = np.asarray(q, float) - np.asarray(p, float)
        rx, ry = p[0] - self.center[:, 0], p[1] - self.center[:, 1]
        o = np.stack([c * rx + s * ry, -s * rx + c * ry, np.full_like(rx, p[2])], axis=1)  # origin, box frame
        v = np.stack([c * d[0] + s * d[1], -s * d[0] + c * d[1], np.full_like(rx, d[2])], axis=1)
        lo = np.stack([-self.half[:, 0] - clearance, -self.half[:, 1] - clearance, np.full_like(rx, -1e9)], 1)
        hi = np.stack([self.half[:, 0] + clearance, self.half[:, 1] + clearance, self.top + clearance], 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - o) / v
            t2 = (hi - o) / v
        tmin = np.where(
            np.abs(v) < 1e-12, np.where((o >= lo) & (o <= hi), -np.inf, np.inf), np.minimum(t1, t2)
        )
        tmax = np.where(
            np.abs(v) < 1e-12, np.where((o >= lo) & (o <= hi), np.inf, -np.inf), np.maximum(t1, t2)
        )
        enter = np.maximum(tmin.max(axis=1), 0.0)
        leave = np.minimum(tmax.min(axis=1), 1.0)
        return enter <= leave

    def route_hits(self, points: list[np.ndarray], clearance: float = 0.0) -> bool:
        """True if any leg of the polyline ``points`` hits an obstacle."""
        return any(self.segment_hits(a, b, clearance) for a, b in itertools.pairwise(points))


_NEIGHBOURS = [
    (dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1) if (dx, dy, dz) != (0, 0, 0)
]


class GridPlanner:
    """3-D grid A* around the obstacles of a compiled world.

    Args:
        model: the compiled world. res, res_z: cell sizes, m. clearance: obstacle inflation, m.
        z_top: highest altitude the grid covers, m (routes stay below the ceiling given to :meth:`plan`).
    """

    def __init__(
        self,
        model: WorldModel,
        res: float = 4.0,
        res_z: float = 4.0,
        clearance: float = 3.0,
        z_top: float = 120.0,
    ) -> None:
        w = model.scenario.world
        assert w is not None
        self.obstacles = Obstacles.from_world(model)
        self.res, self.res_z, self.clearance = res, res_z, clearance
        self.origin = np.array([w.origin[0], w.origin[1], 0.0])
        self.shape = (
            max(2, math.ceil(w.size[0] / res)),
            max(2, math.ceil(w.size[1] / res)),
            max(2, math.ceil(z_top / res_z) + 1),
        )
        nx, ny, nz = self.shape
        occ = np.zeros(self.shape, dtype=bool)
        xs = self.origin[0] + (np.arange(nx) + 0.5) * res
        ys = self.origin[1] + (np.arange(ny) + 0.5) * res
        zs = np.arange(nz) * res_z
        ob = self.obstacles
        pad = clearance + res * 0.5 * math.sqrt(2)  # a cell is blocked if any part of it may be too close
        for k in range(ob.top.size):
            ext = float(np.hypot(*ob.half[k])) + pad
            ix = np.nonzero(np.abs(xs - ob.center[k, 0]) <= ext)[0]
            iy = np.nonzero(np.abs(ys - ob.center[k, 1]) <= ext)[0]
            if ix.size == 0 or iy.size == 0:
                continue
            gx, gy = np.meshgrid(xs[ix], ys[iy], indexing="ij")
            c, s = math.cos(ob.yaw[k]), math.sin(ob.yaw[k])
            u = c * (gx - ob.center[k, 0]) + s * (gy - ob.center[k, 1])
            v = -s * (gx - ob.center[k, 0]) + c * (gy - ob.center[k, 1])
            inside = (np.abs(u) <= ob.half[k, 0] + pad) & (np.abs(v) <= ob.half[k, 1] + pad)
            iz = zs <= ob.top[k] + clearance + res_z * 0.5
            sub = occ[np.ix_(ix, iy, np.nonzero(iz)[0])]
            sub |= inside[:, :, None]
            occ[np.ix_(ix, iy, np.nonzero(iz)[0])] = sub
        occ[:, :, 0] = True  # never along the ground
        self.occ = occ
        self.zs = zs

    def cell(self, p: np.ndarray) -> tuple[int, int, int]:
        """Grid cell of ENU point ``p`` (clipped to the grid)."""
        i = int(np.clip((p[0] - self.origin[0]) // self.res, 0, self.shape[0] - 1))
        j = int(np.clip((p[1] - self.origin[1]) // self.res, 0, self.shape[1] - 1))
        k = int(np.clip(round(p[2] / self.res_z), 0, self.shape[2] - 1))
        return i, j, k

    def centre(self, c: tuple[int, int, int]) -> np.ndarray:
        """ENU centre of cell ``c``."""
        return np.array(
            [
                self.origin[0] + (c[0] + 0.5) * self.res,
                self.origin[1] + (c[1] + 0.5) * self.res,
                c[2] * self.res_z,
            ]
        )

    def plan(
        self, p: np.ndarray, q: np.ndarray, ceiling: float = math.inf, max_expansions: int = 400_000
    ) -> list[np.ndarray]:
        """A collision-free polyline from ``p`` to ``q`` (both included) below ``ceiling`` m.

        Raises :class:`PlanningError` when there is none (or the search exceeds ``max_expansions``).
        """
        p, q = np.asarray(p, float), np.asarray(q, float)
        if not self.obstacles.segment_hits(p, q, self.clearance) and max(p[2], q[2]) <= ceiling + 1e-6:
            return [p, q]
        kmax = min(self.shape[2] - 1, math.floor(ceiling / self.res_z + 1e-9))
        start, goal = self._free_near(self.cell(p), kmax), self._free_near(self.cell(q), kmax)
        if start is None or goal is None:
            raise PlanningError(
                f"no free grid cell near {'start' if start is None else 'goal'} below {ceiling:g} m"
            )
        cells = self._astar(start, goal, kmax, max_expansions)
        pts = [p] + [self.centre(c) for c in cells] + [q]
        return self._pull(pts)

    def _free_near(self, c: tuple[int, int, int], kmax: int) -> tuple[int, int, int] | None:
        i, j, k = c
        k = min(k, kmax)
        for r in range(0, 4):
            for di in range(-r, r + 1):
                for dj in range(-r, r + 1):
                    for dk in range(-r, r + 1):
                        a, b, z = i + di, j + dj, k + dk
                        if (
                            0 <= a < self.shape[0]
                            and 0 <= b < self.shape[1]
                            and 1 <= z <= kmax
                            and not self.occ[a, b, z]
                        ):
                            return a, b, z
        return None

    def _astar(
        self, s: tuple[int, int, int], g: tuple[int, int, int], kmax: int, limit: int
    ) -> list[tuple[int, int, int]]:
        rx, rz = self.res, self.res_z
        occ = self.occ
        nx, ny, _ = self.shape
        steps = [(d, math.sqrt((d[0] * rx) ** 2 + (d[1] * rx) ** 2 + (d[2] * rz) ** 2)) for d in _NEIGHBOURS]

        def h(c: tuple[int, int, int]) -> float:
            return math.sqrt(
                ((c[0] - g[0]) * rx) ** 2 + ((c[1] - g[1]) * rx) ** 2 + ((c[2] - g[2]) * rz) ** 2
            )

        best = {s: 0.0}
        parent: dict[tuple[int, int, int], tuple[int, int, int]] = {}
        heap = [(h(s), 0.0, s)]
        n = 0
        while heap:
            _, gc, c = heapq.heappop(heap)
            if c == g:
                out = [c]
                while c in parent:
                    c = parent[c]
                    out.append(c)
                return out[::-1]
            if gc > best.get(c, math.inf):
                continue
            n += 1
            if n > limit:
                break
            for (dx, dy, dz), cost in steps:
                a, b, z = c[0] + dx, c[1] + dy, c[2] + dz
                if not (0 <= a < nx and 0 <= b < ny and 1 <= z <= kmax) or occ[a, b, z]:
                    continue
                nc = (a, b, z)
                ng = gc + cost
                if ng < best.get(nc, math.inf):
                    best[nc] = ng
                    parent[nc] = c
                    heapq.heappush(heap, (ng + h(nc), ng, nc))
        raise PlanningError("no collision-free route below the ceiling (A* found none)")

    def _pull(self, pts: list[np.ndarray]) -> list[np.ndarray]:
        """String pulling: keep a point only where the straight shortcut past it would hit an obstacle."""
        out = [pts[0]]
        i = 0
        while i < len(pts) - 1:
            j = len(pts) - 1
            while j > i + 1 and self.obstacles.segment_hits(pts[i], pts[j], self.clearance * 0.999):
                j -= 1
            out.append(pts[j])
            i = j
        return out
