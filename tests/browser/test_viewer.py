"""The viewer: live view and replay in headless Chromium, keyboard-driven target, port errors, ownership."""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from tests.browser.conftest import (
    SCENE_CLIP,
    VIEWPORT,
    Stepper,
    changed_fraction,
    not_blank,
    pixels,
)
from tests.conftest import SCENARIOS

import skyemu
from skyemu.sim import Simulation
from skyemu.sim.errors import SetupError

viser = pytest.importorskip("viser", reason="viser is not installed (pip install 'skyemu[viewer]')")

from skyemu.viewer.keyboard import KEYS, TargetDriver  # noqa: E402
from skyemu.viewer.server import free_port  # noqa: E402


def _first(duration: float = 60.0):
    return skyemu.load(SCENARIOS / "first.json").model_copy(update={"duration": duration})


def _wait(cond, timeout: float = 10.0, poll: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(poll)
    return bool(cond())


def _scene(page, timeout: float = 30.0) -> np.ndarray:
    """Wait until the 3-D canvas shows something; its pixels."""
    end = time.monotonic() + timeout
    while True:
        img = pixels(page.screenshot(clip=SCENE_CLIP))
        if not_blank(img) or time.monotonic() > end:
            return img
        time.sleep(0.25)


def _frame_of_target(sim, i: int = 0) -> tuple[np.ndarray, np.ndarray]:
    yaw = sim.state.target[i, 6]
    return np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])


# --------------------------------------------------------------------------------------- no browser
def test_port_in_use_is_a_setup_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(SetupError, match=f"port {port} .*in use.*--port"):
            Simulation(_first(5), record=False, options={"viewer": {"port": port}})


def test_no_viewer_without_the_option():
    sim = Simulation(_first(1), record=False)
    assert not any(e.name == "viewer" for e in sim.extensions)
    sim.close()


def test_keys_move_the_target_in_its_frame_and_the_script_stops_fighting():
    """Without a browser: the driver moves the target as U/J/H/K/O/L/Y/I say, in the target's frame, and the
    scenario's ScriptedTarget no longer moves it once a human drives it."""
    sim = Simulation(_first(30), record=False)
    drv = TargetDriver(sim)
    assert drv.allowed[0]
    sim.step(round(4.0 / sim.dt))  # take-off under way (script from t = 2)
    drv.press(0, "Y")  # take over and turn 10° left
    sim.step(round(0.5 / sim.dt))
    assert sim.state.manual[0] and sim.state.task_names[sim.state.task[0]] == "Manual"
    for key, (axis, sign) in KEYS.items():
        before = sim.state.target[0].copy()
        drv.press(0, key)
        sim.step(round(0.4 / sim.dt))
        after = sim.state.target[0]
        fwd, left = _frame_of_target(sim)
        d = after[0:2] - before[0:2]
        moved = [d @ fwd, d @ left, after[2] - before[2], after[6] - before[6]]
        expect = [0.0, 0.0, 0.0, 0.0]
        expect[axis] = sign * (0.5 if axis < 3 else math.radians(10))
        np.testing.assert_allclose(moved, expect, atol=0.02, err_msg=key)
    held = sim.state.target[0].copy()
    sim.step(round(3.0 / sim.dt))  # the script would have kept climbing / going; it must not
    np.testing.assert_allclose(sim.state.target[0, 0:3], held[0:3], atol=1e-9)
    sim.close()


def test_replay_data_matches_the_run(tmp_path):
    from skyemu.viewer.replay import RunData

    sim = Simulation(_first(6), out_dir=tmp_path / "run")
    sim.run()
    data = RunData(tmp_path / "run")
    assert data.t_end == pytest.approx(6.0, abs=0.11)
    f = data.frame(len(data.t) - 1)
    np.testing.assert_allclose(f.pos[0], sim.state.pos_w[0], atol=0.35)  # last row ≤ 0.1 s before the end
    assert f.task[0] == sim.state.task_names[sim.state.task[0]]
    with pytest.raises(SetupError, match="not a run folder"):
        RunData(tmp_path)


# ------------------------------------------------------------------------------------------ browser
def test_live_view_draws_moves_and_obeys_the_keyboard(browser, shots_dir):
    port = free_port()
    sim = Simulation(_first(60), record=False, options={"viewer": {"port": port, "speed": 1}})
    ext = next(e for e in sim.extensions if e.name == "viewer")
    with Stepper(sim, until=58) as run:
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(ext.url)
        page.wait_for_selector("canvas", timeout=30_000)
        page.get_by_text("roll / pitch / yaw").first.wait_for(timeout=30_000)
        t0 = time.monotonic()
        assert not_blank(_scene(page)), "the 3-D view stays blank"
        print(f"scene after {time.monotonic() - t0:.1f} s; sim t = {sim.t:.1f} s")
        ext.panel.follow_box.value = True  # follow the drone: the view moves with it
        assert _wait(lambda: sim.t > 4.0, 15)  # taking off
        time.sleep(0.5)
        a = pixels(page.screenshot(clip=SCENE_CLIP))
        page.screenshot(path=str(shots_dir / "live_a.png"))
        time.sleep(1.5)
        b = pixels(page.screenshot(clip=SCENE_CLIP))
        assert changed_fraction(a, b) > 0.01, "the view does not change while the drone climbs"
        print(f"view checked; sim t = {sim.t:.1f} s")
        assert ext.frames > 20 and ext.errors == 0

        page.mouse.click(200, 700)  # focus the page (on the ground, not a vehicle)
        page.keyboard.press("o")  # take the target over (up)
        assert _wait(lambda: bool(sim.state.manual[0]), 5), "a key press did not reach the simulation"
        time.sleep(0.5)
        for key, (axis, sign) in KEYS.items():
            if axis > 1:
                continue
            before = sim.state.target[0].copy()
            page.keyboard.press(key.lower())
            assert _wait(lambda b0=before: np.linalg.norm(sim.state.target[0, 0:2] - b0[0:2]) > 0.45, 5), key
            time.sleep(0.3)
            fwd, left = _frame_of_target(sim)
            d = sim.state.target[0, 0:2] - before[0:2]
            along, across = (d @ fwd, d @ left) if axis == 0 else (d @ left, d @ fwd)
            assert along * sign == pytest.approx(0.5, abs=0.05), key
            assert abs(across) < 0.05, key
        assert run.error is None
        page.close()
    assert sim.events[-1]["event"] == "run_end"
    assert any(e["event"] == "manual_control" for e in sim.events)


def test_replay_view_plays_a_run_folder(browser, tmp_path, shots_dir):
    import threading

    from skyemu.viewer.replay import Replay

    Simulation(_first(40), out_dir=tmp_path / "run").run()
    rep = Replay(tmp_path / "run", port=free_port())
    rep.speed = 2.0
    rep.panel.follow_box.value = True
    stop = threading.Event()

    def play() -> None:
        while not stop.is_set():
            rep.tick()
            time.sleep(0.05)

    th = threading.Thread(target=play, daemon=True)
    th.start()
    try:
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(rep.url)
        page.wait_for_selector("canvas", timeout=30_000)
        page.get_by_text("roll / pitch / yaw").first.wait_for(timeout=30_000)
        assert not_blank(_scene(page)), "the replay view stays blank"
        rep.seek(3.0)  # from the take-off
        time.sleep(0.5)
        t_a = rep.t  # before the screenshot: software rendering of one can take seconds on a loaded machine
        a = pixels(page.screenshot(clip=SCENE_CLIP))
        time.sleep(1.5)
        page.screenshot(path=str(shots_dir / "replay.png"))
        b = pixels(page.screenshot(clip=SCENE_CLIP))
        assert rep.t > t_a + 1.0
        assert changed_fraction(a, b) > 0.01
        page.close()
    finally:
        stop.set()
        th.join(timeout=5)
        rep.close()


# ------------------------------------------------------------------------ what other extensions provide
def _run_until(sim, ext, cond, until: float) -> None:
    """Step the run (as fast as possible, on this thread: deterministic) until ``cond()``, then ask the viewer
    to pause (the panel's "pause" button); the Stepper then keeps the paused view publishing."""
    while not cond():
        assert sim.t < until, "the run never reached the state the test needs"
        sim.step(25)
    ext._request = 0.0


def test_live_view_shows_lidar_hits_and_the_depth_image(browser, shots_dir):
    """Second scenario: DRO003C's depth photo and DRO004D's LiDAR hits reach the browser (by contract from
    the sensors extension: ``LidarView``, ``DepthView``)."""
    from skyemu.sensors.extension import Sensors

    scn = skyemu.load(SCENARIOS / "second.json").model_copy(update={"duration": 120.0})
    sim = Simulation(scn, record=False, options={"viewer": {"port": free_port(), "speed": "max"}})
    ext = next(e for e in sim.extensions if e.name == "viewer")
    sensors = sim.extension(Sensors)
    cam, lidar = int(sensors.cameras.vehicles[0]), int(sensors.lidar.vehicles[0])
    _run_until(sim, ext, lambda: sensors.depth_image(cam) is not None, 100.0)
    with Stepper(sim, until=118) as run:
        assert _wait(lambda: ext.paused, 10)
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(ext.url)
        page.wait_for_selector("canvas", timeout=30_000)
        ext.panel.select(cam)
        assert _wait(lambda: ext.panel.depth.visible, 10), "the depth image is not shown"
        img = np.asarray(ext.panel.depth.image)
        assert img.ndim == 3 and img.std() > 1.0  # a real picture, not a flat placeholder
        page.screenshot(path=str(shots_dir / "depth.png"))
        shown = (
            "() => [...document.querySelectorAll('*')].some(e => e.childElementCount === 0 && "
            "e.textContent.trim() === 'depth camera' && e.offsetParent !== null) && "
            "[...document.querySelectorAll('img')].some(i => i.naturalWidth > 0 && i.offsetParent !== null)"
        )
        page.wait_for_function(shown, timeout=15_000)  # the labelled image is on the page
        ext.panel.select(lidar)
        hits = sensors.lidar_points_w(lidar)
        assert len(hits) > 10
        assert _wait(lambda: ext.scene.lidar is not None and ext.scene.lidar.visible, 10), "no LiDAR cloud"
        # viser keeps float16 points: ≤ 0.125 m apart at 250 m
        np.testing.assert_allclose(np.asarray(ext.scene.lidar.points, float), hits, atol=0.25)
        page.screenshot(path=str(shots_dir / "lidar.png"))
        assert run.error is None and ext.errors == 0
        page.close()


def test_live_view_shows_mission_status_and_package(browser, shots_dir):
    """Listing 2 scenario: the selected drone's mission status and the package it carries appear in the
    panel (by contract from the logistics extension: ``MissionView``)."""
    from skyemu.behaviors.logistics.extension import LogisticsExtension

    scn = skyemu.load(SCENARIOS / "listing2.json").model_copy(update={"duration": 200.0})
    sim = Simulation(scn, record=False, options={"viewer": {"port": free_port(), "speed": "max"}})
    ext = next(e for e in sim.extensions if e.name == "viewer")
    lg = sim.extension(LogisticsExtension)
    _run_until(sim, ext, lambda: lg.package_of(0) is not None, 190.0)
    with Stepper(sim, until=198) as run:
        assert _wait(lambda: ext.paused, 10)
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(ext.url)
        page.wait_for_selector("canvas", timeout=30_000)
        package, status = lg.package_of(0), lg.mission_status(0)
        assert status == "InProgress"
        body = package.split(" (")[0]
        page.get_by_text(body).first.wait_for(timeout=15_000)
        page.get_by_text(status).first.wait_for(timeout=15_000)
        page.screenshot(path=str(shots_dir / "mission.png"))
        assert run.error is None and ext.errors == 0
        page.close()
