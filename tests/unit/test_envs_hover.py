"""skyemu/Hover-v0: API conformance, seeding, vector == single, physics of the action modes, resets."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import skyemu.envs  # noqa: F401
from skyemu.envs.core import MODES
from skyemu.envs.hover import HoverEnv, HoverVectorEnv


@pytest.mark.parametrize("mode", MODES)
def test_check_env_every_action_mode(mode: str) -> None:
    env = HoverEnv(action=mode, init_noise=0.2)
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == ({"rotor1d": 1, "velocity": 3, "position": 3}.get(mode, 4),)
    assert env.observation_space.shape == (12 + 15 * env.action_space.shape[0],)


def test_make_by_id_and_module_prefix() -> None:
    env = gym.make("skyemu.envs:skyemu/Hover-v0", action="ctbr")
    assert env.unwrapped.task.core.mode == "ctbr"
    vec = gym.make_vec("skyemu/Hover-v0", num_envs=8, vectorization_mode="vector_entry_point")
    assert isinstance(vec.unwrapped, HoverVectorEnv)
    assert vec.observation_space.shape == (8, 72)


def test_module_prefixed_ids_work_without_importing_skyemu() -> None:
    """In a fresh interpreter: Gymnasium 1.x does not load ``gymnasium.envs`` entry-point plugins, so the bare
    id is unknown until skyemu.envs is imported; the module-prefixed id imports it (the supported way)."""
    code = (
        "import sys, gymnasium as gym\n"
        "try:\n"
        "    gym.make('skyemu/Hover-v0')\n"
        "    print('bare id found')\n"
        "except gym.error.Error as e:\n"
        "    print('bare id unknown:', type(e).__name__)\n"
        "assert 'skyemu' not in sys.modules\n"
        "e = gym.make('skyemu.envs:skyemu/Hover-v0', action='ctbr')\n"
        "v = gym.make_vec('skyemu.envs:skyemu/Hover-v0', num_envs=3,\n"
        "                 vectorization_mode='vector_entry_point')\n"
        "w = gym.make('skyemu.envs:skyemu/Waypoints-v0')\n"
        "print(e.unwrapped.task.core.mode, v.observation_space.shape, type(w.unwrapped).__name__)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "bare id unknown: NamespaceNotFound"  # Gymnasium 1.x: no plugin loading
    assert lines[-1] == "ctbr (3, 72) WaypointsEnv"


def _rollout(env: HoverEnv, seed: int, actions: np.ndarray) -> np.ndarray:
    obs = [env.reset(seed=seed)[0]]
    for a in actions:
        o, _, te, tr, _ = env.step(a)
        obs.append(o)
        if te or tr:
            obs.append(env.reset()[0])
    return np.array(obs)


def test_reset_seed_reproduces_trajectories_exactly() -> None:
    acts = np.random.default_rng(1).uniform(-1, 1, (300, 4))
    a = _rollout(HoverEnv(init_noise=0.3), 7, acts)
    b = _rollout(HoverEnv(init_noise=0.3), 7, acts)
    c = _rollout(HoverEnv(init_noise=0.3), 8, acts)
    assert np.array_equal(a, b)
    assert not np.allclose(a[0], c[0])


@pytest.mark.parametrize("k", [0, 12])
def test_vector_sub_env_equals_single_env(k: int) -> None:
    """Sub-env k of a 25-env vector env seeded s replays a single env seeded s + k, through autoresets."""
    n, seed, steps = 25, 100, 400
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1, 1, (steps, n, 4)).astype(np.float32)
    vec = HoverVectorEnv(num_envs=n, init_noise=0.3)
    vobs = [vec.reset(seed=seed)[0][k]]
    vrew = []
    for t in range(steps):
        o, r, _, _, _ = vec.step(acts[t])
        vobs.append(o[k])
        vrew.append(r[k])
    single = HoverEnv(init_noise=0.3)
    sobs = [single.reset(seed=seed + k)[0]]
    srew = []
    ended = False
    resets = 0
    for t in range(steps):
        if ended:  # next-step autoreset: the vector env returned the reset observation, reward 0
            o, r, ended = single.reset()[0], 0.0, False
            resets += 1
        else:
            o, r, te, tr, _ = single.step(acts[t, k])
            ended = te or tr
        sobs.append(o)
        srew.append(r)
    assert resets >= 2  # the comparison crosses episode boundaries
    # Same episodes, same observations to float32 precision: sub-env k flies at its own origin in the
    # shared world, so world-frame positions round differently from the single env's (~1e-15 m).
    np.testing.assert_allclose(np.array(vobs), np.array(sobs), rtol=0, atol=1e-5)
    np.testing.assert_allclose(np.array(vrew), np.array(srew), rtol=0, atol=1e-6)
    assert [r == 0.0 for r in vrew] == [r == 0.0 for r in srew]


def test_vector_seed_spawns_distinct_sub_envs() -> None:
    vec = HoverVectorEnv(num_envs=16, init_noise=0.3)
    o1, _ = vec.reset(seed=5)
    o2, _ = vec.reset(seed=5)
    assert np.array_equal(o1, o2)
    assert len({tuple(np.round(r[:3], 9)) for r in o1}) == 16


@pytest.mark.parametrize("plant", ["pyb", "preset"])
def test_position_setpoint_policy_hovers_at_target(plant: str) -> None:
    """The full cascade at set-point (0, 0, 1) m: never out of the box, and after the climb (1.4 s) every
    step's reward is ≥ 95 % of the maximum 2 until the episode ends — by the time limit, or by
    HoverAviary's 0.1 mm termination (the instant motors of the "pyb" plant get there in about 2 s)."""
    env = HoverEnv(action="position", plant=plant)
    env.reset(seed=0)
    rewards, pos = [], []
    for _ in range(242):
        o, r, te, tr, _ = env.step(np.zeros(3))
        rewards.append(r)
        pos.append(o[:3])
        if te or tr:
            break
    assert (te and not tr) or len(rewards) == 242  # only the time limit or the target radius end it
    hover = np.array(rewards[42:])
    assert hover.size >= 10 and hover.min() >= 0.95 * 2.0
    assert np.linalg.norm(pos[-1] - [0, 0, 1]) < (1e-4 if te else 0.02)


def test_hover_rotor_speed_holds_and_full_speed_climbs() -> None:
    env = HoverEnv(action="rotor1d")
    o0, _ = env.reset(seed=0)
    for _ in range(30):
        o, *_ = env.step(np.zeros(1))
    assert abs(o[2] - o0[2]) < 1e-6  # hover speed balances the weight exactly
    for _ in range(15):
        o, *_ = env.step(np.ones(1))
    # +5 % speed = +10.25 % thrust: a = 0.1025 g ≈ 1.0 m/s² at once (HoverAviary's plant): 0.5 m/s in 0.5 s
    assert 0.47 < o[8] < 0.52


def test_ctbr_and_attitude_modes_track_their_commands() -> None:
    hover = 2 * (1 / 2.25) - 1  # collective thrust = weight (max thrust = 2.25 × weight)
    env = HoverEnv(action="ctbr")
    env.reset(seed=0)
    for _ in range(6):  # roll at 0.3 × 3.5 rad/s for 0.2 s
        o, *_ = env.step(np.array([hover, 0.3, 0.0, 0.0]))
    assert 0.12 < o[3] < 0.25 and abs(o[4]) < 0.02
    env = HoverEnv(action="attitude")
    env.reset(seed=0)
    tilted = 2 * (1 / (2.25 * np.cos(np.radians(15)))) - 1  # vertical thrust = weight at 15° pitch
    for _ in range(24):  # pitch 0.5 × 30° for 0.8 s
        o, *_ = env.step(np.array([0.0, 0.5, 0.0, tilted]))
    assert abs(o[4] - np.radians(15)) < 0.02 and abs(o[3]) < 0.02
    assert o[6] > 0.5  # pitched forward (nose down about +y) accelerates along +x


def test_velocity_mode_tracks_set_point() -> None:
    env = HoverEnv(action="velocity")
    env.reset(seed=0)
    for _ in range(90):
        o, _, _te, tr, _ = env.step(np.array([0.4, 0.0, 0.3]))
        if tr:
            break
    assert abs(o[6] - 0.4) < 0.05 and abs(o[8] - 0.3) < 0.05 and abs(o[7]) < 0.05


def test_reset_after_crash_leaves_no_state_behind() -> None:
    """Crash (rotors off → ground impact, then a flip), reset: the next episode equals a fresh env's."""
    acts = np.random.default_rng(2).uniform(-1, 1, (120, 4))
    fresh = _rollout(HoverEnv(init_noise=0.2), 11, acts)
    env = HoverEnv(init_noise=0.2)
    env.reset(seed=3)
    for _ in range(60):
        env.step(-np.ones(4))  # falls and hits the ground
    crashed = env.unwrapped.task.core
    assert crashed.pos_w[0, 2] < 0.05
    for _ in range(30):
        _, _, _, tr, _ = env.step(np.array([1, -1, 1, -1.0]))  # spin/flip on the ground
        if tr:
            break
    again = _rollout(env, 11, acts)
    assert np.array_equal(fresh, again)
    # and in a vector env: sub-env 2 crashes, autoresets; its next episode equals a fresh single env's
    vec = HoverVectorEnv(num_envs=4, init_noise=0.2)
    vec.reset(seed=20)
    a = np.zeros((4, 4), dtype=np.float32)
    a[2] = -1.0
    done = False
    while not done:
        _, _, te, tr, _ = vec.step(a)
        done = bool(te[2] or tr[2])
    obs, *_ = vec.step(np.zeros((4, 4), dtype=np.float32))  # next-step autoreset of sub-env 2
    single = HoverEnv(init_noise=0.2)
    single.reset(seed=22)
    first, _ = single.reset()  # the second episode of the seed
    assert np.array_equal(obs[2], first)


def test_same_step_autoreset_reports_final_observation() -> None:
    vec = HoverVectorEnv(num_envs=3, autoreset_mode="same_step")
    o0, _ = vec.reset(seed=0)
    a = np.zeros((3, 4), dtype=np.float32)
    a[1] = [1, -1, 1, -1]  # roll hard: truncated by the 0.4 rad tilt limit
    for _ in range(60):
        o, _, _te, tr, info = vec.step(a)
        if tr[1]:
            break
    assert tr[1] and info["_final_obs"][1] and not info["_final_obs"][0]
    assert abs(info["final_obs"][1][3]) > 0.4 or abs(info["final_obs"][1][4]) > 0.4
    assert np.array_equal(o[1], o0[1])  # already reset, same step


def test_bad_arguments_name_the_fix() -> None:
    with pytest.raises(ValueError, match="choose one of"):
        HoverEnv(action="thrust")
    with pytest.raises(ValueError, match="autoreset_mode"):
        HoverVectorEnv(num_envs=2, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="render_mode"):
        HoverEnv(render_mode="window")
    with pytest.raises(ValueError, match=r"plant 'bullet'.*pyb, preset"):
        HoverEnv(plant="bullet")


def test_hover_flies_the_scenario_crazyflie2() -> None:
    """Hover-v0's drone is the airframe a scenario with ``"airframe": "crazyflie2"`` compiles to, but for
    HoverAviary's collision half-height; the default "pyb" plant is that airframe with instant motors and no
    rotor drag (a scenario cannot ask for those: its timestep rule wants motors slower than the control
    period, which the envs' batched core does not need)."""
    from dataclasses import replace

    from skyemu.model.world import compile_world
    from skyemu.scenario import from_dict

    raw = {
        "name": "cf",
        "duration": 1,
        "physics": {"timestep": 1 / 240, "controlRate": 240, "behaviorRate": 30, "telemetryRate": 30},
        "players": [{"airframe": "crazyflie2"}],
    }
    scn, _ = from_dict(raw, source="<test>")
    want = compile_world(scn).airframes[0]
    preset = HoverEnv(plant="preset").task.core.af
    assert preset == replace(want, half_size=(0.045, 0.045, 0.0125))
    assert preset.mass == 0.027 and preset.inertia == (1.4e-5, 1.4e-5, 2.17e-5) and preset.tau_motor == 0.072
    pyb = HoverEnv().task.core.af
    instant = {"tau_motor": 1e-4, "tau_motor_down": 1e-4, "rotor_drag": 0.0, "rotor_drag_z": 0.0}
    assert pyb == replace(preset, **instant)


def test_pyb_plant_rotors_follow_the_command_within_a_step() -> None:
    """HoverAviary's plant has no motor dynamics: one agent step after a speed change the rotors turn at the
    commanded speed exactly; the preset's 72 ms lag is still on the way."""
    for plant, settled in (("pyb", True), ("preset", False)):
        env = HoverEnv(action="rotor1d", plant=plant)
        env.reset(seed=0)
        env.step(np.ones(1))
        core = env.task.core
        want = core.w_hover * 1.05
        assert np.allclose(core.omega_rotor[0, :4], want, rtol=1e-12) == settled


@pytest.mark.slow
def test_rgb_array_render() -> None:
    """Offscreen render in a child process (MUJOCO_GL must be set before MuJoCo loads)."""
    code = (
        "import numpy as np, gymnasium as gym, skyemu.envs\n"
        "e = gym.make('skyemu/Hover-v0', render_mode='rgb_array')\n"
        "e.reset(seed=0); a = e.render()\n"
        "for _ in range(20): e.step(np.ones(4))\n"
        "b = e.render(); e.close()\n"
        "assert a.shape == (480, 640, 3) and a.dtype == np.uint8\n"
        "assert a.std() > 5 and np.abs(a.astype(int) - b).mean() > 0.01\n"
        "print('ok')\n"
    )
    errs = []
    for gl in ("egl", "osmesa"):
        p = subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "MUJOCO_GL": gl},
            capture_output=True,
            text=True,
            timeout=120,
        )
        if p.returncode == 0 and "ok" in p.stdout:
            return
        errs.append(f"{gl}: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else p.stdout}")
        if "AssertionError" in p.stderr:
            pytest.fail(p.stderr)
    pytest.skip("no offscreen OpenGL (EGL or OSMesa) here: " + "; ".join(errs))


def test_human_render_updates_the_web_view(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("viser")
    monkeypatch.setenv("SKYEMU_VIEWER_PORT", "0")  # any free port
    vec = HoverVectorEnv(num_envs=4, render_mode="human")
    vec.reset(seed=0)
    for _ in range(5):
        vec.step(np.ones((4, 4), dtype=np.float32))
    frames = vec._renderer._frames
    assert len(frames) == 4
    core, shown = vec.task.core, vec._renderer.shown_origin
    assert np.allclose(frames[2].position, core.pos_w[2] - core.origin_w[2] + shown[2])
    assert np.allclose(shown[:, 2], 0) and np.linalg.norm(shown[1] - shown[0]) == 2.0  # a 2 × 2 grid
    vec.close()
    assert vec._renderer is None


def test_start_attitude_quaternion_round_trips() -> None:
    """Resets set the drawn roll/pitch/yaw through frames.quat_from_euler: the observation reads them back."""
    from skyemu.frames import euler_deg, quat_from_euler

    rpy = np.random.default_rng(4).uniform(-1.2, 1.2, (50, 3))
    q = quat_from_euler(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    assert np.allclose(np.radians(np.stack(euler_deg(q), axis=1)), rpy)
    env = HoverEnv(init_noise=0.4)
    o, _ = env.reset(seed=5)
    core = env.task.core
    assert np.allclose(o[3:6], np.radians(np.stack(euler_deg(core.quat_w), axis=1))[0], atol=1e-6)
    assert np.abs(o[3:6]).max() > 0.01  # the draw did tilt it
