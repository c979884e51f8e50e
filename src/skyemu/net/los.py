"""Line of sight against buildings: a 2.5-D height grid sampled along segments, and an exact slab check.

Buildings are boxes given as arrays ``center (B, 3)``, ``half_size (B, 3)`` and ``yaw (B,)`` (rad, about z),
world frame ENU in metres, ground at z = 0. :class:`BuildingGrid` rasterises their footprints into cells
(default 1 m) holding the roof height (and, if any box is elevated, the bottom height), then decides for
batches of segments whether they pass through a building and how many walls they cross by sampling each
segment at a step <= the cell size. :func:`segment_box_crossings` is the exact (slab) reference used to
validate the grid.

Pure NumPy + stdlib; imports nothing else from skyemu.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_EMPTY_TOP = np.float32(-1e30)  # roof height of an empty cell: no point is ever below it
_EMPTY_BOTTOM = np.float32(1e30)


def _as_points(x: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (K, 3), got {arr.shape}")
    return arr


def _check_boxes(center: ArrayLike, half_size: ArrayLike, yaw: ArrayLike | None):
    c = np.asarray(center, dtype=np.float64).reshape(-1, 3)
    h = np.asarray(half_size, dtype=np.float64).reshape(-1, 3)
    y = np.zeros(len(c)) if yaw is None else np.asarray(yaw, dtype=np.float64).reshape(-1)
    if h.shape != c.shape or y.shape != (len(c),):
        raise ValueError(
            f"center {c.shape}, half_size {h.shape} and yaw {y.shape} must be (B,3), (B,3), (B,)"
        )
    if np.any(h <= 0):
        raise ValueError("half_size must be > 0")
    return c, h, y


def segment_box_crossings(
    a: ArrayLike, b: ArrayLike, center: ArrayLike, half_size: ArrayLike, yaw: ArrayLike | None = None
) -> tuple[BoolArray, IntArray]:
    """Exact segment / oriented-box test (slab method), for validation and small problems.

    a, b: segment ends (K, 3) (m); boxes ``center (B, 3)``, ``half_size (B, 3)``, ``yaw (B,)`` (rad).
    Returns ``blocked (K,)``: some part of the segment lies inside a box, and ``walls (K,)``: the number of
    box faces crossed strictly between the ends (2 for a segment through one box, 1 if one end is inside).
    Cost O(K B); processed in chunks of segments.
    """
    pa, pb = _as_points(a, "a"), _as_points(b, "b")
    c, h, yw = _check_boxes(center, half_size, yaw)
    blocked = np.zeros(len(pa), dtype=bool)
    walls = np.zeros(len(pa), dtype=np.int64)
    cos, sin = np.cos(yw), np.sin(yw)
    chunk = max(1, 200_000 // max(len(c), 1))
    for s in range(0, len(pa), chunk):
        blk, wl = _slab_chunk(pa[s : s + chunk], pb[s : s + chunk], c, h, cos, sin)
        blocked[s : s + chunk], walls[s : s + chunk] = blk, wl
    return blocked, walls


def _slab_chunk(pa, pb, c, h, cos, sin):
    rel = pa[:, None, :] - c[None, :, :]  # (K, B, 3)
    d = (pb - pa)[:, None, :]
    # rotate into each box frame (by -yaw)
    lx = cos * rel[..., 0] + sin * rel[..., 1]
    ly = -sin * rel[..., 0] + cos * rel[..., 1]
    dx = cos * d[..., 0] + sin * d[..., 1]
    dy = -sin * d[..., 0] + cos * d[..., 1]
    t_near = np.full(lx.shape, -np.inf)
    t_far = np.full(lx.shape, np.inf)
    for p, dv, hv in (
        (lx, dx, h[:, 0]),
        (ly, dy, h[:, 1]),
        (rel[..., 2], np.broadcast_to(d[..., 2], lx.shape), h[:, 2]),
    ):
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-hv - p) / dv
            t2 = (hv - p) / dv
        parallel = dv == 0
        outside = parallel & (np.abs(p) > hv)
        lo = np.where(parallel, -np.inf, np.minimum(t1, t2))
        hi = np.where(parallel, np.inf, np.maximum(t1, t2))
        lo = np.where(outside, np.inf, lo)
        t_near = np.maximum(t_near, lo)
        t_far = np.minimum(t_far, hi)
    hit = (np.minimum(t_far, 1.0) > np.maximum(t_near, 0.0)) & (t_near < t_far)
    entries = hit & (t_near > 0.0) & (t_near < 1.0)
    exits = hit & (t_far > 0.0) & (t_far < 1.0)
    return hit.any(axis=1), (entries.sum(axis=1) + exits.sum(axis=1)).astype(np.int64)


def _tag_heights(top: NDArray[np.float32], ids: NDArray[np.int64]) -> NDArray[np.float32]:
    """Roof heights with a building tag in the 8 lowest mantissa bits (changes heights by < 2^-15 relative,
    i.e. < 2 mm at 60 m) so that one gathered float gives both the roof height and the building identity:
    two touching buildings of the same height still differ, and a segment passing from one into the other
    is seen crossing two walls."""
    bits = top.astype(np.float32).view(np.uint32)
    tag = (ids % 255 + 1).astype(np.uint32)
    return ((bits & np.uint32(0xFFFFFF00)) | tag).view(np.float32)


class BuildingGrid:
    """2.5-D building raster for batched line-of-sight and wall counting.

    Each cell (``cell_size_m``, default 1 m) whose centre lies inside a box footprint stores that box's roof
    (and bottom) height; where footprints overlap, the taller box wins (a limitation for boxes stacked in
    the same column). Segments are clipped to the buildings' bounding box (x, y, and z in [lowest bottom,
    highest roof]) and sampled at the midpoints of equal steps whose horizontal length is <= ``step_m``
    (default: the cell size); a sample is inside a building if its step's z-range overlaps
    ``[bottom, top]`` of its cell, so steep segments cannot slip through a roof. Walls are counted from the
    changes of building along the samples (air <-> building: 1, building A -> B: 2); exit / re-entry of the
    same (convex) box is discarded as a raster artefact. The answer is exact up to about one cell at
    building edges (see the tests against :func:`segment_box_crossings`).

    Cost: about 8 ns per sample with NumPy; 1000 drones x 5 base stations over a 1 km city at 1 m cells
    take ~14 ms. Memory: two float32 rasters (normal and transposed) of the buildings' bounding box.

    Args:
        center, half_size: (B, 3) box centres and half extents (m). yaw: (B,) rotation about z (rad).
        cell_size_m: raster cell size (m). step_m: maximum sample spacing along a segment (m).
        chunk_elems: samples per vectorised batch (cache trade-off); max_samples: samples buffered at once
        (memory bound, 4 bytes each).
    """

    def __init__(
        self,
        center: ArrayLike,
        half_size: ArrayLike,
        yaw: ArrayLike | None = None,
        cell_size_m: float = 1.0,
        step_m: float | None = None,
        chunk_elems: int = 1 << 14,
        max_samples: int = 1 << 22,
    ) -> None:
        if cell_size_m <= 0:
            raise ValueError(f"cell_size_m must be > 0, got {cell_size_m}")
        self.center, self.half_size, self.yaw = _check_boxes(center, half_size, yaw)
        self.cell_size_m = float(cell_size_m)
        self.step_m = float(step_m) if step_m is not None else self.cell_size_m
        if not 0 < self.step_m <= self.cell_size_m:
            raise ValueError(f"step_m must be in (0, cell_size_m={self.cell_size_m}], got {step_m}")
        self.chunk_elems = int(chunk_elems)
        self.max_samples = max(int(max_samples), 1)
        self.bottom = self.center[:, 2] - self.half_size[:, 2]
        self.top = self.center[:, 2] + self.half_size[:, 2]
        self.elevated = bool(np.any(self.bottom > 1e-6))
        self._build_raster()

    @property
    def n_buildings(self) -> int:
        """Number of boxes B."""
        return len(self.center)

    @property
    def shape(self) -> tuple[int, int]:
        """Raster shape (nx, ny)."""
        return self._nx, self._ny

    def _footprint_extent(self) -> tuple[FloatArray, FloatArray]:
        c, s = np.abs(np.cos(self.yaw)), np.abs(np.sin(self.yaw))
        ex = c * self.half_size[:, 0] + s * self.half_size[:, 1]
        ey = s * self.half_size[:, 0] + c * self.half_size[:, 1]
        return ex, ey

    def _build_raster(self) -> None:
        cs = self.cell_size_m
        ex, ey = self._footprint_extent()
        if self.n_buildings:
            lo = np.array([np.min(self.center[:, 0] - ex), np.min(self.center[:, 1] - ey)])
            hi = np.array([np.max(self.center[:, 0] + ex), np.max(self.center[:, 1] + ey)])
            self.z_lo, self.z_hi = float(self.bottom.min()), float(self.top.max())
        else:
            lo = hi = np.zeros(2)
            self.z_lo = self.z_hi = 0.0
        self.origin = lo
        self.extent_hi = hi
        # one spare cell row/column so that points on the upper bound still index into the raster
        self._nx, self._ny = (int(v) + 1 for v in np.ceil((hi - lo) / cs))
        top = np.full((self._nx, self._ny), _EMPTY_TOP, dtype=np.float32)
        bottom = np.full((self._nx, self._ny), _EMPTY_BOTTOM, dtype=np.float32)
        ids = np.full((self._nx, self._ny), -1, dtype=np.int32)
        tagged = _tag_heights(self.top.astype(np.float32), np.arange(self.n_buildings))
        for i in range(self.n_buildings):
            self._raster_box(i, ex[i], ey[i], tagged[i], top, bottom, ids)
        # two layouts: row-major (x, y) for segments running mostly along y, and its transpose for segments
        # running mostly along x, so that consecutive samples of a segment are neighbours in memory
        self._top = top.ravel()
        self._bottom = bottom.ravel()
        self._top_t = np.ascontiguousarray(top.T).ravel()
        self._bottom_t = np.ascontiguousarray(bottom.T).ravel() if self.elevated else self._bottom
        self._ids = ids

    def _raster_box(self, i, ex, ey, tagged_top, top, bottom, ids) -> None:
        cs = self.cell_size_m
        cx, cy = self.center[i, :2]
        ix0 = max(int(np.floor((cx - ex - self.origin[0]) / cs)), 0)
        ix1 = min(int(np.ceil((cx + ex - self.origin[0]) / cs)), self._nx - 1)
        iy0 = max(int(np.floor((cy - ey - self.origin[1]) / cs)), 0)
        iy1 = min(int(np.ceil((cy + ey - self.origin[1]) / cs)), self._ny - 1)
        xs = self.origin[0] + (np.arange(ix0, ix1 + 1) + 0.5) * cs - cx
        ys = self.origin[1] + (np.arange(iy0, iy1 + 1) + 0.5) * cs - cy
        c, s = np.cos(self.yaw[i]), np.sin(self.yaw[i])
        lx = c * xs[:, None] + s * ys[None, :]
        ly = -s * xs[:, None] + c * ys[None, :]
        inside = (np.abs(lx) <= self.half_size[i, 0]) & (np.abs(ly) <= self.half_size[i, 1])
        view = top[ix0 : ix1 + 1, iy0 : iy1 + 1]
        win = inside & (tagged_top > view)
        view[win] = tagged_top
        bottom[ix0 : ix1 + 1, iy0 : iy1 + 1][win] = np.float32(self.bottom[i])
        ids[ix0 : ix1 + 1, iy0 : iy1 + 1][win] = i

    # ---- point queries -------------------------------------------------------------------------------
    def _cells(self, p: FloatArray) -> tuple[IntArray, BoolArray]:
        g = (p[:, :2] - self.origin) / self.cell_size_m
        ix, iy = np.floor(g[:, 0]).astype(np.int64), np.floor(g[:, 1]).astype(np.int64)
        ok = (ix >= 0) & (ix < self._nx) & (iy >= 0) & (iy < self._ny)
        return np.where(ok, ix * self._ny + iy, 0), ok

    def _state(self, p: FloatArray) -> NDArray[np.float32]:
        """Tagged roof height of the building containing each point (K, 3), 0 if none."""
        flat, ok = self._cells(p)
        top, bot = self._top[flat], self._bottom[flat]
        z = p[:, 2].astype(np.float32)
        inside = ok & (z < top) & (~self.elevated | (z > bot))
        return np.where(inside, top, np.float32(0.0)).astype(np.float32)

    def building_at(self, points: ArrayLike) -> IntArray:
        """Index of the building containing each point (K, 3), or -1 (grid resolution)."""
        p = _as_points(points, "points")
        flat, ok = self._cells(p)
        inside = self._state(p) != 0
        return np.where(ok & inside, self._ids.ravel()[flat], -1).astype(np.int64)

    # ---- segments ------------------------------------------------------------------------------------
    def _clip(self, a: FloatArray, d: FloatArray) -> tuple[FloatArray, FloatArray]:
        lo = np.array([self.origin[0], self.origin[1], self.z_lo])
        hi = np.array([self.extent_hi[0], self.extent_hi[1], self.z_hi])
        t0 = np.zeros(len(a))
        t1 = np.ones(len(a))
        for k in range(3):
            dk, ak = d[:, k], a[:, k]
            with np.errstate(divide="ignore", invalid="ignore"):
                ta, tb = (lo[k] - ak) / dk, (hi[k] - ak) / dk
            par = dk == 0
            out = par & ((ak < lo[k]) | (ak > hi[k]))
            t0 = np.maximum(t0, np.where(par, 0.0, np.minimum(ta, tb)))
            t1 = np.minimum(t1, np.where(par, 1.0, np.maximum(ta, tb)))
            t1 = np.where(out, -1.0, t1)
        return t0, t1

    def los(self, a: ArrayLike, b: ArrayLike) -> tuple[BoolArray, IntArray]:
        """Line of sight of K segments a (K, 3) -> b (K, 3) (m).

        Returns ``blocked (K,)`` (some part of the segment is inside a building) and ``walls (K,)`` (building
        walls crossed: entries plus exits; 2 for a segment through one building, 1 from inside to outside).
        """
        pa, pb = _as_points(a, "a"), _as_points(b, "b")
        if pa.shape != pb.shape:
            raise ValueError(f"a {pa.shape} and b {pb.shape} must have the same shape")
        k = len(pa)
        walls = np.zeros(k, dtype=np.int64)
        if k == 0 or self.n_buildings == 0:
            return np.zeros(k, dtype=bool), walls
        s_a, s_b = self._state(pa), self._state(pb)
        d = pb - pa
        t0, t1 = self._clip(pa, d)
        live = np.flatnonzero(t1 > t0)
        nq = self._sample_plan(d[live], t0[live], t1[live])
        # bound the sample buffer: segments are traced in chunks of at most max_samples samples
        chunk_id = np.cumsum(nq) // self.max_samples
        for c in np.unique(chunk_id):
            sel = live[chunk_id == c]
            walls[sel] = self._walls(pa[sel], d[sel], t0[sel], t1[sel], s_a[sel], s_b[sel], nq[chunk_id == c])
        blocked = (walls > 0) | (s_a != 0) | (s_b != 0)
        return blocked, walls

    def _sample_plan(self, d: FloatArray, t0: FloatArray, t1: FloatArray) -> IntArray:
        """Samples per segment: horizontal step <= step_m, rounded up to a few bucket sizes (<= ~6 % more
        samples) so that segments can be batched without padding."""
        horizontal = np.hypot(d[:, 0], d[:, 1]) * (t1 - t0)
        n = np.maximum(np.ceil(horizontal / self.step_m), 1).astype(np.int64)
        q = np.maximum(8, (n // 16) // 8 * 8)
        return -(-n // q) * q

    def _walls(self, a, d, t0, t1, s_a, s_b, nq) -> IntArray:
        """Walls crossed by K clipped segments: start a, direction d, parameters [t0, t1], nq samples each."""
        along_x = np.abs(d[:, 0]) >= np.abs(d[:, 1])
        # layout: segments sorted by (sample count, raster orientation), samples stored back to back
        key = nq * 2 + along_x
        order = np.argsort(key, kind="stable")
        coef = self._coefficients(a[order], d[order], t0[order], t1[order], nq[order], along_x[order])
        counts = nq[order]
        starts = np.concatenate([[0], np.cumsum(counts)])
        states = np.empty(int(starts[-1]), dtype=np.float32)
        sorted_key = key[order]
        cuts = np.flatnonzero(np.diff(sorted_key)) + 1
        n_max = int(counts.max())
        ramp_all = np.vstack([np.ones(n_max, np.float32), np.arange(n_max, dtype=np.float32)])
        for lo, hi in zip(np.r_[0, cuts].tolist(), np.r_[cuts, len(order)].tolist(), strict=True):
            n, transposed = divmod(int(sorted_key[lo]), 2)
            ramp = np.ascontiguousarray(ramp_all[:, :n])
            step = max(1, self.chunk_elems // n)
            for s in range(lo, hi, step):
                e = min(hi, s + step)
                out = states[starts[s] : starts[e]].reshape(e - s, n)
                self._sample_states(coef[s:e], ramp, bool(transposed), out)
        walls_sorted = _count_walls(states, starts, s_a[order], s_b[order])
        walls = np.empty_like(walls_sorted)
        walls[order] = walls_sorted
        return walls

    def _coefficients(self, a, d, t0, t1, nq, along_x) -> NDArray[np.float32]:
        """Per segment (K, 4, 2): [value at the first sample, step per sample] of the slow raster axis and
        the fast raster axis (cells), and of the lowest and highest z of each sample's step (m), so that a
        steep segment cannot slip past a roof between two samples."""
        cs = self.cell_size_m
        start = a + t0[:, None] * d
        step = d * ((t1 - t0) / nq)[:, None]
        g0 = (start[:, :2] - self.origin) / cs + 0.5 * step[:, :2] / cs
        gs = step[:, :2] / cs
        slow = along_x.astype(np.intp)  # segments along x walk the transposed raster (slow axis y)
        rows = np.arange(len(a))
        z_mid = start[:, 2] + 0.5 * step[:, 2]
        half = 0.5 * np.abs(step[:, 2])
        coef = np.empty((len(a), 4, 2), dtype=np.float32)
        coef[:, 0, 0], coef[:, 0, 1] = g0[rows, slow], gs[rows, slow]
        coef[:, 1, 0], coef[:, 1, 1] = g0[rows, 1 - slow], gs[rows, 1 - slow]
        coef[:, 2, 0], coef[:, 2, 1] = z_mid - half, step[:, 2]
        coef[:, 3, 0], coef[:, 3, 1] = z_mid + half, step[:, 2]
        return coef

    def _sample_states(
        self, coef: NDArray[np.float32], ramp: NDArray[np.float32], transposed: bool, out: NDArray[np.float32]
    ) -> None:
        """Building state at n samples of C segments, written to ``out`` (C, n).

        coef (C, 4, 2) from :meth:`_coefficients`; ramp (2, n) = [1, j]; transposed: the slow raster axis is
        y. The state is the tagged roof height of the building containing the sample, (-)0 outside.
        """
        c = len(coef)
        rows = 4 if self.elevated else 3
        pos = np.matmul(coef[:, :rows].transpose(1, 0, 2).reshape(rows * c, 2), ramp)  # x|y, y|x, z rows
        cells = pos[: 2 * c].astype(np.int32)
        flat = cells[:c]
        flat *= self._nx if transposed else self._ny
        flat += cells[c:]
        tops = (self._top_t if transposed else self._top).take(flat, mode="wrap")
        inside = pos[2 * c : 3 * c] < tops
        if self.elevated:
            inside &= pos[3 * c :] > (self._bottom_t if transposed else self._bottom).take(flat, mode="wrap")
        np.multiply(tops, inside, out=out)

    def los_matrix(self, pos_a: ArrayLike, pos_b: ArrayLike | None = None) -> tuple[BoolArray, IntArray]:
        """LoS between all pairs: pos_a (N, 3) x pos_b (M, 3) -> blocked, walls of shape (N, M).

        pos_b=None: all pairs within pos_a; only i < j is traced and the result mirrored (diagonal clear).
        """
        a = _as_points(pos_a, "pos_a")
        if pos_b is None:
            n = len(a)
            iu, ju = np.triu_indices(n, 1)
            blk, wl = self.los(a[iu], a[ju])
            blocked = np.zeros((n, n), dtype=bool)
            walls = np.zeros((n, n), dtype=np.int64)
            blocked[iu, ju] = blocked[ju, iu] = blk
            walls[iu, ju] = walls[ju, iu] = wl
            return blocked, walls
        b = _as_points(pos_b, "pos_b")
        n, m = len(a), len(b)
        blk, wl = self.los(np.repeat(a, m, axis=0), np.tile(b, (n, 1)))
        return blk.reshape(n, m), wl.reshape(n, m)


def _count_walls(
    states: NDArray[np.float32], starts: IntArray, s_a: NDArray[np.float32], s_b: NDArray[np.float32]
) -> IntArray:
    """Walls per segment from sampled states stored back to back.

    states (S,): building state per sample (tagged roof height, 0 outside); segment k owns
    ``states[starts[k]:starts[k + 1]]``; s_a, s_b (K,): states at the true end points. One wall per
    air <-> building change, two per building A -> B change.
    """
    k = len(starts) - 1
    first, last = states[starts[:-1]], states[starts[1:] - 1]
    change = states[1:] != states[:-1]
    change[starts[1:-1] - 1] = False  # no event across segment boundaries
    pos = np.flatnonzero(change)
    seg = np.searchsorted(starts, pos, side="right") - 1
    # events in order along each segment: start (a -> first sample), internal, end (last sample -> b)
    keys = np.concatenate([2 * starts[:-1], 2 * pos + 1, 2 * starts[1:] - 1])  # unique, ordered
    rows = np.concatenate([np.arange(k), seg, np.arange(k)])
    before = np.concatenate([s_a, states[pos], last])
    after = np.concatenate([first, states[pos + 1], s_b])
    order = np.argsort(keys, kind="stable")
    rows, before, after = rows[order], before[order], after[order]
    real = np.flatnonzero(before != after)
    rows, before, after = rows[real], before[real], after[real]
    weight = np.where((before != 0) & (after != 0), 2, 1)
    # boxes are convex: leaving building X and re-entering X is a raster artefact (jagged edges of rotated
    # footprints, grazed roofs), so such exit / re-entry pairs are dropped
    pair = np.flatnonzero(
        (rows[1:] == rows[:-1]) & (after[:-1] == 0) & (before[1:] == 0) & (before[:-1] == after[1:])
    )
    weight[pair] = 0
    weight[pair + 1] = 0
    return np.bincount(rows, weights=weight, minlength=k).astype(np.int64)
