"""Multirotor physics and control: hover, free fall, step response, limits, payload, wind, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.conftest import make_scenario

from skyemu.model.airframe import hover_mech_power
from skyemu.model.arrays import B_CUTOFF_SOC
from skyemu.sim import Simulation
from skyemu.sim.recorder import euler_deg

G = 9.81


def _hover_sim(**kw) -> Simulation:
    sim = Simulation(make_scenario(**kw), record=False)
    sim.state.target[0, 2] = 10.0
    sim.step(int(8 / sim.dt))  # climb and settle
    return sim


def test_hover_thrust_equals_weight():
    sim = _hover_sim()
    total = []
    for _ in range(500):
        sim.step()
        total.append(sim.state.thrust[0].sum())
    weight = 14 * G
    assert np.mean(total) == pytest.approx(weight, rel=0.01)
    assert abs(sim.state.pos_w[0, 2] - 10.0) < 0.1


def test_free_fall_matches_g():
    scn = make_scenario({"dragArea": 0, "linearDrag": 0})
    sim = Simulation(scn, record=False)
    st = sim.state
    st.pos_w[0] = (0.0, 0.0, 60.0)
    st.controlled[:] = False  # motors off
    z0 = 60.0
    t = 2.0
    sim.step(int(t / sim.dt))
    fallen = z0 - st.pos_w[0, 2]
    assert fallen == pytest.approx(0.5 * G * t * t, rel=0.005)
    assert st.vel_w[0, 2] == pytest.approx(-G * t, rel=0.005)


def _step_response(axis: int, dist: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    sim = _hover_sim()
    st = sim.state
    start = st.pos_w[0, axis]
    st.target[0, axis] = start + dist
    ts, xs = [], []
    for _ in range(int(12 / sim.dt)):
        sim.step()
        ts.append(sim.t)
        xs.append(st.pos_w[0, axis] - start)
    return np.array(ts) - ts[0], np.array(xs)


@pytest.mark.parametrize("axis,settle_max", [(2, 4.0), (0, 5.0)])
def test_10m_step_settles_within_5_percent_without_big_overshoot(axis, settle_max):
    t, x = _step_response(axis)
    overshoot = (x.max() - 10.0) / 10.0
    assert overshoot < 0.10
    outside = np.nonzero(np.abs(x - 10.0) > 0.5)[0]
    settle = t[outside[-1] + 1]
    assert settle < settle_max, f"settling time {settle:.2f} s"


def test_tilt_and_speed_limits_hold_in_an_aggressive_move():
    sim = _hover_sim(features={"maxSpeedManufacturer": 8.0, "maximumTiltAngle": 12})
    st = sim.state
    st.target[0, 0] += 150.0
    st.target[0, 1] -= 60.0
    max_tilt = max_speed = 0.0
    for _ in range(int(25 / sim.dt)):
        sim.step()
        _roll, _pitch, _ = euler_deg(st.quat_w[:1])
        # tilt = angle between body z and world z
        tilt = math.degrees(math.acos(np.clip(1 - 2 * (st.quat_w[0, 1] ** 2 + st.quat_w[0, 2] ** 2), -1, 1)))
        max_tilt = max(max_tilt, tilt)
        max_speed = max(max_speed, float(np.linalg.norm(st.vel_w[0])))
    assert max_tilt <= 12 * 1.05
    assert max_speed <= 8.0 * 1.03
    assert max_speed > 7.0  # it did reach its limit


def test_altitude_ceiling_is_enforced():
    sim = _hover_sim(features={"maxAltitude": 30})
    sim.state.target[0, 2] = 200.0
    zmax = 0.0
    for _ in range(int(20 / sim.dt)):
        sim.step()
        zmax = max(zmax, sim.state.pos_w[0, 2])
    assert 29.0 < zmax < 30.3


def test_yaw_tracking():
    sim = _hover_sim()
    sim.state.target[0, 6] = math.radians(120)
    sim.step(int(6 / sim.dt))
    _, _, yaw = euler_deg(sim.state.quat_w[:1])
    assert yaw[0] == pytest.approx(120, abs=2)


def test_payload_raises_hover_power_as_momentum_theory_says():
    base = _hover_sim()
    sim = _hover_sim()
    st = sim.state
    extra = 5.0
    sim.model.mj.body_mass[sim.model.drone_body0] += extra
    st.payload_kg[0] = extra
    sim.step(int(6 / sim.dt))

    def mean_power(s):
        p = []
        for _ in range(250):
            s.step()
            p.append(s.state.power_watt[0])
        return np.mean(p)

    p0 = mean_power(base) - 5.0  # minus avionics
    p1 = mean_power(sim) - 5.0
    assert p1 / p0 == pytest.approx(((14 + extra) / 14) ** 1.5, rel=0.02)
    # and in absolute terms: mechanical hover power (induced + profile) / calibrated efficiency
    bp = sim.model.batteries[0]
    assert p1 == pytest.approx(
        hover_mech_power(sim.model.airframes[0], bp, G, 19.0) / bp.efficiency, rel=0.02
    )


def test_battery_cutoff_stops_motors_and_drone_falls():
    sim = _hover_sim(features={"batteryStartPercentage": 1.3})
    st = sim.state
    sim.step(int(20 / sim.dt))
    cut = [e for e in sim.events if e["event"] == "battery_cutoff"]
    assert len(cut) == 1
    assert cut[0]["pos"][2] > 2.0  # cut off in the air (1.3 % lasts part of the climb): the fall is real
    assert cut[0]["soc_pct"] <= 100 * st.B[0, B_CUTOFF_SOC] + 1e-9
    assert not st.armed[0]
    assert st.pos_w[0, 2] < 1.0  # fell
    st.target[0, 2] = 20.0  # no recovery
    sim.step(int(3 / sim.dt))
    assert st.pos_w[0, 2] < 1.0


def test_constant_wind_is_rejected_by_tilting_into_it():
    sim = _hover_sim(physics={"wind": {"velocity": [6.0, 0.0, 0.0]}})
    sim.step(int(15 / sim.dt))
    st = sim.state
    assert np.linalg.norm(st.pos_w[0, :2] - st.target[0, :2]) < 0.3
    _roll, pitch, _ = euler_deg(st.quat_w[:1])
    assert pitch[0] < -1.0  # nose down towards −x, i.e. leaning into a wind blowing to +x


def test_same_seed_same_run_with_turbulence():
    def run(seed):
        scn = make_scenario(
            physics={"wind": {"velocity": [2, 1, 0], "turbulence": {"intensity": 1.5}}}, seed=seed
        )
        sim = Simulation(scn, record=False)
        sim.state.target[0, 2] = 10
        sim.step(1500)
        return sim.state.pos_w.copy(), sim.state.soc.copy()

    a, b, c = run(3), run(3), run(4)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_strong_wind_leaves_no_station_keeping_offset():
    # 0.5 kg drone in a 15 m/s wind: the drag is not fed forward, the integrator must carry it all
    sim = _hover_sim(
        features={"unladenWeight": 0.5, "maxThrust": 2 * 0.5 * G, "maximumTiltAngle": 35},
        physics={"wind": {"velocity": [15.0, 0.0, 0.0]}},
    )
    sim.step(int(15 / sim.dt))
    assert np.linalg.norm(sim.state.pos_w[0] - sim.state.target[0, 0:3]) < 0.02


def test_unexpected_payload_leaves_no_altitude_offset():
    sim = _hover_sim()
    sim.model.mj.body_mass[sim.model.drone_body0] += 7.0  # +50 %, not told to the controller
    sim.step(int(15 / sim.dt))
    assert abs(sim.state.pos_w[0, 2] - 10.0) < 0.02
