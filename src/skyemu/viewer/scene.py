"""The 3-D scene: the compiled world as batched meshes (drawn once) and the vehicles posed every frame.

One batched mesh per kind of thing (buildings, trunks, crowns, pads, streets, masts, coverage discs, drones,
cars, targets), so 200 drones cost one instanced draw call and one (N, 3) + (N, 4) array per frame. Only the
selected vehicle has a label, LiDAR hits and a highlighted colour.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Any

import numpy as np

from skyemu.model.world import PAD_RGBA, WorldModel
from skyemu.scenario.schema import PAD_THICKNESS
from skyemu.viewer import geometry as geo
from skyemu.viewer.frame import Frame

DRONE_RGB = (40, 40, 48)
DRONE_IDLE_RGB = (120, 120, 130)
SELECTED_RGB = (255, 200, 0)
CAR_RGB = (25, 64, 205)
TARGET_RGB = (230, 30, 60)
TRAIL_S = 30.0  #: s of trail kept per vehicle
TRAIL_HZ = 2.0  #: trail samples per simulated second


def rssi_rgb(rssi_dbm: np.ndarray) -> np.ndarray:
    """(K, 3) uint8 colours from RSSI: green at −50 dBm and above, through yellow, red at −90 and below."""
    u = np.clip((np.nan_to_num(rssi_dbm, nan=-100.0) + 90.0) / 40.0, 0.0, 1.0)
    r = np.clip(2.0 * (1.0 - u), 0, 1)
    g = np.clip(2.0 * u, 0, 1)
    return (np.stack([r, g, np.zeros_like(u)], axis=1) * 230).astype(np.uint8)


class SceneView:
    """Builds the static world in ``server.scene`` and poses the vehicles with :meth:`update`.

    Args:
        server: a ``viser.ViserServer``.
        model: the compiled world.
        coverage_m: (B,) coverage radius per base station, m (NaN: not drawn).
    """

    def __init__(self, server: Any, model: WorldModel, coverage_m: np.ndarray | None = None) -> None:
        self.server = server
        self.model = model
        self.n, self.nd = model.n, model.n_drones
        sc = server.scene
        sc.set_up_direction("+z")
        self._static(sc, coverage_m)
        self._dynamic(sc)
        self.trails: deque[np.ndarray] = deque(maxlen=int(TRAIL_S * TRAIL_HZ))
        self._trail_t = -math.inf
        self._trail_sent = -math.inf
        self.selected = 0
        self.show_trails = True
        self.show_links = True

    # ------------------------------------------------------------------------------------------ static
    def _static(self, sc: Any, coverage_m: np.ndarray | None) -> None:
        m = self.model
        w = m.scenario.world
        assert w is not None
        cx, cy = w.origin[0] + w.size[0] / 2, w.origin[1] + w.size[1] / 2
        sc.add_box(
            "/world/ground",
            color=(89, 115, 77),
            dimensions=(w.size[0], w.size[1], 0.1),
            position=(cx, cy, -0.05),
            cast_shadow=False,
        )
        box_v, box_f = geo.box()
        cyl_v, cyl_f = geo.cylinder(16)
        sph_v, sph_f = geo.sphere(1)
        if m.streets:
            pos = np.array([[s.center[0], s.center[1], 0.01] for s in m.streets])
            scl = np.array([[s.size[0], s.size[1], 0.02] for s in m.streets])
            sc.add_batched_meshes_simple(
                "/world/streets", box_v, box_f, geo.yaw_wxyz(np.zeros(len(pos))), pos,
                batched_scales=scl, batched_colors=(60, 60, 64), cast_shadow=False, lod="off",
            )  # fmt: skip
        if m.buildings:
            b = m.buildings
            pos = np.array([[x.center[0], x.center[1], x.size[2] / 2] for x in b])
            scl = np.array([list(x.size) for x in b])
            shade = np.clip(140 + 60 * (scl[:, 2] / max(scl[:, 2].max(), 1.0)), 0, 255)
            col = np.stack([shade, shade * 0.97, shade * 0.93], axis=1).astype(np.uint8)
            yaw = np.radians([x.yaw_deg for x in b])
            sc.add_batched_meshes_simple(
                "/world/buildings", box_v, box_f, geo.yaw_wxyz(yaw), pos,
                batched_scales=scl, batched_colors=col, flat_shading=True, lod="off",
            )  # fmt: skip
        if m.trees:
            t = m.trees
            trunk_h = np.array([max(x.height - 1.6 * x.crownRadius, 0.5) for x in t])
            tp = np.array([[x.pos[0], x.pos[1], h / 2] for x, h in zip(t, trunk_h, strict=True)])
            ts = np.array([[x.trunkRadius, x.trunkRadius, h] for x, h in zip(t, trunk_h, strict=True)])
            q = geo.yaw_wxyz(np.zeros(len(t)))
            sc.add_batched_meshes_simple(
                "/world/trunks",
                cyl_v,
                cyl_f,
                q,
                tp,
                batched_scales=ts,
                batched_colors=(102, 66, 33),
                lod="off",
            )
            cp = np.array([[x.pos[0], x.pos[1], x.height - x.crownRadius] for x in t])
            cs = np.array([x.crownRadius for x in t])
            sc.add_batched_meshes_simple(
                "/world/crowns", sph_v, sph_f, q, cp, batched_scales=cs, batched_colors=(38, 128, 38),
                flat_shading=True, lod="off",
            )  # fmt: skip
        if m.pads:
            pads = list(m.pads.values())
            pos = np.array([[p.top_w[0], p.top_w[1], p.top_w[2] - PAD_THICKNESS / 2 + 0.01] for p in pads])
            scl = np.array([[p.size, p.size, PAD_THICKNESS] for p in pads])
            col = (np.array([PAD_RGBA[p.kind][:3] for p in pads]) * 255).astype(np.uint8)
            sc.add_batched_meshes_simple(
                "/world/pads", box_v, box_f, geo.yaw_wxyz(np.radians([p.yaw_deg for p in pads])), pos,
                batched_scales=scl, batched_colors=col, lod="off",
            )  # fmt: skip
        objs = list(w.objects)
        if objs:
            pos = np.array([[o.pos[0], o.pos[1], o.pos[2] + o.size[2] / 2] for o in objs])
            scl = np.array([list(o.size) for o in objs])
            sc.add_batched_meshes_simple(
                "/world/objects", box_v, box_f, geo.yaw_wxyz(np.radians([o.yaw_deg for o in objs])), pos,
                batched_scales=scl, batched_colors=(128, 102, 77), lod="off",
            )  # fmt: skip
        bss = m.base_stations
        self.bs_antenna = np.array([bs.antenna_pos() for bs in bss], dtype=float).reshape(-1, 3)
        if bss:
            pos = np.array([[bs.pos[0], bs.pos[1], bs.pos[2] + bs.mastHeight / 2] for bs in bss])
            scl = np.array([[0.3, 0.3, bs.mastHeight] for bs in bss])
            q = geo.yaw_wxyz(np.zeros(len(bss)))
            sc.add_batched_meshes_simple(
                "/world/masts",
                cyl_v,
                cyl_f,
                q,
                pos,
                batched_scales=scl,
                batched_colors=(180, 180, 190),
                lod="off",
            )
            sc.add_batched_meshes_simple(
                "/world/antennas", sph_v, sph_f, q, self.bs_antenna, batched_scales=np.full(len(bss), 0.8),
                batched_colors=(240, 240, 255), lod="off",
            )  # fmt: skip
            for k, bs in enumerate(bss):
                sc.add_label(f"/world/bs_labels/{k}", bs.name, position=self.bs_antenna[k] + (0, 0, 1.5))
        self.coverage = None
        self.set_coverage(coverage_m)

    def set_coverage(self, coverage_m: np.ndarray | None) -> None:
        """Draw (or redraw) translucent coverage discs of radius ``coverage_m`` (B,) m around the masts."""
        bss = self.model.base_stations
        if coverage_m is None or not bss:
            return
        r = np.asarray(coverage_m, float).ravel()
        ok = np.isfinite(r[: len(bss)]) & (r[: len(bss)] > 0)
        if not ok.any():
            return
        cyl_v, cyl_f = geo.cylinder(48)
        centre = np.array([[bs.pos[0], bs.pos[1], 0.05] for bs in bss])[ok]
        scl = np.column_stack([r[: len(bss)][ok], r[: len(bss)][ok], np.full(ok.sum(), 0.05)])
        self.coverage = self.server.scene.add_batched_meshes_simple(
            "/world/coverage", cyl_v, cyl_f, geo.yaw_wxyz(np.zeros(ok.sum())), centre,
            batched_scales=scl, batched_colors=(60, 160, 255), opacity=0.18, cast_shadow=False,
            receive_shadow=False, lod="off",
        )  # fmt: skip

    # ----------------------------------------------------------------------------------------- dynamic
    def _dynamic(self, sc: Any) -> None:
        m = self.model
        n, nd = self.n, self.nd
        spawn_q = geo.yaw_wxyz(m.spawn_yaw)
        self.drones = self.cars = None
        if nd:
            af0 = m.airframes[0]
            mesh = geo.quadrotor(af0.arm, af0.rotor_radius, af0.half_size)
            self.drone_scale = np.array([af.arm / af0.arm for af in m.airframes])
            self._drone_colors = np.tile(np.array(DRONE_RGB, np.uint8), (nd, 1))
            self.drones = sc.add_batched_meshes_simple(
                "/vehicles/drones", *mesh, spawn_q[:nd], m.spawn_pos_w[:nd],
                batched_scales=self.drone_scale, batched_colors=self._drone_colors, lod="off",
            )  # fmt: skip
            self.drones.on_click(self._clicked)
        if n > nd:
            self.cars = sc.add_batched_meshes_simple(
                "/vehicles/cars", *geo.car(), spawn_q[nd:], m.spawn_pos_w[nd:],
                batched_colors=(CAR_RGB), lod="off",
            )  # fmt: skip
            self.cars.on_click(self._clicked)
        sph_v, sph_f = geo.sphere(1)
        self.targets = (
            sc.add_batched_meshes_simple(
                "/vehicles/targets",
                sph_v,
                sph_f,
                spawn_q[:nd],
                m.spawn_pos_w[:nd],
                batched_scales=np.full(nd, 0.25),
                batched_colors=TARGET_RGB,
                opacity=0.7,
                lod="off",
                cast_shadow=False,
            )
            if nd
            else None
        )
        self.label = sc.add_label("/vehicles/selected_label", m.names[0] if n else "", anchor="bottom-left")
        self.trail_lines = None
        self.link_lines = None
        self.lidar = None
        self.click_callbacks: list[Any] = []
        self.set_vehicle_scale(3.0)

    def set_vehicle_scale(self, k: float) -> None:
        """Draw vehicles ``k`` times their size (they are small next to a city)."""
        self.vehicle_scale = float(k)
        if self.drones is not None:
            self.drones.batched_scales = (self.drone_scale * k).astype(np.float32)
        if self.cars is not None:
            self.cars.batched_scales = np.full(self.n - self.nd, k, np.float32)
        if self.targets is not None:
            self.targets.batched_scales = np.full(self.nd, 0.25 * k, np.float32)

    def _clicked(self, event: Any) -> None:
        """Select the vehicle nearest to the click ray."""
        if self._last_pos is None:
            return
        o = np.asarray(event.ray_origin, float)
        d = np.asarray(event.ray_direction, float)
        d /= np.linalg.norm(d) + 1e-12
        rel = self._last_pos - o
        along = np.clip(rel @ d, 0.0, None)
        dist = np.linalg.norm(rel - along[:, None] * d, axis=1) / np.maximum(along, 1.0)  # angular
        i = int(np.argmin(dist))
        for cb in self.click_callbacks:
            cb(i)

    _last_pos: np.ndarray | None = None

    def update(self, f: Frame, selected: int) -> None:
        """Pose every vehicle as in ``f``; highlight and label vehicle ``selected``."""
        nd = self.nd
        self._last_pos = f.pos
        if self.drones is not None:
            col = self._drone_colors
            col[:] = DRONE_RGB
            col[~f.armed[:nd]] = DRONE_IDLE_RGB
            if selected < nd:
                col[selected] = SELECTED_RGB
            self.drones.batched_positions = f.pos[:nd].astype(np.float32)
            self.drones.batched_wxyzs = f.wxyz[:nd].astype(np.float32)
            self.drones.batched_colors = col
        if self.cars is not None:
            self.cars.batched_positions = f.pos[nd:].astype(np.float32)
            self.cars.batched_wxyzs = f.wxyz[nd:].astype(np.float32)
        if self.targets is not None:
            self.targets.batched_positions = f.target[:nd, 0:3].astype(np.float32)
        if 0 <= selected < f.n:
            self.label.text = self.model.names[selected]
            self.label.position = tuple(f.pos[selected] + (0.0, 0.0, 0.4 * self.vehicle_scale))
        self._links(f)
        self._trails(f)
        self._lidar(f)

    def _links(self, f: Frame) -> None:
        if len(self.bs_antenna) == 0:
            return
        ok = (f.serving >= 0) & (f.serving < len(self.bs_antenna)) & self.show_links
        if not ok.any():
            if self.link_lines is not None:
                self.link_lines.visible = False
            return
        pts = np.stack([f.pos[ok], self.bs_antenna[f.serving[ok]]], axis=1).astype(np.float32)
        col = np.repeat(rssi_rgb(f.rssi_dbm[ok])[:, None, :], 2, axis=1)
        if self.link_lines is None or len(self.link_lines.points) != len(pts):
            if self.link_lines is not None:
                self.link_lines.remove()
            self.link_lines = self.server.scene.add_line_segments("/network/links", pts, col, thickness=0.12)
        else:
            self.link_lines.points = pts
            self.link_lines.colors = col
            self.link_lines.visible = True

    def _trails(self, f: Frame) -> None:
        if f.t < self._trail_t:  # replay went back in time
            self.reset_trails()
        if f.t - self._trail_t >= 1.0 / TRAIL_HZ:  # sample in simulated time
            self._trail_t = f.t
            self.trails.append(f.pos.copy())
        now = time.perf_counter()
        if now - self._trail_sent < 1.0 / TRAIL_HZ:  # send at most TRAIL_HZ per wall second
            return
        self._trail_sent = now
        if not self.show_trails or len(self.trails) < 2:
            if self.trail_lines is not None:
                self.trail_lines.visible = False
            return
        h = np.stack(self.trails)  # (K, N, 3)
        pts = np.stack([h[:-1], h[1:]], axis=2).reshape(-1, 2, 3).astype(np.float32)  # (K-1)·N segments
        if self.trail_lines is None or len(self.trail_lines.points) != len(pts):
            if self.trail_lines is not None:
                self.trail_lines.remove()
            self.trail_lines = self.server.scene.add_line_segments(
                "/vehicles/trails", pts, (255, 140, 0), thickness=0.06
            )
        else:
            self.trail_lines.points = pts
            self.trail_lines.visible = True

    def reset_trails(self) -> None:
        """Forget the trail history (after a replay seek)."""
        self.trails.clear()
        self._trail_t = -math.inf

    def _lidar(self, f: Frame) -> None:
        pts = f.lidar_w
        if pts is None or len(pts) == 0:
            if self.lidar is not None:
                self.lidar.visible = False
            return
        if self.lidar is None or len(self.lidar.points) != len(pts):
            if self.lidar is not None:
                self.lidar.remove()
            self.lidar = self.server.scene.add_point_cloud(
                "/sensors/lidar", pts, colors=(0, 230, 255), point_size=0.25
            )
        else:
            self.lidar.points = pts
            self.lidar.visible = True
