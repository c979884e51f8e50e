"""Waypoints-v0 (Gymnasium) and Delivery-v0 (PettingZoo) on the full simulation: API conformance,
seeding, and that flying the mission actually scores (gates passed, packages delivered, crashes end)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import skyemu.envs
from skyemu.envs.delivery import DeliveryEnv
from skyemu.envs.simdrive import SIM_MODES
from skyemu.envs.waypoints import WaypointsEnv
from skyemu.ext.contracts import TrafficView
from skyemu.model.arrays import MAX_THRUST


@pytest.mark.parametrize("mode", SIM_MODES)
def test_waypoints_check_env_every_action_mode(mode: str) -> None:
    env = WaypointsEnv(action=mode, max_seconds=4.0)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (16 + 16,)  # 16 LiDAR sectors in the built-in scenario
    env.close()


def test_waypoints_gates_and_lidar() -> None:
    env = gym.make("skyemu/Waypoints-v0")
    o, info = env.reset(seed=1)
    gates = info["gates"]
    assert gates.shape == (5, 3) and np.all(gates[:, 2] >= 6.0)
    o2, info2 = env.reset(seed=1)
    assert np.array_equal(info2["gates"], gates) and np.array_equal(o, o2)
    passed = 0
    lidar_min = 1.0
    for _ in range(400):  # straight at each gate: the built-in gates keep clear of buildings
        rel = -o[0:3]
        o, _r, te, tr, info = env.step(rel / max(np.linalg.norm(rel), 1e-6))
        passed += info["passed"]
        lidar_min = min(lidar_min, float(o[16:].min()))
        if te or tr:
            break
    assert te and not info["collision"] and passed == 5 and info["gate"] == 5
    assert lidar_min < 1.0  # buildings came within LiDAR range on the way
    env.close()


def test_waypoints_collision_terminates() -> None:
    env = WaypointsEnv()
    env.reset(seed=0)
    st = env.drive.sim.state
    b = env.drive.model.buildings[0]
    for _ in range(200):  # fly at 5 m height into the first building
        d = np.array([b.center[0], b.center[1], 5.0]) - st.pos_w[0]
        _o, r, te, tr, info = env.step(np.clip(d / np.linalg.norm(d), -1, 1))
        if te or tr:
            break
    assert te and info["collision"] and r < -5
    env.close()


def test_delivery_parallel_api_and_seed() -> None:
    parallel_api_test(skyemu.envs.parallel_env(max_seconds=10), num_cycles=25)
    parallel_seed_test(lambda: skyemu.envs.parallel_env(max_seconds=8))


def _fly_missions(env: DeliveryEnv, seconds: float) -> dict:
    """A scripted pilot: climb above the roofs (each drone at its own cruise altitude, so crossing
    paths do not collide), fly over the goal, descend onto it."""
    obs, infos = env.reset(seed=3)
    totals = dict.fromkeys(env.possible_agents, 0.0)
    for _ in range(int(seconds * 2)):
        acts = {}
        for a in env.agents:
            cruise_z = 34.0 + 6.0 * env.possible_agents.index(a)
            rel = obs[a][0:3]
            z = rel[2] + infos[a]["goal"][2]
            horiz = np.linalg.norm(rel[:2])
            if horiz > 2.0:
                v = (
                    np.array([0.0, 0.0, 1.0])
                    if z < cruise_z - 3
                    else np.r_[-rel[:2] / horiz * min(1, horiz / 8), (cruise_z - z) / 8]
                )
            else:
                v = np.array([-rel[0] / 4, -rel[1] / 4, -np.clip(rel[2] / 6, -1, 1)])
            acts[a] = np.clip(v, -1, 1).astype(np.float32)
        obs, rew, _te, _tr, infos = env.step(acts)
        for a, r in rew.items():
            totals[a] += r
        if not env.agents:
            break
    return {"totals": totals, "infos": infos}


@pytest.mark.slow
def test_delivery_scripted_pilot_delivers_and_radio_is_observed() -> None:
    env = skyemu.envs.parallel_env(max_seconds=200)
    out = _fly_missions(env, 200)
    infos = out["infos"]
    delivered = sum(i["deliveries"] for i in infos.values())
    assert delivered >= 3 and all(not i["collision"] for i in infos.values())
    assert all(t > 0 for t in out["totals"].values())
    o = env.state()
    S, M = env.S, env.n_stations
    rssi, snr = o[:, 14 + S] * 100, o[:, 15 + S] * 50
    onehot = o[:, 16 + S : 17 + S + M]
    pdr = o[:, -1]
    assert np.all(rssi < -30) and np.all(rssi >= -120.001) and np.all(onehot.sum(axis=1) == 1)
    ok = (snr > -20) & (snr < 60)  # not clipped: SNR = RSSI − the (constant) noise floor
    assert ok.any() and np.ptp((rssi - snr)[ok]) < 0.5
    assert np.all((pdr >= 0) & (pdr <= 1))
    # the network was live: status reports were sent and most arrived
    net = env.drive.sim.extension(TrafficView)
    assert net is not None and net.sent[: env.drive.nd].min() > 50 and 0.2 < env.drive.pdr.mean() <= 1.0
    env.close()


def test_delivery_any_scenario_and_bad_scenario(tmp_path) -> None:
    env = skyemu.envs.parallel_env(scenario="scenarios/fourth.json", max_seconds=2)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"DRO001A", "DRO002B"} and env.n_stations == 1
    env.close()
    with pytest.raises(ValueError, match="scenario"):
        skyemu.envs.parallel_env(scenario=str(tmp_path / "missing.json"))
    with pytest.raises(ValueError, match="no missions"):
        skyemu.envs.parallel_env(scenario="scenarios/first.json")


def test_waypoints_human_render_serves_the_live_view(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("viser")
    monkeypatch.setenv("SKYEMU_VIEWER_PORT", "0")  # any free port
    env = WaypointsEnv(render_mode="human", max_seconds=2.0)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(3))
    ext = next(e for e in env.drive.sim.extensions if e.name == "viewer")
    assert ext.port > 0 and ext.frames > 0
    env.close()
    assert env.drive.sim is None


def test_lower_modes_take_over_the_control_slot() -> None:
    """The lower action modes fill the run's ``control`` slot (Simulation.fill(..., replace=True)): the
    stage list is the same as in the cascade modes, and the thrust set-points are the env's (ctbr: the
    commanded collective thrust split over the rotors), not the cascade's."""
    names = {}
    for mode in ("velocity", "ctbr"):
        env = WaypointsEnv(action=mode)
        env.reset(seed=0)
        sim = env.drive.sim
        names[mode] = sim.stage_names
        if mode == "ctbr":
            st = sim.state
            T = 0.6 * st.P[0, MAX_THRUST]
            env.step(np.array([2 * 0.6 - 1, 0.0, 0.0, 0.0], dtype=np.float32))
            assert st.armed[0]
            assert np.isclose(st.thrust_sp[0, :4].sum(), T, rtol=0.05)  # rate loop near zero rates
        env.close()
    assert names["ctbr"] == names["velocity"]


def test_fill_replace_is_explicit() -> None:
    from skyemu.sim import Simulation

    env = WaypointsEnv()
    with Simulation(env.drive.scenario, record=False, duration=0.1, model=env.drive.model) as sim:
        with pytest.raises(ValueError, match=r"already filled \(pass replace=True"):
            sim.fill("control", lambda: None)
        ran: list[float] = []

        def mine() -> None:
            ran.append(sim.t)
            sim.state.thrust_sp[:] = 0.125

        before = sim.stage_names
        sim.fill("control", mine, replace=True)
        sim.step(2)
        assert sim.stage_names == before and len(ran) >= 1
        assert np.all(sim.state.thrust_sp == 0.125)  # the cascade (zero thrust while disarmed) did not run
    env.close()
