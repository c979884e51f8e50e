"""Rendering of a learning environment: ``rgb_array`` from an offscreen MuJoCo camera, ``human`` in the
viser web viewer.

Offscreen rendering needs an OpenGL context without a display: set ``MUJOCO_GL=egl`` (or ``osmesa``)
before MuJoCo is first imported. ``human`` starts a viser server (``SKYEMU_VIEWER_PORT``, default 8080)
and draws each of the first 64 sub-envs' drones as a box, their origins on a grid 2 m apart; open the
printed address in a browser.
"""

from __future__ import annotations

import math
import os
from typing import Any

import mujoco
import numpy as np

WIDTH, HEIGHT = 640, 480
MAX_HUMAN_DRONES = 64  #: drones drawn in the viser view (a vector env may have thousands)
SHOWN_SPACING = 2.0  #: m between the drawn sub-envs' origins in the viser view


class BatchRenderer:
    """Renders sub-environment ``k`` of a batched core (anything with ``mj``, ``data``, ``origin_w``,
    ``pos_w``, ``quat_w``)."""

    def __init__(self, core: Any, mode: str) -> None:
        self.core = core
        self.mode = mode
        self._gl: mujoco.Renderer | None = None
        self._server: Any = None
        self._frames: list[Any] = []
        if mode == "rgb_array":
            from skyemu.envs.core import build_model

            self._vm = build_model(core.af, core.origin_w, core.dt, core.g, visual=True)
            self._vd = mujoco.MjData(self._vm)
            try:
                self._gl = mujoco.Renderer(self._vm, HEIGHT, WIDTH)
            except Exception as e:  # no OpenGL context
                raise RuntimeError(
                    f"offscreen rendering needs OpenGL without a display ({e}); set MUJOCO_GL=egl or "
                    "MUJOCO_GL=osmesa before importing skyemu/mujoco"
                ) from None
            self.camera = mujoco.MjvCamera()
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            self.camera.distance = 1.2
            self.camera.elevation = -20.0
            self.camera.azimuth = 135.0
        elif mode == "human":
            from skyemu.viewer.server import start_server

            port = int(os.environ.get("SKYEMU_VIEWER_PORT", "8080"))
            self._server = start_server("127.0.0.1", port)
            print(f"skyemu viewer: http://127.0.0.1:{self._server.get_port()}")
            sc = self._server.scene
            sc.add_grid("/ground", width=20.0, height=20.0)
            size = 8 * np.asarray(core.af.half_size)  # drawn 4× larger than the collision box
            m = min(core.n, MAX_HUMAN_DRONES)
            side = math.ceil(math.sqrt(m))
            #: where sub-env i's origin is drawn: a compact grid (the batch lies in a long row)
            self.shown_origin = np.zeros((m, 3))
            self.shown_origin[:, 0] = (np.arange(m) % side - (side - 1) / 2.0) * SHOWN_SPACING
            self.shown_origin[:, 1] = (np.arange(m) // side - (side - 1) / 2.0) * SHOWN_SPACING
            for i in range(m):
                self._frames.append(sc.add_box(f"/drone{i}", dimensions=tuple(size), color=(40, 40, 50)))

    def render(self, k: int = 0) -> np.ndarray | None:
        """An (H, W, 3) uint8 image following sub-env ``k``'s drone (``rgb_array``), or update the view."""
        c = self.core
        if self._gl is not None:
            self._vd.qpos[:] = c.data.qpos
            mujoco.mj_kinematics(self._vm, self._vd)
            self.camera.lookat[:] = c.pos_w[k]  # follows the drone
            self._gl.update_scene(self._vd, self.camera)
            return self._gl.render().copy()
        for i, fr in enumerate(self._frames):
            fr.position = tuple(float(x) for x in c.pos_w[i] - c.origin_w[i] + self.shown_origin[i])
            fr.wxyz = tuple(float(x) for x in c.quat_w[i])
        return None

    def close(self) -> None:
        if self._gl is not None:
            self._gl.close()
            self._gl = None
        if self._server is not None:
            self._server.stop()
            self._server = None
