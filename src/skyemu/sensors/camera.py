"""Depth camera: a pinhole ray-cast depth image from ``depthCameraFeatures``, saved as PNGs.

The camera looks along the vehicle's x axis (forward), pitched down by ``tiltDeg``; ``fieldOfView`` is
vertical and pixels are square. Pixel (row v, column u) looks through its centre; depth is the *planar*
depth along the optical axis (what a depth buffer holds), in metres; pixels whose depth lies outside
[``nearClipPlane``, ``farClipPlane``] or that see nothing are 0 (no data).

Each capture writes ``images/<vehicle>/depth_<t>s.png`` (16-bit grey, millimetres, saturating at 65.535 m)
and ``depth_<t>s_preview.png`` (8-bit grey, near = white, no data = black, as the original's shader, but on
a logarithmic depth scale over [near, far] so that a 200 m far plane does not leave everything past 50 m
black), ``<t>`` being the simulation time with millisecond resolution.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image

from skyemu.scenario.schema import DepthCameraFeatures
from skyemu.sensors.lidar import level_rot
from skyemu.sensors.raycast import RayCaster

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

MM_MAX = 65535  #: largest 16-bit depth value, mm
PREVIEW_FLOOR = 48  #: grey of the far plane in previews (0 is kept for "no data")


def camera_rays(f: DepthCameraFeatures) -> np.ndarray:
    """(H·W, 3) unnormalised ray directions in the camera-mount frame (x forward, y left, z up), row-major
    from the top-left pixel, before the tilt; each has forward component 1, so planar depth = range/|d|."""
    w, h = f.pixelWidth, f.pixelHeight
    fpx = (h / 2) / math.tan(math.radians(f.fieldOfView) / 2)  # focal length, px
    u = (np.arange(w) + 0.5 - w / 2) / fpx  # right
    v = (np.arange(h) + 0.5 - h / 2) / fpx  # down
    uu, vv = np.meshgrid(u, v)
    return np.stack([np.ones_like(uu), -uu, -vv], axis=-1).reshape(-1, 3)


def tilt_rot(tilt_deg: float) -> np.ndarray:
    """Rotation about the mount's y (left) axis pitching the optical axis down by ``tilt_deg``."""
    a = math.radians(tilt_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def depth_png(depth: np.ndarray) -> np.ndarray:
    """(H, W) uint16 millimetres of a depth image in metres (0 stays 0 = no data)."""
    mm = np.rint(np.nan_to_num(depth, nan=0.0) * 1000.0)
    return np.clip(mm, 0, MM_MAX).astype(np.uint16)


def preview_png(depth: np.ndarray, near: float, far: float) -> np.ndarray:
    """(H, W) uint8 grey of depths (m): 255 at ``near``, :data:`PREVIEW_FLOOR` at ``far`` (log scale), 0 where
    there is no data.

    Grey = F + (255 − F) · (1 − ln(d / near) / ln(far / near)): equal ratios of depth get equal steps of grey
    (a wall at 20 m and one at 40 m differ as much as 5 m and 10 m do), and the farthest surface stays a
    visible grey, distinct from the black of no data.
    """
    near = max(float(near), 1e-3)
    d = np.clip(np.where(depth > 0, depth, far), near, far)
    g = 1.0 - np.log(d / near) / math.log(max(far / near, 1.0 + 1e-9))
    grey = np.clip(np.rint(PREVIEW_FLOOR + (255.0 - PREVIEW_FLOOR) * g), PREVIEW_FLOOR, 255)
    return np.where(depth > 0, grey, 0).astype(np.uint8)


class DepthCameras:
    """Every depth camera of a run; :meth:`capture` takes a photo now."""

    def __init__(self, sim: Simulation, caster: RayCaster, vehicles: list[int], bodies: np.ndarray) -> None:
        self.sim = sim
        self.caster = caster
        self.vehicles = np.asarray(vehicles, dtype=np.int64)
        self.slot = {int(v): k for k, v in enumerate(self.vehicles)}
        self.body = np.asarray(bodies, dtype=np.int32)
        self.features: list[DepthCameraFeatures] = []
        self.rays: list[np.ndarray] = []
        for v in self.vehicles:
            f = sim.model.player(int(v)).depthCameraFeatures
            assert f is not None
            self.features.append(f)
            r = camera_rays(f) @ tilt_rot(f.tiltDeg).T
            self.rays.append(r)
        self.photos = np.zeros(len(self.vehicles), dtype=np.int64)
        self.files: list[str] = []
        self.latest: dict[int, np.ndarray] = {}  #: vehicle -> its latest photo (H, W) m

    def has(self, vehicle: int) -> bool:
        """Vehicle ``vehicle`` carries a depth camera."""
        return vehicle in self.slot

    def render(self, vehicle: int) -> np.ndarray:
        """(H, W) planar depth image of ``vehicle``'s camera now, m (0 = no data)."""
        k = self.slot[vehicle]
        f = self.features[k]
        d = self.sim.state.data
        b = self.body[k]
        xmat = d.xmat[b].reshape(3, 3)
        rot = level_rot(d.xmat[b][None])[0] if f.mount == "level" else xmat
        origin = d.xpos[b] + xmat @ np.asarray(f.offset)
        rays = self.rays[k]
        norm = np.linalg.norm(rays, axis=1)
        dirs = (rays / norm[:, None]) @ rot.T
        dist, _, _, _ = self.caster.cast(origin, dirs, f.farClipPlane * float(norm.max()), int(b))
        depth = dist / norm
        ok = np.isfinite(depth) & (depth >= f.nearClipPlane) & (depth <= f.farClipPlane)
        return np.where(ok, depth, 0.0).reshape(f.pixelHeight, f.pixelWidth)

    def capture(self, vehicle: int, save: bool = True) -> tuple[np.ndarray, Path | None]:
        """Take a photo with ``vehicle``'s camera: (depth (H, W) m, path of the 16-bit PNG or None when the
        run records nothing). Emits a ``photo`` event."""
        sim = self.sim
        k = self.slot[vehicle]
        f = self.features[k]
        depth = self.render(vehicle)
        self.latest[vehicle] = depth
        self.photos[k] += 1
        path: Path | None = None
        name = sim.model.names[vehicle]
        if save and sim.run_dir is not None:
            folder = sim.run_dir / "images" / name
            folder.mkdir(parents=True, exist_ok=True)
            stem = f"depth_{sim.t:010.3f}s"
            path = folder / f"{stem}.png"
            Image.fromarray(depth_png(depth)).save(path)
            Image.fromarray(preview_png(depth, f.nearClipPlane, f.farClipPlane)).save(
                folder / f"{stem}_preview.png"
            )
            self.files.append(str(path.relative_to(sim.run_dir)))
        valid = depth[depth > 0]
        sim.emit(
            "photo",
            vehicle=name,
            file=str(path.relative_to(sim.run_dir)) if path is not None and sim.run_dir else None,
            pos=[round(float(x), 3) for x in sim.state.data.xpos[self.body[k]]],
            valid_fraction=round(float(valid.size / depth.size), 4),
            min_depth_m=round(float(valid.min()), 3) if valid.size else None,
        )
        return depth, path

    def summary(self) -> dict[str, Any]:
        """Photos per vehicle."""
        names = self.sim.model.names
        return {"photos": {names[v]: int(self.photos[k]) for k, v in enumerate(self.vehicles)}}
