"""The control panel: vehicle selection, indicators of the selected vehicle (the original HUD), fleet table,
live altitude / RSSI plots over the last minutes, the latest depth image, follow camera."""

from __future__ import annotations

import html
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from skyemu.model.world import WorldModel
from skyemu.viewer.frame import Frame, rssi_bars

PLOT_WINDOW_S = 120.0  #: s of history in the plots
HISTORY_HZ = 2.0  #: samples per simulated second kept for the plots
INDICATOR_HZ = 5.0  #: indicator text refreshes per wall second
TABLE_HZ = 1.0  #: fleet table / plot refreshes per wall second
FOLLOW_BACK_M, FOLLOW_UP_M = 12.0, 6.0  #: follow camera offset behind / above the vehicle

History = Callable[[int], tuple[np.ndarray, np.ndarray, np.ndarray]]


class LiveHistory:
    """Ring buffers of altitude and RSSI for every vehicle (HISTORY_HZ over PLOT_WINDOW_S), fed by frames."""

    def __init__(self, n: int) -> None:
        self.k = int(PLOT_WINDOW_S * HISTORY_HZ)
        self.t = np.full(self.k, np.nan)
        self.alt = np.full((self.k, n), np.nan)
        self.rssi = np.full((self.k, n), np.nan)
        self.count = 0
        self.last = -math.inf

    def add(self, f: Frame) -> None:
        """Sample ``f`` if at least 1/HISTORY_HZ simulated seconds passed since the last sample."""
        if f.t - self.last < 1.0 / HISTORY_HZ:
            return
        self.last = f.t
        j = self.count % self.k
        self.t[j] = f.t
        self.alt[j] = f.pos[:, 2]
        self.rssi[j] = f.rssi_dbm
        self.count += 1

    def __call__(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, altitude, rssi) of vehicle ``i`` in time order."""
        m = min(self.count, self.k)
        order = (np.arange(m) + (self.count - m)) % self.k
        return self.t[order], self.alt[order, i], self.rssi[order, i]


def _fmt(x: float, spec: str, unit: str = "") -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:{spec}}{unit}"


class Panel:
    """GUI of one server. ``history(i)`` gives the plot data of vehicle ``i``.

    Read :attr:`selected` (vehicle index) and :attr:`follow`; call :meth:`update` with each frame.
    """

    def __init__(self, server: Any, model: WorldModel, history: History, title: str = "skyemu") -> None:
        self.server = server
        self.model = model
        self.history = history
        self.names = model.names
        self.bs_names = [bs.name for bs in model.base_stations]
        gui = server.gui
        gui.configure_theme(titlebar_content=None, control_width="large", dark_mode=False)
        self.selected = 0
        self.follow = False
        self.on_select: list[Callable[[int], None]] = []
        self.speed_folder = gui.add_folder("Run")
        with gui.add_folder("Vehicle"):
            self.dropdown = gui.add_dropdown(
                "Selected", tuple(self.names) or ("-",), initial_value=self.names[0]
            )
            self.follow_box = gui.add_checkbox("Follow camera", False)
            self.trails_box = gui.add_checkbox("Trails (30 s)", True)
            self.links_box = gui.add_checkbox("Links to base station", True)
            self.size_slider = gui.add_slider(
                "Vehicle size ×", min=1.0, max=10.0, step=0.5, initial_value=3.0
            )
            self.indicators = gui.add_markdown("…")
            self.depth = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="depth camera", visible=False)
        with gui.add_folder("Plots"):
            empty = (np.array([0.0, 1.0]), np.array([np.nan, np.nan]))
            x_axis = {"label": "simulation time (s)"}
            self.alt_plot = gui.add_uplot(
                data=empty,
                series=({"label": "t (s)"}, {"label": "altitude (m)", "stroke": "#1f5eea", "width": 2}),
                scales={"x": {"time": False}},
                axes=(x_axis, {"label": "m"}),
                title="altitude",
                height=150,
            )
            self.rssi_plot = gui.add_uplot(
                data=empty,
                series=({"label": "t (s)"}, {"label": "RSSI (dBm)", "stroke": "#d6336c", "width": 2}),
                scales={"x": {"time": False}},
                axes=(x_axis, {"label": "dBm"}),
                title="RSSI",
                height=150,
            )
        with gui.add_folder("Fleet", expand_by_default=model.n <= 20):
            self.table = gui.add_html("")
        self.dropdown.on_update(lambda _: self._select(self.names.index(self.dropdown.value)))
        self.follow_box.on_update(lambda _: setattr(self, "follow", bool(self.follow_box.value)))
        self._t_ind = self._t_table = -math.inf

    def select(self, i: int) -> None:
        """Select vehicle ``i`` (also from a click in the scene)."""
        if not 0 <= i < len(self.names):
            return
        if self.dropdown.value != self.names[i]:
            self.dropdown.value = self.names[i]
        self._select(i)

    def _select(self, i: int) -> None:
        if i == self.selected:
            return
        self.selected = i
        self._t_ind = self._t_table = -math.inf
        for cb in self.on_select:
            cb(i)

    # -------------------------------------------------------------------------------------- updating
    def update(self, f: Frame, extra: str = "") -> None:
        """Refresh what is due (indicators at INDICATOR_HZ, table and plots at TABLE_HZ, wall clock)."""
        now = time.perf_counter()
        i = self.selected
        if self.follow and 0 <= i < f.n:
            self._follow(f, i)
        if now - self._t_ind >= 1.0 / INDICATOR_HZ:
            self._t_ind = now
            self.indicators.content = self.indicator_text(f, i) + extra
            self._depth(f)
        if now - self._t_table >= 1.0 / TABLE_HZ:
            self._t_table = now
            self.table.content = self.fleet_html(f)
            t, alt, rssi = self.history(i)
            if len(t) >= 2:
                self.alt_plot.data = (t, alt)
                self.rssi_plot.data = (t, np.nan_to_num(rssi, nan=np.nan))

    def indicator_text(self, f: Frame, i: int) -> str:
        """Markdown of the original HUD for vehicle ``i``."""
        if not 0 <= i < f.n:
            return ""
        roll, pitch, yaw = f.euler_deg(i)
        speed = float(np.linalg.norm(f.vel[i]))
        rssi = float(f.rssi_dbm[i])
        bars = rssi_bars(rssi)
        bar_txt = f"({bars}/4 bars)" if math.isfinite(rssi) else ""
        serving = int(f.serving[i])
        bs = self.bs_names[serving] if 0 <= serving < len(self.bs_names) else "–"
        pkg = f.package[i] if f.package and f.package[i] else ("yes" if f.payload_kg[i] > 0 else "none")
        if f.payload_kg[i] > 0:
            pkg += f" ({f.payload_kg[i]:.1f} kg)"
        status = f.status[i] if f.status and f.status[i] else ("flying" if f.armed[i] else "idle")
        rows = [
            ("vehicle", f"**{html.escape(self.names[i])}** ({self.model.vehicles[i].kind})"),
            ("sim time", f"{f.t:.1f} s"),
            ("mission / task", f"{html.escape(status)} / {html.escape(f.task[i])}"),
            ("altitude", f"{f.pos[i, 2]:.2f} m"),
            ("speed", f"{speed:.2f} m/s"),
            ("roll / pitch / yaw", f"{roll:.1f}° / {pitch:.1f}° / {yaw:.1f}°"),
            ("battery", f"{_fmt(f.battery_pct[i], '.0f', ' %')} · {_fmt(f.battery_v[i], '.2f', ' V')}"),
            ("signal", f"{_fmt(rssi, '.1f', ' dBm')} {bar_txt}"),
            ("serving BS", bs),
            ("package", html.escape(pkg)),
        ]
        return "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)

    def fleet_html(self, f: Frame) -> str:
        """One line per vehicle: task, battery, RSSI."""
        rows = []
        for i in range(f.n):  # display rate, ≤ 1 Hz
            sel = ' style="background:#fff3bf"' if i == self.selected else ""
            rows.append(
                f"<tr{sel}><td>{html.escape(self.names[i])}</td><td>{html.escape(f.task[i])}</td>"
                f"<td>{_fmt(f.battery_pct[i], '.0f', '%')}</td><td>{_fmt(f.rssi_dbm[i], '.0f')}</td></tr>"
            )
        return (
            '<table style="width:100%;font-size:0.8em;border-collapse:collapse">'
            "<tr><th align=left>vehicle</th><th align=left>task</th><th>battery</th><th>RSSI dBm</th></tr>"
            + "".join(rows)
            + "</table>"
        )

    def _depth(self, f: Frame) -> None:
        img = f.depth
        if img is None or img.size == 0:
            self.depth.visible = False
            return
        a = np.asarray(img)
        if a.dtype != np.uint8:  # metres or 16-bit: near = white, as the original's preview
            a = a.astype(float)
            top = np.nanmax(a) if np.isfinite(a).any() else 1.0
            a = (255 * (1.0 - np.clip(np.nan_to_num(a, nan=top) / max(top, 1e-6), 0, 1))).astype(np.uint8)
        if a.ndim == 2:
            a = np.repeat(a[:, :, None], 3, axis=2)
        self.depth.image = a
        self.depth.visible = True

    def _follow(self, f: Frame, i: int) -> None:
        p = f.pos[i]
        yaw = math.radians(f.euler_deg(i)[2])
        eye = p + np.array([-FOLLOW_BACK_M * math.cos(yaw), -FOLLOW_BACK_M * math.sin(yaw), FOLLOW_UP_M])
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.position = eye
                client.camera.look_at = p


def set_initial_camera(server: Any, model: WorldModel) -> None:
    """Look at the world from the south-west, above."""
    w = model.scenario.world
    assert w is not None
    cx, cy = w.origin[0] + w.size[0] / 2, w.origin[1] + w.size[1] / 2
    span = max(w.size)
    server.initial_camera.position = (cx - 0.55 * span, cy - 0.75 * span, 0.6 * span)
    server.initial_camera.look_at = (cx, cy, 0.0)
    server.initial_camera.up = (0.0, 0.0, 1.0)


def wire(panel: Panel, scene: Any) -> None:
    """Connect the panel's controls to a :class:`~skyemu.viewer.scene.SceneView` (and scene clicks back)."""
    scene.click_callbacks.append(panel.select)
    panel.trails_box.on_update(lambda _: setattr(scene, "show_trails", bool(panel.trails_box.value)))
    panel.links_box.on_update(lambda _: setattr(scene, "show_links", bool(panel.links_box.value)))
    panel.size_slider.on_update(lambda _: scene.set_vehicle_scale(panel.size_slider.value))
