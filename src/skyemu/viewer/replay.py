"""Replay of a finished (or interrupted) run from its folder: ``skyemu view RUN_DIR``.

Reads ``scenario.resolved.json`` (the world is compiled again to draw it) and ``telemetry.parquet`` (poses,
targets, tasks, battery; ``rssi_dbm`` / ``serving`` columns when the network wrote them there), and, when
present, ``network.parquet`` (per node and tick: ``t``, ``node`` or ``vehicle``, ``rssi_dbm``, ``serving``
as a base-station name or index). Shows the same scene and panel as the live view, with a timeline
slider, play / pause and a speed choice.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from skyemu.ext.errors import SetupError
from skyemu.model.world import WorldModel, compile_world
from skyemu.scenario.errors import ScenarioError
from skyemu.scenario.loader import from_dict
from skyemu.viewer.frame import Frame
from skyemu.viewer.geometry import euler_to_wxyz

REPLAY_SPEEDS = ("0.5×", "1×", "2×", "5×", "10×", "20×")
DISPLAY_HZ = 20.0


class RunData:
    """A run folder as (T, N, …) arrays over telemetry times and vehicles (model order)."""

    def __init__(self, run_dir: str | Path) -> None:
        self.dir = Path(run_dir)
        scn_path, tel_path = self.dir / "scenario.resolved.json", self.dir / "telemetry.parquet"
        for p in (scn_path, tel_path):
            if not p.is_file():
                raise SetupError(
                    f"{self.dir} is not a run folder (no {p.name}); pass a folder made by skyemu run"
                )
        try:
            scn, _ = from_dict(json.loads(scn_path.read_text()), source=str(scn_path))
        except (ScenarioError, json.JSONDecodeError) as e:
            raise SetupError(f"{scn_path}: cannot be loaded again ({e})") from None
        self.model: WorldModel = compile_world(scn)
        try:
            tab = pq.read_table(tel_path).to_pydict()
        except Exception as e:
            raise SetupError(f"{tel_path}: unreadable ({e}); was the run killed with SIGKILL?") from None
        names = self.model.names
        index = {nm: i for i, nm in enumerate(names)}
        t_all = np.asarray(tab["t"], float)
        if t_all.size == 0:
            raise SetupError(f"{tel_path} has no rows")
        self.t = np.unique(t_all)
        ti = np.searchsorted(self.t, t_all)
        vi = np.array([index.get(v, -1) for v in tab["vehicle"]])
        ok = vi >= 0
        ti, vi = ti[ok], vi[ok]
        T, N = len(self.t), len(names)

        def grid(col: str, fill: float = math.nan) -> np.ndarray:
            out = np.full((T, N), fill)
            if col in tab:
                out[ti, vi] = np.asarray(tab[col], float)[ok]
            return out

        self.pos = np.stack([grid("x"), grid("y"), grid("z")], axis=2)
        self.vel = np.nan_to_num(np.stack([grid("vx"), grid("vy"), grid("vz")], axis=2))
        rpy = [np.nan_to_num(grid(c, 0.0)) for c in ("roll_deg", "pitch_deg", "yaw_deg")]
        self.wxyz = euler_to_wxyz(*(a.ravel() for a in rpy)).reshape(T, N, 4)
        self.target = np.stack([grid("target_x"), grid("target_y"), grid("target_z")], axis=2)
        self.battery_pct, self.battery_v = grid("battery_pct"), grid("battery_v")
        self.armed = grid("armed", 0.0) > 0
        task = np.full((T, N), "", dtype=object)
        if "task" in tab:
            task[ti, vi] = np.asarray(tab["task"], dtype=object)[ok]
        self.task = task
        self.rssi = grid("rssi_dbm")
        self.serving = np.full((T, N), -1.0)  # serving station index (network runs)
        if "serving_bs" in tab:  # telemetry: the station's name ("" none); runs before 0.2: its index
            bs = {b.name: float(k) for k, b in enumerate(self.model.base_stations)}
            raw = tab["serving_bs"]
            vals = np.array(
                [bs.get(v, -1.0) if isinstance(v, str) else -1.0 if v is None else float(v) for v in raw]
            )
            self.serving[ti, vi] = vals[ok]
        self.payload = np.nan_to_num(grid("payload_kg", 0.0))
        self._network(index)
        for a in (self.pos, self.target):  # fill vehicles missing at some ticks with their last pose
            for k in range(1, T):
                bad = np.isnan(a[k, :, 0])
                a[k, bad] = a[k - 1, bad]
            np.nan_to_num(a, copy=False)
        self.t_end = float(self.t[-1])

    def _network(self, index: dict[str, int]) -> None:
        path = self.dir / "network.parquet"
        if not path.is_file():
            return
        with contextlib.suppress(Exception):  # the network's file format is its own; read what we know
            tab = pq.read_table(path).to_pydict()
            who = tab.get("node") or tab.get("vehicle")
            if who is None or "t" not in tab:
                return
            vi = np.array([index.get(str(v), -1) for v in who])
            ti = np.clip(np.searchsorted(self.t, np.asarray(tab["t"], float)), 0, len(self.t) - 1)
            ok = vi >= 0
            if "rssi_dbm" in tab:
                self.rssi[ti[ok], vi[ok]] = np.asarray(tab["rssi_dbm"], float)[ok]
            key = "serving_index" if "serving_index" in tab else "serving" if "serving" in tab else None
            if key is not None:
                bs = {b.name: k for k, b in enumerate(self.model.base_stations)}
                raw = tab[key]
                vals = np.array(
                    [bs.get(v, -1) if isinstance(v, str) else (-1 if v is None else v) for v in raw]
                )
                self.serving[ti[ok], vi[ok]] = vals[ok]

    def frame(self, k: int) -> Frame:
        """The frame of telemetry tick ``k``."""
        tgt = np.zeros((self.pos.shape[1], 4))
        tgt[:, 0:3] = self.target[k]
        return Frame(
            t=float(self.t[k]),
            pos=self.pos[k],
            wxyz=self.wxyz[k],
            vel=self.vel[k],
            target=tgt,
            task=[str(x) for x in self.task[k]],
            battery_pct=self.battery_pct[k],
            battery_v=self.battery_v[k],
            armed=self.armed[k],
            rssi_dbm=self.rssi[k],
            serving=self.serving[k].astype(np.int64),
            payload_kg=self.payload[k],
        )

    def index(self, t: float) -> int:
        """Telemetry tick at or before ``t``."""
        return int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1))

    def history(self, i: int, t_now: float, window_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, altitude, rssi) of vehicle ``i`` over ``window_s`` seconds up to ``t_now``."""
        a, b = self.index(t_now - window_s), self.index(t_now) + 1
        step = max(1, (b - a) // 400)
        return self.t[a:b:step], self.pos[a:b:step, i, 2], self.rssi[a:b:step, i]


MAX_STEP_S = 0.25  #: s of wall time one replay frame may advance at most


class Replay:
    """Serves a :class:`RunData` on ``host:port``; :meth:`tick` advances the playback (call it in a loop)."""

    def __init__(self, run_dir: str | Path, host: str = "127.0.0.1", port: int = 8080) -> None:
        from skyemu.viewer.panel import PLOT_WINDOW_S, Panel, set_initial_camera, wire
        from skyemu.viewer.scene import SceneView
        from skyemu.viewer.server import start_server

        self.data = RunData(run_dir)
        self.server = start_server(host, port)
        self.host, self.port = host, self.server.get_port()
        try:
            model = self.data.model
            set_initial_camera(self.server, model)
            self.scene = SceneView(self.server, model)
            self.t = 0.0
            self.playing = True
            self.speed = 1.0
            self.panel = Panel(
                self.server, model, lambda i: self.data.history(i, self.t, PLOT_WINDOW_S), title="replay"
            )
            wire(self.panel, self.scene)
            gui = self.server.gui
            with self.panel.speed_folder:
                gui.add_markdown(f"replay of `{self.data.dir.name}` ({self.data.t_end:.1f} s)")
                self.play = gui.add_button("Pause")
                self.speed_choice = gui.add_button_group("Speed", REPLAY_SPEEDS)
                dt = float(np.median(np.diff(self.data.t))) if len(self.data.t) > 1 else 0.1
                self.slider = gui.add_slider(
                    "Time (s)", min=0.0, max=max(self.data.t_end, dt), step=dt, initial_value=0.0
                )
            self.play.on_click(lambda _: self._toggle())
            self.speed_choice.on_click(lambda e: setattr(self, "speed", float(e.target.value.rstrip("×"))))
            self.slider.on_update(self._seek)
        except BaseException:
            with contextlib.suppress(Exception):
                self.server.stop()
            raise
        self._wall = time.perf_counter()
        self._slider_wall = -math.inf

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def _toggle(self) -> None:
        self.playing = not self.playing
        if self.playing and self.t >= self.data.t_end:
            self.t = 0.0
            self.scene.reset_trails()
        self.play.label = "Pause" if self.playing else "Play"

    def _seek(self, event: Any) -> None:
        if event.client is None:  # our own slider update
            return
        self.seek(float(self.slider.value), play=self.playing)

    def seek(self, t: float, play: bool = True) -> None:
        """Jump to simulated time ``t`` (s) and play from there (or stay paused)."""
        self.t = min(max(t, 0.0), self.data.t_end)
        self._wall = time.perf_counter()
        self.scene.reset_trails()
        self.playing = play
        self.play.label = "Pause" if play else "Play"

    def tick(self) -> None:
        """Advance by the wall time since the last call × speed and draw."""
        now = time.perf_counter()
        if self.playing:
            # a stalled draw does not skip ahead: at most MAX_STEP_S of wall time per frame
            self.t = min(self.t + min(now - self._wall, MAX_STEP_S) * self.speed, self.data.t_end)
            if self.t >= self.data.t_end:
                self.playing = False
                self.play.label = "Play"
        self._wall = now
        f = self.data.frame(self.data.index(self.t))
        with self.server.atomic():
            self.scene.update(f, self.panel.selected)
        self.panel.update(f)
        if now - self._slider_wall > 0.25:
            self._slider_wall = now
            self.slider.value = round(f.t, 3)

    def serve_forever(self) -> None:
        """Play until interrupted (Ctrl-C)."""
        try:
            while True:
                self.tick()
                time.sleep(1.0 / DISPLAY_HZ)
        finally:
            self.close()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.server.stop()
