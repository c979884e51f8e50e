"""Height of the surface under a point: the roof of the building below, else the ground (z = 0).

Buildings are the scenario's box buildings (footprint ``center`` ± ``size``/2 rotated by ``yaw_deg``, height
``size[2]``), the same list the physics and the channel's line of sight use (:attr:`WorldModel.buildings`).
Pure geometry over the scenario's buildings, so it lives in the scenario package (its pad rules use it);
:mod:`skyemu.model.ground` re-exports it for the world model, the recorder and the coverage maps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skyemu.scenario.schema import Building


class Footprints:
    """Building footprints as arrays, for many point queries.

    Queries test each point only against the buildings whose bounding box overlaps the point's cell of a
    uniform grid (CSR lists, :data:`CELL_M` m cells), so K points against B buildings cost O(K + B), not
    O(K·B) (2000 drones × 3600 buildings of the city scenario: seconds per query otherwise).

    Args:
        buildings: box buildings (B of them).
    """

    CELL_M = 50.0  #: m, grid cell side

    def __init__(self, buildings: Sequence[Building]) -> None:
        self.center = np.array([b.center for b in buildings], dtype=float).reshape(-1, 2)
        self.half = np.array([[b.size[0] / 2, b.size[1] / 2] for b in buildings], dtype=float).reshape(-1, 2)
        self.height = np.array([b.size[2] for b in buildings], dtype=float)
        yaw = np.radians([b.yaw_deg for b in buildings])
        self.cos, self.sin = np.cos(yaw), np.sin(yaw)
        self._index()

    def _index(self) -> None:
        """Bin every building (its rotated footprint's bounding box) into the grid cells it overlaps."""
        c = self.CELL_M
        ex = np.abs(self.cos) * self.half[:, 0] + np.abs(self.sin) * self.half[:, 1]
        ey = np.abs(self.sin) * self.half[:, 0] + np.abs(self.cos) * self.half[:, 1]
        lo = np.stack([self.center[:, 0] - ex, self.center[:, 1] - ey], axis=1)
        hi = np.stack([self.center[:, 0] + ex, self.center[:, 1] + ey], axis=1)
        self._origin = lo.min(axis=0) if len(lo) else np.zeros(2)
        i0 = np.floor((lo - self._origin) / c).astype(np.int64)
        i1 = np.floor((hi - self._origin) / c).astype(np.int64)
        self._shape = (i1.max(axis=0) + 1) if len(lo) else np.ones(2, dtype=np.int64)
        cells, owners = [], []
        for b in range(len(self.height)):
            gx, gy = np.meshgrid(np.arange(i0[b, 0], i1[b, 0] + 1), np.arange(i0[b, 1], i1[b, 1] + 1))
            cells.append((gx * self._shape[1] + gy).ravel())
            owners.append(np.full(gx.size, b))
        cell = np.concatenate(cells) if cells else np.zeros(0, dtype=np.int64)
        owner = np.concatenate(owners) if owners else np.zeros(0, dtype=np.int64)
        order = np.argsort(cell, kind="stable")
        self._items = owner[order]
        counts = np.bincount(cell, minlength=int(self._shape[0] * self._shape[1]))
        self._start = np.concatenate([[0], np.cumsum(counts)])

    def roof_m(self, xy: np.ndarray) -> np.ndarray:
        """(K,) height (m) of the highest building whose footprint holds each point ``xy`` (K, 2); 0 else."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        out = np.zeros(len(xy))
        if not len(self.height) or not len(xy):
            return out
        g = np.floor((xy - self._origin) / self.CELL_M).astype(np.int64)
        ok = np.all((g >= 0) & (g < self._shape), axis=1)
        cell = np.where(ok, g[:, 0] * self._shape[1] + g[:, 1], 0)
        n = np.where(ok, self._start[cell + 1] - self._start[cell], 0)  # candidates per point
        pt = np.repeat(np.arange(len(xy)), n)
        first = np.repeat(self._start[cell] - np.concatenate([[0], np.cumsum(n)[:-1]]), n)
        b = self._items[first + np.arange(len(pt))]
        d = xy[pt] - self.center[b]
        u = d[:, 0] * self.cos[b] + d[:, 1] * self.sin[b]  # building frame
        v = -d[:, 0] * self.sin[b] + d[:, 1] * self.cos[b]
        inside = (np.abs(u) <= self.half[b, 0]) & (np.abs(v) <= self.half[b, 1])
        np.maximum.at(out, pt[inside], self.height[b[inside]])
        return out

    def height_agl(self, pos: np.ndarray) -> np.ndarray:
        """(K,) height above the surface below (roof or ground), m, of positions ``pos`` (K, 3)."""
        pos = np.asarray(pos, dtype=float).reshape(-1, 3)
        return pos[:, 2] - self.roof_m(pos[:, :2])
