"""The live viewer extension: serves the run in the browser when ``sim.options["viewer"]`` is set.

Options (``sim.options["viewer"]``, from ``skyemu run --viewer --host --port``)::

    {"host": "127.0.0.1", "port": 8080, "rate_hz": 20, "speed": 1.0}

``speed`` is the initial speed: a number (× real time), ``"max"`` (as fast as possible) or ``"pause"``.
With a viewer attached the run is paced to the wall clock (``sim.pacer``; one is created at 1× if the run
has none) and the panel's speed buttons change it: pause, 1×, 2×, 5×, 10×, max.

The ``viewer`` stage runs every 1/rate_hz simulated seconds but does work at most rate_hz times per wall
second: it copies what is drawn into a :class:`~skyemu.viewer.frame.Frame` and hands it to a publisher
thread (latest frame wins), which talks to viser. The simulation never waits for a browser. Pause is the one
deliberate wait: the stage sleeps (still publishing) until another speed is chosen.
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import time
import traceback
from typing import TYPE_CHECKING, Any

import numpy as np

from skyemu.ext.base import Extension, register_extension
from skyemu.frames import euler_deg
from skyemu.sim.clock import Pacer

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

SPEEDS: dict[str, float] = {"pause": 0.0, "1×": 1.0, "2×": 2.0, "5×": 5.0, "10×": 10.0, "max": math.inf}
DEFAULT_RATE_HZ = 20.0


def _parse_speed(value: Any) -> float:
    if value is None:
        return 1.0
    if isinstance(value, str):
        key = value.strip().lower()
        if key in ("max", "inf"):
            return math.inf
        if key == "pause":
            return 0.0
        value = key.rstrip("×x")
    speed = float(value)
    if not speed >= 0:
        raise ValueError(f"viewer speed must be ≥ 0, 'max' or 'pause' (got {value!r})")
    return speed


class ViewerExtension(Extension):
    """Live 3-D view, indicators and speed control of a running simulation."""

    name = "viewer"

    def __init__(self, sim: Simulation, opts: dict[str, Any]) -> None:
        super().__init__(sim)
        from skyemu.ext.errors import SetupError
        from skyemu.viewer.server import start_server

        host = str(opts.get("host", "127.0.0.1"))
        port = int(opts.get("port", 8080))
        try:
            self.rate_hz = float(opts.get("rate_hz", DEFAULT_RATE_HZ))
            speed = _parse_speed(opts.get("speed", sim.pacer.speed if sim.pacer is not None else None))
        except (TypeError, ValueError) as e:
            raise SetupError(f"viewer options: {e}") from None
        if not self.rate_hz > 0:
            raise SetupError(f"viewer rate_hz must be > 0 (got {self.rate_hz})")
        self.server = start_server(host, port)
        self.host, self.port = host, self.server.get_port()
        try:
            self._build(sim, speed)
        except BaseException:
            with contextlib.suppress(Exception):
                self.server.stop()
            raise

    def _build(self, sim: Simulation, speed: float) -> None:
        from skyemu.viewer.frame import coverage_radii
        from skyemu.viewer.keyboard import KEY_HELP, TargetDriver
        from skyemu.viewer.panel import LiveHistory, Panel, set_initial_camera, wire
        from skyemu.viewer.scene import SceneView

        server, model = self.server, sim.model
        set_initial_camera(server, model)
        self.scene = SceneView(server, model, coverage_radii(sim, len(model.base_stations)))
        self.history = LiveHistory(model.n)
        self.panel = Panel(server, model, self.history)
        wire(self.panel, self.scene)
        self.panel.on_select.append(self._on_select)
        # speed: a pacer owned here; "max" detaches it from the run
        self.pacer = (
            sim.pacer if sim.pacer is not None else Pacer(1.0 / sim.scenario.physics.behaviorRate, 1.0)
        )
        self.speed = 1.0
        self.paused = False
        self._request: float | None = speed
        gui = server.gui
        with self.panel.speed_folder:
            self.speed_buttons = gui.add_button_group("Speed", tuple(SPEEDS))
            self.speed_text = gui.add_markdown("")
        self.speed_buttons.on_click(lambda e: setattr(self, "_request", SPEEDS[e.target.value]))
        # keyboard / gizmo target driving
        self.driver = TargetDriver(sim)
        self.gizmo = None
        self._dragging = False
        if self.driver.allowed.any():
            for key, what in KEY_HELP.items():
                cmd = gui.add_command(f"Target {what}", description=f"move the target ({key})", hotkey=key)
                cmd.on_trigger(lambda _e, k=key: self.driver.press(self.panel.selected, k))
            with gui.add_folder("Drive target"):
                gui.add_markdown(
                    "Keys: **U/J** forward/back, **H/K** left/right, **O/L** up/down, **Y/I** yaw "
                    "(camera: W/A/S/D/Q/E, arrows, mouse). Or drag the gizmo on the target."
                )
                grid = gui.add_button_group("Move", tuple(KEY_HELP))
                grid.on_click(lambda e: self.driver.press(self.panel.selected, e.target.value))
            self._make_gizmo(self.panel.selected)
        # the stage and the publisher thread
        self._slot: Any = None
        self._wake = threading.Event()
        self._stop = False
        self.frames = 0
        self.errors = 0
        self._last_wall = -math.inf
        self._thread = threading.Thread(target=self._publisher, name="skyemu-viewer", daemon=True)
        self._thread.start()
        sim.fill("viewer", self._stage, rate_hz=self.rate_hz)

    # ------------------------------------------------------------------------------------- selection
    def _on_select(self, i: int) -> None:
        if self.driver.allowed.any():
            self._make_gizmo(i)

    def _make_gizmo(self, i: int) -> None:
        if self.gizmo is not None:
            self.gizmo.remove()
            self.gizmo = None
        if not (0 <= i < len(self.driver.allowed) and self.driver.allowed[i]):
            return
        t = self.sim.state.target[i]
        self.gizmo = self.server.scene.add_transform_controls(
            "/vehicles/target_gizmo",
            scale=2.0,
            disable_rotations=False,
            active_axes=(True, True, True),
            position=tuple(t[0:3]),
            wxyz=(math.cos(t[6] / 2), 0.0, 0.0, math.sin(t[6] / 2)),
            depth_test=False,
        )

        @self.gizmo.on_update
        def _(event: Any) -> None:
            self._dragging = event.phase != "end"
            q = np.asarray(event.target.wxyz, float)[None, :]
            yaw = math.radians(float(euler_deg(q)[2][0]))
            self.driver.set_pose(i, np.asarray(event.target.position, float), yaw)

    # -------------------------------------------------------------------------------------- sim side
    def _stage(self) -> None:
        """Snapshot for the publisher at most rate_hz times per wall second; apply speed changes; pause."""
        if self._request is not None:
            self._apply_speed(self._request)
        while self.paused and not self._stop:
            self._snapshot()
            time.sleep(1.0 / self.rate_hz)
            self.driver.apply()
            if self._request is not None:
                self._apply_speed(self._request)
        now = time.perf_counter()
        if now - self._last_wall < 1.0 / self.rate_hz:
            return
        self._last_wall = now
        self._snapshot()

    def _snapshot(self) -> None:
        from skyemu.viewer.frame import from_sim

        self._slot = from_sim(self.sim, self.panel.selected)
        self._wake.set()

    def _apply_speed(self, speed: float) -> None:
        self._request = None
        sim = self.sim
        if speed == 0.0:
            self.paused = True
        else:
            self.paused = False
            self.speed = speed
            if math.isinf(speed):
                sim.pacer = None
            else:
                self.pacer.speed = speed
                self.pacer.reset(sim.t)
                sim.pacer = self.pacer
        label = (
            "paused"
            if self.paused
            else ("as fast as possible" if math.isinf(self.speed) else f"{self.speed:g}×")
        )
        self.speed_text.content = f"speed: **{label}**"
        sim.emit(
            "viewer_speed",
            speed="pause" if self.paused else ("max" if math.isinf(self.speed) else self.speed),
        )

    # -------------------------------------------------------------------------------- publisher side
    def _publisher(self) -> None:
        while not self._stop:
            self._wake.wait(0.5)
            self._wake.clear()
            f, self._slot = self._slot, None
            if f is None or self._stop:
                continue
            try:
                self._draw(f)
                self.frames += 1
            except Exception:  # never kill the run for a drawing problem; report once
                self.errors += 1
                if self.errors == 1:
                    traceback.print_exc()

    def _draw(self, f: Any) -> None:
        sel = self.panel.selected
        self.history.add(f)
        scene_ok = self.server.atomic()
        with scene_ok:
            self.scene.update(f, sel)
            if self.gizmo is not None and not self._dragging and 0 <= sel < f.n:
                self.gizmo.position = tuple(f.target[sel, 0:3])
                y = float(f.target[sel, 3])
                self.gizmo.wxyz = (math.cos(y / 2), 0.0, 0.0, math.sin(y / 2))
        self.panel.update(f)

    # ------------------------------------------------------------------------------------- lifecycle
    @property
    def url(self) -> str:
        """Where to point a browser."""
        return f"http://{self.host}:{self.port}"

    def start(self) -> None:
        from skyemu.viewer.frame import coverage_radii

        # the network extension exists now: draw coverage if it knows radii
        self.scene.set_coverage(coverage_radii(self.sim, len(self.sim.model.base_stations)))
        print(f"viewer: {self.url}", file=sys.stderr, flush=True)

    def summary(self) -> dict[str, Any] | None:
        return {
            "url": self.url,
            "frames": self.frames,
            "draw_errors": self.errors,
            "key_presses": self.driver.presses,
            "manual_vehicles": [self.sim.model.names[i] for i in np.nonzero(self.driver.manual)[0]],
        }

    def close(self) -> None:
        self._stop = True
        self._wake.set()
        self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.server.stop()


@register_extension
def _factory(sim: Simulation) -> Extension | None:
    opts = sim.options.get("viewer")
    if not opts:
        return None
    return ViewerExtension(sim, opts if isinstance(opts, dict) else {})
