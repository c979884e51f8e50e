"""LiDAR: ray patterns from ``lidarFeatures``, scans of every due LiDAR in one batched cast, point clouds,
nearest obstacle overall and per sector, optional noise, and the decimated ``lidar.parquet`` log.

Ray layout (as the original ``LidarSensor``, §5.1): ``numRaysHorizontal`` (H) azimuths, starting straight
ahead and turning clockwise seen from above (Unity's yaw sense) in steps of 360°/H; ``numRaysVertical`` (V)
elevations from +verticalFOV/2 down to −verticalFOV/2 (V = 1: one level ring). Ray index = v·H + h. The
sensor frame is the vehicle's FLU frame (x forward, y left, z up) at ``offset``; ``mount="level"`` keeps it
level (it follows the heading only, like a gimbal).

A scan is due every H·V / ``pointsPerSecond`` s (the original was frame-bound instead); the stage runs every
physics step, so a scan happens at the first step at or after its due time and the mean rate is exact (at
most one scan per step).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numba as nb
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from skyemu.scenario.schema import LidarFeatures
from skyemu.sensors.raycast import RayCaster

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

LOG_ROWS_PER_GROUP = 200_000  #: lidar.parquet rows buffered before a row group is written


def lidar_pattern(f: LidarFeatures) -> np.ndarray:
    """(V·H, 3) unit ray directions in the sensor frame (x forward, y left, z up); index v·H + h."""
    h = np.arange(f.numRaysHorizontal)
    az = -h * (2 * math.pi / f.numRaysHorizontal)  # clockwise from forward
    if f.numRaysVertical == 1:
        el = np.zeros(1)
    else:
        fov = math.radians(f.verticalFOV)
        el = fov / 2 - np.arange(f.numRaysVertical) * fov / (f.numRaysVertical - 1)
    azg, elg = np.meshgrid(az, el)  # (V, H)
    d = np.stack([np.cos(elg) * np.cos(azg), np.cos(elg) * np.sin(azg), np.sin(elg)], axis=-1)
    return d.reshape(-1, 3)


def pattern_sectors(pattern: np.ndarray, sectors: int) -> np.ndarray:
    """(R,) sector of each ray: sector k is centred on azimuth k·360°/S counter-clockwise from forward."""
    az = np.arctan2(pattern[:, 1], pattern[:, 0]) % (2 * math.pi)
    w = 2 * math.pi / sectors
    return (np.floor((az + w / 2) / w).astype(np.int64) % sectors).astype(np.int32)


def level_rot(xmat: np.ndarray) -> np.ndarray:
    """(K, 3, 3) yaw-only rotations with the headings of the rotations ``xmat`` (K, 9)."""
    yaw = np.arctan2(xmat[:, 3], xmat[:, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    r = np.zeros((len(yaw), 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 1, 0], r[:, 1, 1], r[:, 2, 2] = c, -s, s, c, 1.0
    return r


@nb.njit(cache=True, nogil=True)
def _reduce(
    dist, hit, dirs, out_start, count, sector_of, pat_start, nsec, sec_out, near_d, near_dir, near_pt
):
    """Per scan: nearest hit (distance, world direction and point) and nearest per sector."""
    for s in range(out_start.shape[0]):
        best = np.inf
        bi = -1
        for k in range(nsec[s]):
            sec_out[s, k] = np.inf
        for r in range(count[s]):
            q = out_start[s] + r
            d = dist[q]
            if d < best:
                best = d
                bi = q
            k = sector_of[pat_start[s] + r]
            if d < sec_out[s, k]:
                sec_out[s, k] = d
        near_d[s] = best
        for j in range(3):
            near_dir[s, j] = dirs[bi, j] if bi >= 0 else np.nan
            near_pt[s, j] = hit[bi, j] if bi >= 0 else np.nan


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(starts[k], starts[k] + counts[k])`` (vectorised)."""
    total = int(counts.sum())
    base = np.repeat(starts - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    return base + np.arange(total)


class Lidar:
    """Every LiDAR of a run.

    Attributes (L = LiDAR-carrying vehicles, in vehicle order):
        vehicles: (L,) vehicle indices. period: (L,) s between scans. n_rays: (L,) rays per scan.
        scans: (L,) scans taken. t_scan: (L,) time of the latest scan, s (NaN before the first).
        nearest_m: (L,) nearest hit of the latest scan, m (inf: nothing within range).
        nearest_dir_w: (L, 3) unit direction to it; nearest_w: (L, 3) the point (NaN when none).
        sector_m: (L, Smax) nearest hit per sector of the latest scan (sector k centred on k·360°/S CCW
            from the heading), inf when none or beyond the vehicle's sector count.
    Use :meth:`scan` for a vehicle's latest point cloud.
    """

    def __init__(self, sim: Simulation, caster: RayCaster, vehicles: list[int], bodies: np.ndarray) -> None:
        self.sim = sim
        self.caster = caster
        model = sim.model
        self.vehicles = np.asarray(vehicles, dtype=np.int64)
        self.slot = {int(v): k for k, v in enumerate(self.vehicles)}
        self.body = np.asarray(bodies, dtype=np.int32)
        feats: list[LidarFeatures] = []
        for v in self.vehicles:
            f = model.player(int(v)).lidarFeatures
            assert f is not None
            feats.append(f)
        self.features = feats
        L = len(feats)
        # one pattern per distinct feature set
        pats: list[np.ndarray] = []
        secs: list[np.ndarray] = []
        keys: dict[str, int] = {}
        self.pat_start = np.zeros(L, dtype=np.int64)
        self.n_rays = np.zeros(L, dtype=np.int64)
        off = 0
        for k, f in enumerate(feats):
            key = f.model_dump_json()
            if key not in keys:
                p = lidar_pattern(f)
                keys[key] = off
                pats.append(p)
                secs.append(pattern_sectors(p, f.sectors))
                off += len(p)
            self.pat_start[k] = keys[key]
            self.n_rays[k] = f.numRaysHorizontal * f.numRaysVertical
        self.pattern = np.concatenate(pats)
        self.sector_of = np.concatenate(secs)
        self.out_start = np.concatenate([[0], np.cumsum(self.n_rays)[:-1]]).astype(np.int64)
        self.range_m = np.array([f.lidarRange for f in feats])
        self.level = np.array([f.mount == "level" for f in feats])
        self.offset = np.array([f.offset for f in feats], dtype=np.float64)
        self.noise = np.array([f.rangeNoise for f in feats])
        self.dropout = np.array([f.dropout for f in feats])
        self.nsec = np.array([f.sectors for f in feats], dtype=np.int64)
        self.period = self.n_rays / np.array([f.pointsPerSecond for f in feats])
        self.next_due = np.zeros(L)
        self.next_k = 0  # first physics step at which any scan is due
        self.scans = np.zeros(L, dtype=np.int64)
        self.t_scan = np.full(L, np.nan)
        self.nearest_m = np.full(L, np.inf)
        self.nearest_dir_w = np.full((L, 3), np.nan)
        self.nearest_w = np.full((L, 3), np.nan)
        self.min_seen_m = np.full(L, np.inf)
        self.sector_m = np.full((L, int(self.nsec.max())), np.inf)
        total = int(self.n_rays.sum())
        self.dist = np.full(total, np.inf)  #: latest range of every ray, m (flat; see :meth:`scan`)
        self.hit_w = np.full((total, 3), np.nan)
        self.dir_w = np.zeros((total, 3))
        self.geom = np.full(total, -1, dtype=np.int32)
        self.origin_w = np.zeros((L, 3))
        self.rng = sim.rng("lidar")
        self.noisy = bool((self.noise > 0).any() or (self.dropout > 0).any())
        self.rays_cast = 0
        self.rays_timed = 0  # rays of the timed casts (all but the first)
        self.cast_wall_s = 0.0
        # decimated log
        self.log_every = np.array([1.0 / f.logRate if f.logRate > 0 else np.inf for f in feats])
        self.next_log = np.zeros(L)
        self.log_path: Path | None = sim.run_dir / "lidar.parquet" if sim.run_dir is not None else None
        self._writer: pq.ParquetWriter | None = None
        self._buf: list[dict[str, np.ndarray]] = []
        self._buf_rows = 0
        self.rows_logged = 0
        self.names = np.array(model.names)

    # -------------------------------------------------------------------------------------------- tick
    def step(self) -> None:
        """Scan with every LiDAR that is due (stage function, every physics step)."""
        sim = self.sim
        if sim.k < self.next_k:
            return
        t = sim.t
        due = np.nonzero(self.next_due <= t + 1e-9)[0]
        if due.size:
            self._scan(due, t)
            self.next_due[due] = np.maximum(self.next_due[due] + self.period[due], t + 1e-9)
        self.next_k = math.ceil(float(self.next_due.min()) / sim.dt - 1e-6)

    def _scan(self, due: np.ndarray, t: float) -> None:
        d = self.sim.state.data
        b = self.body[due]
        xmat = d.xmat[b]
        rots = xmat.reshape(-1, 3, 3).copy()
        lv = self.level[due]
        if lv.any():
            rots[lv] = level_rot(xmat[lv])
        body_rot = xmat.reshape(-1, 3, 3)
        origins = d.xpos[b] + np.einsum("kij,kj->ki", body_rot, self.offset[due])
        counts = self.n_rays[due]
        every = len(due) == len(self.vehicles)
        out = (self.dist, self.geom, self.hit_w, self.dir_w) if every else None
        t0 = time.perf_counter()
        dist, geom, hit, dirs = self.caster.cast_bundles(
            origins, rots, self.pattern, self.pat_start[due], counts, self.range_m[due], b, out=out, unit=True
        )
        if self.scans.any():  # the first cast loads the compiled kernel: not timed
            self.cast_wall_s += time.perf_counter() - t0
            self.rays_timed += int(counts.sum())
        self.rays_cast += int(counts.sum())
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        if self.noisy:
            owner = np.repeat(np.arange(len(due)), counts)
            dist[:], hit[:] = self._noise(due, owner, dist, hit, dirs, origins)
        if not every:  # scatter into the vehicles' slots of the flat arrays
            flat = _ranges(self.out_start[due], counts)
            self.dist[flat], self.geom[flat], self.hit_w[flat], self.dir_w[flat] = dist, geom, hit, dirs
        sec = np.empty((len(due), self.sector_m.shape[1]))
        nd_ = np.empty(len(due))
        ndir = np.empty((len(due), 3))
        npt = np.empty((len(due), 3))
        pat = self.pat_start[due]
        _reduce(dist, hit, dirs, starts, counts, self.sector_of, pat, self.nsec[due], sec, nd_, ndir, npt)
        self.sector_m[due] = sec
        self.nearest_m[due] = nd_
        self.nearest_dir_w[due] = ndir
        self.nearest_w[due] = npt
        self.min_seen_m[due] = np.minimum(self.min_seen_m[due], nd_)
        self.origin_w[due] = origins
        self.t_scan[due] = t
        self.scans[due] += 1
        if self.log_path is not None:
            logd = due[self.next_log[due] <= t + 1e-9]
            if logd.size:
                self._log(logd, t)
                self.next_log[logd] = np.maximum(self.next_log[logd] + self.log_every[logd], t + 1e-9)

    def _noise(self, due, owner, dist, hit, dirs, origins):
        sig = self.noise[due][owner]
        drop = self.dropout[due][owner]
        finite = np.isfinite(dist)
        n = self.rng.standard_normal(len(dist)) * sig
        dist = np.where(finite, np.maximum(dist + n, 0.0), dist)
        lost = self.rng.random(len(dist)) < drop
        dist = np.where(lost, np.inf, dist)
        fin = np.isfinite(dist)
        hit = np.full_like(hit, np.nan)
        hit[fin] = origins[owner[fin]] + dirs[fin] * dist[fin, None]
        return dist, hit

    # ------------------------------------------------------------------------------------------ access
    def scan(self, vehicle: int) -> dict[str, Any]:
        """The latest scan of ``vehicle``: ``t``, ``scan`` (index), ``origin_w`` (3,), ``dist`` (R,) m
        (inf = no return), ``hit_w`` (R, 3), ``dir_w`` (R, 3), ``geom`` (R,) — views, valid until the next
        scan."""
        k = self.slot[vehicle]
        a, n = self.out_start[k], self.n_rays[k]
        s = slice(a, a + n)
        return {
            "t": float(self.t_scan[k]),
            "scan": int(self.scans[k]) - 1,
            "origin_w": self.origin_w[k],
            "dist": self.dist[s],
            "hit_w": self.hit_w[s],
            "dir_w": self.dir_w[s],
            "geom": self.geom[s],
        }

    def nearest_column(self, n: int) -> np.ndarray:
        """(n,) nearest-obstacle distance per vehicle (NaN: no LiDAR; inf: nothing within range)."""
        col = np.full(n, np.nan)
        col[self.vehicles] = self.nearest_m
        return col

    # --------------------------------------------------------------------------------------------- log
    def _log(self, idx: np.ndarray, t: float) -> None:
        for s in idx:
            a, n = self.out_start[s], self.n_rays[s]
            dd = self.dist[a : a + n]
            ok = np.isfinite(dd)
            m = int(ok.sum())
            if m == 0:
                continue
            p = self.hit_w[a : a + n][ok]
            self._buf.append(
                {
                    "scan": np.full(m, self.scans[s] - 1, dtype=np.int64),
                    "vehicle": np.full(m, self.names[self.vehicles[s]]),
                    "t": np.full(m, t),
                    "x": p[:, 0].copy(),
                    "y": p[:, 1].copy(),
                    "z": p[:, 2].copy(),
                    "distance": dd[ok].copy(),
                }
            )
            self._buf_rows += m
        if self._buf_rows >= LOG_ROWS_PER_GROUP:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one row group of ``lidar.parquet``."""
        if not self._buf or self.log_path is None:
            return
        cols = {k: np.concatenate([b[k] for b in self._buf]) for k in self._buf[0]}
        table = pa.table(cols)
        if self._writer is None:
            self._writer = pq.ParquetWriter(self.log_path, table.schema)
        self._writer.write_table(table)
        self.rows_logged += table.num_rows
        self._buf = []
        self._buf_rows = 0

    def close(self) -> None:
        """Flush and close ``lidar.parquet`` (an empty file with the schema if nothing was hit)."""
        if self.log_path is None:
            return
        self.flush()
        if self._writer is None:
            schema = pa.schema(
                [("scan", pa.int64()), ("vehicle", pa.string()), ("t", pa.float64()), ("x", pa.float64()),
                 ("y", pa.float64()), ("z", pa.float64()), ("distance", pa.float64())]
            )  # fmt: skip
            self._writer = pq.ParquetWriter(self.log_path, schema)
        self._writer.close()
        self.log_path = None

    def summary(self) -> dict[str, Any]:
        """Per-vehicle scan counts and nearest distances; rays cast and their cast rate."""
        per = {
            str(self.names[v]): {
                "scans": int(self.scans[k]),
                "rays_per_scan": int(self.n_rays[k]),
                "scan_period_s": round(float(self.period[k]), 6),
                "min_distance_m": None
                if not np.isfinite(self.min_seen_m[k])
                else round(float(self.min_seen_m[k]), 3),
            }
            for k, v in enumerate(self.vehicles)
        }
        return {
            "vehicles": per,
            "rays_cast": int(self.rays_cast),
            "cast_rays_per_s": round(self.rays_timed / self.cast_wall_s) if self.cast_wall_s > 0 else None,
            "points_logged": int(self.rows_logged),
        }
