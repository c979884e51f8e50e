"""The sensors extension: when any vehicle carries a LiDAR or a depth camera, a ``sensors`` stage scans every
due LiDAR after the physics step (one batched ray cast per tick), the ``lidar_nearest_m`` telemetry column
reports the nearest obstacle, ``lidar.parquet`` gets the decimated point clouds and photos go to
``images/<vehicle>/``. Behaviours reach it with :func:`sensors_of` (``sim.extension(Sensors)``).

Contracts (:mod:`skyemu.ext.contracts`): :class:`~skyemu.ext.contracts.LidarView` (``lidar_points_w``) and
:class:`~skyemu.ext.contracts.DepthView` (``depth_image``), which the live viewer draws.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from skyemu.ext.base import Extension, register_extension
from skyemu.sensors.camera import DepthCameras
from skyemu.sensors.lidar import Lidar
from skyemu.sensors.raycast import RayCaster

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation


class Sensors(Extension):
    """LiDARs (:attr:`lidar`, None without any) and depth cameras (:attr:`cameras`) of a run."""

    name = "sensors"

    def __init__(self, sim: Simulation, lidar_idx: list[int], cam_idx: list[int]) -> None:
        super().__init__(sim)
        model = sim.model
        self.caster = RayCaster(model, sim.state.data)
        bodies = np.array(
            [mujoco.mj_name2id(model.mj, mujoco.mjtObj.mjOBJ_BODY, name) for name in model.names],
            dtype=np.int32,
        )
        self.bodies = bodies
        self.lidar: Lidar | None = (
            Lidar(sim, self.caster, lidar_idx, bodies[lidar_idx]) if lidar_idx else None
        )
        self.cameras: DepthCameras | None = (
            DepthCameras(sim, self.caster, cam_idx, bodies[cam_idx]) if cam_idx else None
        )
        if self.lidar is not None:
            sim.fill("sensors", self.lidar.step)

    def telemetry_columns(self) -> dict[str, np.ndarray]:
        n = self.sim.model.n
        col = self.lidar.nearest_column(n) if self.lidar is not None else np.full(n, np.nan)
        return {"lidar_nearest_m": col}

    def capture(self, vehicle: int) -> np.ndarray | None:
        """Take a depth photo with ``vehicle``'s camera now; None if it has none."""
        if self.cameras is None or not self.cameras.has(vehicle):
            return None
        return self.cameras.capture(vehicle)[0]

    def lidar_points_w(self, i: int) -> np.ndarray:
        """(M, 3) world-frame hits (m) of vehicle ``i``'s latest LiDAR scan ((0, 3) without LiDAR / scan)."""
        if self.lidar is None or i not in self.lidar.slot:
            return np.zeros((0, 3))
        sc = self.lidar.scan(i)
        return sc["hit_w"][np.isfinite(sc["dist"])].copy()

    def depth_image(self, i: int) -> np.ndarray | None:
        """(H, W) depth (m, 0 = no data) of vehicle ``i``'s latest photo; None before the first one."""
        if self.cameras is None:
            return None
        return self.cameras.latest.get(i)

    def summary(self) -> dict[str, Any] | None:
        out: dict[str, Any] = {}
        if self.lidar is not None:
            out["lidar"] = self.lidar.summary()
        if self.cameras is not None:
            out["camera"] = self.cameras.summary()
        return out

    def close(self) -> None:
        if self.lidar is not None:
            self.lidar.close()


def sensors_of(sim: Simulation) -> Sensors | None:
    """The sensors extension of ``sim`` (None when no vehicle carries a sensor)."""
    return sim.extension(Sensors)


@register_extension
def _factory(sim: Simulation) -> Sensors | None:
    model = sim.model
    lidar_idx = [i for i in range(model.n) if model.player(i).has_lidar()]
    cam_idx = [i for i in range(model.n) if model.player(i).has_depth_camera()]
    if not lidar_idx and not cam_idx:
        return None
    return Sensors(sim, lidar_idx, cam_idx)
