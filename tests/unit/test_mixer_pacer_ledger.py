"""The quad-X mixer under saturation, the real-time pacer, and energy booked per task."""

from __future__ import annotations

import time

import numpy as np
import pytest
from tests.conftest import make_scenario

from skyemu.control.mixer import mix
from skyemu.model.arrays import ARM_A, KF, KM, MAX_THRUST, SIGMA, SX, SY
from skyemu.sim import Simulation
from skyemu.sim.clock import Pacer


# ---------------------------------------------------------------------------------------------- mixer
def _P(max_thrust=40.0, a=0.2, kf=1e-5, km=2e-7) -> np.ndarray:
    """A quad-X with arm lever ``a`` and the exact inverse of its allocation [T, τx, τy, τz] as mixer rows."""
    from skyemu.model.arrays import MIX, N_AIRFRAME, N_ROT

    P = np.zeros((1, N_AIRFRAME))
    P[0, MAX_THRUST], P[0, ARM_A], P[0, KF], P[0, KM] = max_thrust, a, kf, km
    alloc = np.array([np.ones(4), a * np.array(SX), a * np.array(SY), km / kf * np.array(SIGMA)])
    P[0, N_ROT] = 4
    P[0, MIX : MIX + 16] = np.linalg.inv(alloc).reshape(-1)  # row k: thrust_k = row · [T, τx, τy, τz]
    return P


def _wrench(P: np.ndarray, t: np.ndarray) -> tuple[float, float, float, float]:
    a, k = P[0, ARM_A], P[0, KM] / P[0, KF]
    return (float(t.sum()), a * float(np.dot(SX, t)), a * float(np.dot(SY, t)), k * float(np.dot(SIGMA, t)))


def _mix(P, thrust, tx, ty, tz) -> np.ndarray:
    out = np.zeros((1, 4))
    mix(P, 0, thrust, tx, ty, tz, out)
    return out[0]


def test_unsaturated_mix_is_exact():
    P = _P()
    t = _mix(P, 20.0, 0.3, -0.2, 0.01)
    assert _wrench(P, t) == pytest.approx((20.0, 0.3, -0.2, 0.01), abs=1e-9)
    assert (t > 0).all() and (t < 10.0).all()


def test_yaw_is_given_up_first_and_roll_pitch_keep_priority_over_thrust():
    P = _P()  # 10 N per rotor at most
    full = _mix(P, 38.0, 0.6, 0.0, 0.05)  # near full throttle, roll and a big yaw demand
    T, tx, ty, tz = _wrench(P, full)
    assert ((full >= -1e-12) & (full <= 10.0 + 1e-12)).all()
    assert tx == pytest.approx(0.6, abs=1e-9) and ty == pytest.approx(0.0, abs=1e-9)  # roll kept
    assert T < 38.0  # collective reduced to make room for roll
    assert abs(tz) < 0.05  # yaw scaled down
    assert tz * 0.05 >= 0  # ... but not reversed


def test_impossible_roll_is_scaled_and_the_rotors_stay_in_their_limits():
    P = _P()
    t = _mix(P, 20.0, 50.0, 0.0, 0.0)  # far beyond what the arms can produce
    assert ((t >= 0) & (t <= 10.0)).all()
    _, tx, ty, _ = _wrench(P, t)
    assert tx == pytest.approx(P[0, ARM_A] * 2 * 10.0, rel=1e-9)  # the most roll torque there is
    assert ty == pytest.approx(0.0, abs=1e-9)


def test_negative_or_zero_thrust_gives_idle_rotors():
    P = _P()
    np.testing.assert_allclose(_mix(P, -5.0, 0.0, 0.0, 0.0), 0.0)
    np.testing.assert_allclose(_mix(P, 100.0, 0.0, 0.0, 0.0), 10.0)  # and saturates at the top


# ---------------------------------------------------------------------------------------------- pacer
def test_pacer_keeps_simulated_time_at_speed_times_wall_time(monkeypatch):
    clock = {"t": 100.0}
    slept: list[float] = []
    monkeypatch.setattr(time, "perf_counter", lambda: clock["t"])

    def sleep(s: float) -> None:
        slept.append(s)
        clock["t"] += s

    monkeypatch.setattr(time, "sleep", sleep)
    p = Pacer(0.02, speed=2.0)
    p.pace(0.0)  # anchors
    p.pace(0.2)  # 0.2 s simulated at 2x: due 0.1 s after the anchor
    assert slept == pytest.approx([0.1]) and p.lateness == [0.0]
    clock["t"] += 0.5  # the simulation fell behind by 0.4 s (0.5 wall s for 0.2 sim s at 2x)
    p.pace(0.4)
    assert len(slept) == 1 and p.lateness[-1] == pytest.approx(0.4)
    st = p.stats()
    assert st["ticks"] == 2 and st["missed"] == 1 and st["late_ms_max"] == pytest.approx(400.0)
    p.reset(1.0)  # after a pause: re-anchored, no lateness carried over
    p.pace(1.1)
    assert slept[-1] == pytest.approx(0.05)


def test_realtime_run_is_paced_and_reports_lateness():
    sim = Simulation(make_scenario(duration=0.5), record=False, realtime=True, speed=5.0)
    t0 = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - t0
    assert wall >= 0.5 / 5.0 * 0.9  # never faster than 5x real time
    assert sim.pacer is not None and sim.pacer.stats()["ticks"] >= 20


# ------------------------------------------------------------------------------------- energy per task
def test_energy_is_booked_to_the_task_it_was_spent_in():
    sim = Simulation(make_scenario(duration=12.0), record=False)
    st, led = sim.state, sim.ledger
    sim.set_task(0, "Climb")
    st.target[0, 2] = 10.0
    sim.step(round(6.0 / sim.dt))
    e_climb = float(st.energy_used_j[0])
    sim.set_task(0, "Hover")
    sim.step(round(4.0 / sim.dt))
    e_total = float(st.energy_used_j[0])
    sim.close()
    booked = led.task_energy_j[0]
    assert booked["Climb"] == pytest.approx(e_climb, rel=1e-12)
    assert booked["Hover"] == pytest.approx(e_total - e_climb, rel=1e-9)
    assert sum(booked.values()) == pytest.approx(e_total, rel=1e-9)
    assert led.task_time_s[0]["Climb"] == pytest.approx(6.0, abs=sim.dt)
    assert led.task_time_s[0]["Hover"] == pytest.approx(sim.t - 6.0, abs=sim.dt)
    assert booked["Hover"] > 0 and booked["Climb"] / 6.0 > booked["Hover"] / 4.0  # climbing costs more
