"""Ground vehicles: kinematic bicycle model, speed and steering control, road-route following, battery."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skyemu.behaviors.logistics.car import CarPathPlanning, fillet_path, polyline_distance
from skyemu.dynamics.car import C_ACCEL, car_matrix, car_step
from skyemu.scenario import from_dict
from skyemu.scenario.schema import Battery, CarFeatures
from skyemu.sim import Simulation

ROAD = [[60.0, 0.0], [60.0, 60.0], [100.0, 100.0], [140.0, 100.0]]  # a 90° and two 45° corners


def scenario(duration: float = 60, car: dict | None = None, params: dict | None = None) -> dict:
    feats = {
        "weight": 1000,
        "motorForce": 1500,
        "brakeForce": 1500,
        "maxSpeedAllowed": 12,
        "maxBatteryCapacity": 27000,
        "roofPad": True,
        **(car or {}),
    }
    return {
        "name": "car",
        "duration": duration,
        "players": [
            {
                "algorithmScripts": ["DronePIDControlled"],
                "playerFeatures": {"unladenWeight": 2, "maxThrust": 60},
            },
            {
                "type": "Car",
                "group": "C",
                "playerFeatures": feats,
                "algorithmScripts": ["CarPIDControlled", "CarPathPlanning"],
                "behaviorParams": {"CarPathPlanning": {"waypoints": ROAD, **(params or {})}},
            },
        ],
        "world": {
            "size": [200, 160],
            "origin": [-20, -30],
            "pads": [{"name": "hub", "pos": [-10, -20, 0]}, {"name": "road", "pos": [0, 0, 0], "size": 8}],
        },
        "spawn": [{"group": "A", "pads": ["hub"]}, {"group": "C", "pads": ["road"]}],
    }


def test_bicycle_model_turns_on_the_kinematic_radius():
    f = CarFeatures(weight=1000, wheelBase=4.0, maxSteerAngle=30)
    C = car_matrix([f], Battery(), 9.81)
    pos, quat = np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]])
    yaw, speed, steer = np.zeros(1), np.array([5.0]), np.array([math.radians(20)])
    vel, e, soc, p = np.zeros((1, 3)), np.zeros(1), np.ones(1), np.zeros(1)
    pts = []
    for _ in range(4000):
        car_step(
            C, 0.004, np.zeros(1), np.array([math.radians(20)]), pos, quat, yaw, speed, steer, vel, e, soc, p
        )
        pts.append(pos[0, :2].copy())
    pts = np.array(pts)
    r = 4.0 / math.tan(math.radians(20))  # R = L / tan δ
    centre = np.array([0.0, r])
    assert np.linalg.norm(pts - centre, axis=1) == pytest.approx(r, abs=0.05)
    assert speed[0] == pytest.approx(5.0) and np.linalg.norm(vel[0, :2]) == pytest.approx(5.0)
    assert quat[0, 0] == pytest.approx(math.cos(yaw[0] / 2))
    assert e[0] > 0 and soc[0] < 1.0 and C[0, C_ACCEL] <= 0.8 * 9.81


def test_fillet_path_is_smooth_and_stays_near_the_road():
    path = fillet_path([np.array(p) for p in [[0.0, 0.0], *ROAD]], 10.0, 0.5)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert seg.max() <= 0.5 + 1e-9
    raw = np.array([[0.0, 0.0], *ROAD])
    assert max(polyline_distance(raw, p) for p in path) < 10 * (math.sqrt(2) - 1) + 0.1


def test_truck_follows_its_road_within_1m_and_stops_at_the_end():
    scn, _ = from_dict(scenario(duration=45))
    sim = Simulation(scn, record=False)
    beh = next(b for b in sim.behaviors if isinstance(b, CarPathPlanning))
    st = sim.state
    err, speeds, vels = [], [], []
    while sim.t < sim.duration - 1e-9:
        sim.step(25)
        err.append(beh.cross_track(1, st.car_pos_w[0]))
        speeds.append(float(st.car_speed[0]))
        vels.append(st.all_vel_w()[1].copy())
    assert max(err) < 1.0  # within 1 m of the road's centre line all the way
    assert max(speeds) <= 12.0 + 1e-6 and max(speeds) > 10.0  # reached (and kept) maxSpeedAllowed
    end = np.array(ROAD[-1])
    assert np.linalg.norm(st.car_pos_w[0, :2] - end) < 1.0 and abs(st.car_speed[0]) < 0.05
    assert st.task_names[st.task[1]] == "Arrived"
    v = np.array(vels)
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(max(speeds), rel=1e-6)  # all_vel_w has cars
    assert st.car_soc[0] < 1.0 and st.car_energy_used_j[0] > 0
    s = sim.close()
    assert s["cars"]["CAR002C"]["energy_wh"] > 0


def test_car_without_controller_stays_put():
    data = scenario(duration=3)
    data["players"][1]["algorithmScripts"] = []
    data["players"][1].pop("behaviorParams")
    scn, _ = from_dict(data)
    sim = Simulation(scn, record=False)
    p0 = sim.state.car_pos_w[0].copy()
    sim.run()
    np.testing.assert_allclose(sim.state.car_pos_w[0], p0)
