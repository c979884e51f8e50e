"""Airframe description: presets with their sources, the optional playerFeatures keys, frames, rotor drag,
per-drone battery blocks, and the timestep rule of ``skyemu validate``."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys

import mujoco
import numpy as np
import pyarrow.parquet as pq
import pytest
from tests.conftest import DRONE, make_scenario

from skyemu.dynamics.rotors import rotor_forces
from skyemu.model.airframe import MAX_ROTORS, airframe, allocation, battery_params, mixer_matrix
from skyemu.model.airframes import preset, preset_names
from skyemu.model.arrays import airframe_matrix
from skyemu.scenario import ScenarioError, from_dict
from skyemu.scenario.schema import Battery, DroneFeatures, DronePlayer
from skyemu.sim import Simulation

G = 9.81


def _player(**kw) -> dict:
    p = copy.deepcopy(DRONE)
    p.update(kw)
    return p


def test_presets_cite_a_source_for_every_key():
    assert {"crazyflie2", "x500v2", "dji_m100", "delivery14", "hexa25"} <= set(preset_names())
    for name in preset_names():
        rec = preset(name)
        cited = {k.strip() for keys in rec["sources"] for k in keys.split(",")}
        missing = (
            set(rec["features"]) - cited - ({"batteryStartPercentage"} if "all keys" in cited else set())
        )
        assert not missing or "all keys" in cited, f"{name}: no source for {missing}"
        DroneFeatures(**rec["features"])  # valid


def test_crazyflie_preset_has_the_published_parameters():
    af = airframe(DronePlayer(airframe="crazyflie2").playerFeatures)
    assert af.mass == 0.027 and af.inertia == (1.4e-5, 1.4e-5, 2.17e-5)
    assert af.kf == pytest.approx(3.16e-10 * (60 / (2 * math.pi)) ** 2, rel=1e-4)  # per RPM² -> per (rad/s)²
    assert af.max_thrust / (af.mass * G) == pytest.approx(2.25, rel=0.01)  # thrust2weight of cf2x.urdf
    hover_rpm = math.sqrt(af.mass * G / (4 * af.kf)) * 60 / (2 * math.pi)
    assert hover_rpm == pytest.approx(14468, rel=0.005)


def test_player_keys_override_the_preset_and_the_resolved_file_round_trips():
    scn, _ = from_dict({"players": [_player(airframe="x500v2", playerFeatures={"unladenWeight": 2.5})]})
    f = scn.players[0].playerFeatures
    assert f.unladenWeight == 2.5 and f.kF == 8.54858e-6 and f.motorTimeConstantDown == 0.025
    again, _ = from_dict(json.loads(scn.model_dump_json()))
    assert again.players[0].playerFeatures == f


def test_unknown_preset_is_one_clear_error():
    with pytest.raises(ScenarioError) as ei:
        from_dict({"players": [_player(airframe="crazyflie9")]})
    msg = str(ei.value.problems[0])
    assert "unknown preset 'crazyflie9'" in msg and "crazyflie2" in msg


def test_original_keys_keep_their_meaning():
    f = DroneFeatures(unladenWeight=14, maxThrust=294, propellerMaxRPM=7000)
    af = airframe(f)
    assert af.kf == pytest.approx(294 / (4 * (7000 * 2 * math.pi / 60) ** 2))
    assert af.max_thrust == pytest.approx(294) and af.n_rotors == 4


def test_kf_and_km_keys_define_the_rotors():
    f = DroneFeatures(unladenWeight=1.0, kF=5e-6, kM=1e-7, propellerMaxRPM=60 / (2 * math.pi) * 1000)
    af = airframe(f)
    assert af.kf == 5e-6 and af.km == 1e-7
    assert af.max_thrust == pytest.approx(4 * 5e-6 * 1000**2)


def test_full_inertia_tensor_reaches_mujoco():
    tensor = [[0.03, 0.001, 0.0], [0.001, 0.04, 0.0], [0.0, 0.0, 0.06]]
    scn = make_scenario(features={"inertia": tensor})
    sim = Simulation(scn, record=False)
    b = sim.model.drone_body0
    eig = np.sort(np.linalg.eigvalsh(np.array(tensor)))
    assert np.sort(sim.model.mj.body_inertia[b]) == pytest.approx(eig, rel=1e-6)
    assert sim.model.airframes[0].inertia == (0.03, 0.04, 0.06)


@pytest.mark.parametrize("frame,n", [("quadX", 4), ("quadPlus", 4), ("hexX", 6), ("octX", 8)])
def test_frames_mix_exactly(frame, n):
    af = airframe(DroneFeatures(unladenWeight=5, frame=frame))
    assert af.n_rotors == n
    assert allocation(af) @ mixer_matrix(af) == pytest.approx(np.eye(4), abs=1e-9)
    spins = np.array(af.rotor_spin)
    assert spins.sum() == 0  # torque-balanced
    scn = make_scenario(features={"frame": frame, "unladenWeight": 5, "maxThrust": 2 * 5 * G})
    sim = Simulation(scn, record=False)
    st = sim.state
    st.target[0, 2] = st.pos_w[0, 2] + 5
    sim.step(int(8 / sim.dt))
    assert abs(st.pos_w[0, 2] - st.target[0, 2]) < 0.05
    assert np.count_nonzero(st.thrust[0]) == n
    assert st.thrust[0].sum() == pytest.approx(5 * G, rel=0.02)
    sim.close()


def test_explicit_rotor_layout_and_validation():
    lay = {"positions": [[0.3, 0.0], [-0.15, 0.26], [-0.15, -0.26]], "spin": [1, -1, 1]}
    f = DroneFeatures(unladenWeight=2, frame=lay)
    assert airframe(f).n_rotors == 3
    with pytest.raises(ScenarioError):
        from_dict(
            {"players": [_player(playerFeatures={"frame": {"positions": [[1, 0]] * 4, "spin": [1, -1]}})]}
        )


def test_rotor_drag_is_proportional_to_rotor_speed_times_airspeed():
    af = airframe(DroneFeatures(unladenWeight=2, rotorDrag=1e-4, rotorDragZ=2e-4, dragArea=0, linearDrag=0))
    P = airframe_matrix([af])
    quat = np.array([[1.0, 0, 0, 0]])
    out = {}
    for w in (400.0, 800.0):
        omega = np.zeros((1, MAX_ROTORS))
        omega[0, :4] = w
        sp = np.zeros((1, MAX_ROTORS))
        sp[0, :4] = af.kf * w * w
        xfrc = np.zeros((1, 6))
        rotor_forces(P, 1e-4, sp, omega, np.array([[0, 0, 10.0]]), quat, np.array([[3.0, 0, -1.0]]),
                     np.zeros((1, 3)), np.zeros((1, 3)), False, np.zeros((1, MAX_ROTORS)), xfrc)  # fmt: skip
        out[w] = xfrc[0, :3].copy()
    assert out[400.0][0] == pytest.approx(-1e-4 * 4 * 400 * 3.0, rel=1e-3)
    assert out[800.0][0] == pytest.approx(2 * out[400.0][0], rel=1e-3)  # ∝ ω
    assert out[400.0][2] - 4 * af.kf * 400**2 == pytest.approx(2e-4 * 4 * 400 * 1.0, rel=1e-3)


def test_no_fixed_angular_damping_a_free_spinning_drone_keeps_its_spin():
    scn = make_scenario(player={"airframe": "crazyflie2", "playerFeatures": {}})
    sim = Simulation(scn, record=False)
    st = sim.state
    st.controlled[:] = False
    st.pos_w[0, 2] = 50.0
    st.omega_b[0] = (0.0, 0.0, 2.0)
    sim.step(int(1.0 / sim.dt))
    assert st.omega_b[0, 2] == pytest.approx(2.0, rel=1e-3)  # rotors stopped: nothing damps it


def test_per_drone_battery_block_overrides_the_scenario():
    f = DroneFeatures(
        unladenWeight=2,
        maxThrust=40,
        battery={"model": "physical", "efficiency": 0.7, "capacity": 6000, "cells": 4},
    )
    bp = battery_params(f, airframe(f), Battery(), G, 1.225)
    assert bp.efficiency == 0.7 and bp.cells == 4
    assert bp.energy_j == pytest.approx(6.0 * 11.1 * 3600)


def test_validate_rejects_a_timestep_too_coarse_for_the_motors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"players": [_player(playerFeatures={"motorTimeConstant": 0.003})]}))
    r = subprocess.run([sys.executable, "-m", "skyemu", "validate", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    text = " ".join(r.stderr.split())  # rich wraps long lines
    assert "motorTimeConstant" in text and "physics.timestep to 1 ms" in text
    ok = tmp_path / "ok.json"
    ok.write_text(
        json.dumps(
            {
                "players": [_player(playerFeatures={"motorTimeConstant": 0.003})],
                "physics": {"timestep": 0.001, "controlRate": 1000},
            }
        )
    )
    r = subprocess.run([sys.executable, "-m", "skyemu", "validate", str(ok)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("name", ["crazyflie2", "x500v2", "dji_m100", "delivery14", "hexa25"])
def test_presets_are_stable_at_the_default_rate_without_warnings(name):
    scn, warnings = from_dict({"players": [_player(airframe=name, playerFeatures={})]})
    assert not [w for w in warnings if "timestep" in str(w)]
    assert scn.physics.timestep == 0.004


def test_power_curve_plot_from_the_cli(tmp_path):
    scn = tmp_path / "pc.json"
    scn.write_text(json.dumps({"players": [_player(airframe="x500v2", playerFeatures={})]}))
    png = tmp_path / "pc.png"
    r = subprocess.run(
        [sys.executable, "-m", "skyemu", "plot", "--power-curve", str(scn), "-o", str(png)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_mujoco_sees_the_preset_rotor_count():
    scn = make_scenario(player={"airframe": "hexa25", "playerFeatures": {}})
    sim = Simulation(scn, record=False)
    names = [mujoco.mj_id2name(sim.model.mj, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(sim.model.mj.ngeom)]
    assert sum(1 for n in names if n and "rotor" in n) == 6


def test_telemetry_records_every_rotor_of_a_hexacopter_and_nan_for_a_quad_without_them(tmp_path):
    climb = {
        "algorithmScripts": ["DronePIDControlled", "ScriptedTarget"],
        "behaviorParams": {"ScriptedTarget": {"moves": [{"do": "takeoff", "height": 3}]}},
    }
    hexa = _player(airframe="hexa25", playerFeatures={}, group="H", **climb)
    quad = _player(group="Q")
    world = {
        "size": [400, 400],
        "origin": [-200, -200],
        "pads": [
            {"name": "h1", "kind": "hub", "pos": [0, 0, 0]},
            {"name": "h2", "kind": "hub", "pos": [20, 0, 0]},
        ],
    }
    scn = make_scenario(players=[hexa, quad], duration=4, world=world)
    sim = Simulation(scn, out_dir=tmp_path / "run")
    sim.run()
    sim.close()
    hexa_name, quad_name = sim.model.names[:2]
    tel = pq.read_table(tmp_path / "run" / "telemetry.parquet").to_pandas()
    rotor_cols = sorted(c for c in tel.columns if c.startswith("rotor_speed_"))
    assert rotor_cols == [f"rotor_speed_{k}" for k in range(6)]
    assert "thrust_5" in tel.columns and "thrust_6" not in tel.columns
    h = tel[tel.vehicle == hexa_name]
    flying = h[h.thrust_n > 0.5 * 25 * G]
    assert len(flying) > 10
    # all six rotors spin and share the load: rotors 4 and 5 are recorded like rotors 0..3
    speeds = flying[[f"rotor_speed_{k}" for k in range(6)]].to_numpy()
    assert (speeds > 100).all()
    assert np.allclose(flying[[f"thrust_{k}" for k in range(6)]].sum(axis=1), flying.thrust_n, rtol=1e-9)
    q = tel[tel.vehicle == quad_name]
    assert q.rotor_speed_4.isna().all() and q.thrust_5.isna().all()
    assert q.rotor_speed_3.notna().all()
