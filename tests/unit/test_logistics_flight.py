"""Logistics in flight: the 15 steps in order, the package rides with the drone and rests on the customer
pad, hover power with a 5 kg package, refusal of a package too heavy, queueing, assignment policies,
missions.csv."""

from __future__ import annotations

import copy
import csv
import math

import numpy as np
import pytest

from skyemu.behaviors.logistics.extension import CSV_COLUMNS, LogisticsExtension
from skyemu.model.airframe import hover_mech_power
from skyemu.model.arrays import B_AVIONICS, B_EFFICIENCY
from skyemu.scenario import from_dict
from skyemu.sim import Simulation

FIFTEEN = [
    "TakeOff",
    "MoveToCheckPoint",
    "MoveToPickupPackage",
    "Land",
    "PickUpPackage",
    "TakeOff",
    "MoveToCheckPoint",
    "MoveToDelivery",
    "Land",
    "DeliverPackage",
    "TakeOff",
    "MoveToCheckPoint",
    "ReturnToHub",
    "Land",
    "StandBy",
]

DRONE = {
    "algorithmScripts": [
        "DronePIDControlled",
        "DroneRouthPlanning",
        "DroneCurrentState",
        "DroneInternalLogistics",
    ],
    "playerFeatures": {
        "unladenWeight": 14,
        "maxThrust": 294,
        "maxAltitude": 12,
        "maxSpeedManufacturer": 15,
        "maximumTiltAngle": 15,
    },
}


def scenario(n_drones: int = 1, duration: float = 80, logistics: dict | None = None, features=None) -> dict:
    players = []
    for k in range(n_drones):
        p = copy.deepcopy(DRONE)
        p["group"] = "AB"[k]
        p["playerFeatures"].update((features or [{}] * n_drones)[k])
        players.append(p)
    return {
        "name": "logi",
        "duration": duration,
        "players": players,
        "world": {
            "size": [160, 160],
            "origin": [-80, -80],
            "pads": [
                {"name": "hubA", "pos": [0, 0, 0]},
                {"name": "hubB", "pos": [-30, 0, 0]},
                {"name": "p1", "kind": "pickup", "pos": [20, 0, 0]},
                {"name": "p2", "kind": "pickup", "pos": [-40, 15, 0]},
                {"name": "c1", "kind": "customer", "pos": [20, 20, 4]},
                {"name": "c2", "kind": "customer", "pos": [-20, 25, 0]},
            ],
            "buildings": [{"name": "shop", "center": [20, 20], "size": [8, 8, 4]}],
        },
        "spawn": [{"group": "AB"[k], "pads": [f"hub{'AB'[k]}"]} for k in range(n_drones)],
        "logistics": {
            "firstMissionAt": 1,
            "missionInterval": 0,
            "maxMissions": 1,
            "packageWeight": [5, 5],
            **(logistics or {}),
        },
    }


def test_full_mission_15_steps_package_rides_and_rests_on_customer_pad(tmp_path):
    scn, _ = from_dict(scenario(duration=80))
    sim = Simulation(scn, out_dir=tmp_path / "run")
    lg = sim.extension(LogisticsExtension)
    slot = None
    offsets, payload = [], []
    while sim.t < sim.duration - 1e-9:
        sim.step(25)  # 0.1 s
        slot = slot or lg.pool.by_mission(next(iter(lg.missions), ""))
        task = sim.state.task_names[sim.state.task[0]]
        if slot is not None and task in ("MoveToCheckPoint", "MoveToDelivery") and slot.state == "carried":
            offsets.append(lg.pool.position(slot) - sim.state.pos_w[0])
            payload.append(sim.state.payload_kg[0])
    summary = sim.close()
    tasks = [e["task"] for e in sim.events if e["event"] == "task" and e["vehicle"] == "DRO001A"]
    assert tasks == FIFTEEN
    statuses = [e["status"] for e in sim.events if e["event"] == "mission_status"]
    assert statuses == ["PackageDelivered", "Completed"]
    lgs = summary["logistics"]
    assert lgs["missions_completed"] == 1 and lgs["delivered_kg"] == 5.0 and summary["collisions"] == 0
    assert lgs["energy_per_delivered_kg_wh"] > 0 and lgs["delivery_time_s"]["n"] == 1
    # the package rode with the drone: a rigid offset right under it; its mass was the controller's payload
    off = np.array(offsets)
    assert len(off) > 20
    assert np.abs(off[:, 0:2]).max() < 0.1 and np.ptp(off[:, 2]) < 0.05
    assert payload and min(payload) == pytest.approx(5.0)
    # ... and rests on the customer pad afterwards; the drone is home and the payload is gone
    pad = np.array(sim.model.pads["c1"].top_w)
    p = lg.pool.position(slot)
    assert np.hypot(*(p - pad)[0:2]) < 0.5 and p[2] == pytest.approx(pad[2] + slot.info.size / 2, abs=0.02)
    assert slot.state == "delivered" and sim.state.payload_kg[0] == 0.0
    home = sim.model.spawn_pos_w[0]
    assert np.linalg.norm(sim.state.pos_w[0] - home) < 0.3
    # missions.csv: the original columns, one row per vehicle per second
    with open(tmp_path / "run" / "missions.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) - 1 == 80
    assert rows[1][8:] == ["NaN", "NaN", "NaN", "NaN", "0", "0"]
    mid = next(iter(lg.missions))
    states = {r[7] for r in rows[1:] if r[8] == mid}
    assert {"TakeOff", "PickUpPackage", "DeliverPackage", "ReturnToHub"} <= states


def test_hover_power_with_a_5kg_package_matches_the_battery_model():
    scn, _ = from_dict(scenario(logistics={"maxMissions": 0}))
    sim = Simulation(scn, record=False)
    lg = sim.extension(LogisticsExtension)
    st = sim.state
    slot = lg.pool.place("manual", np.array(sim.model.pads["hubA"].top_w), 5.0, 0.0)
    sim.step(25)
    lg.pool.attach(slot, 0, sim.t)
    st.target[0, 2] = 8.0
    sim.run(until=25.0)
    z0 = st.pos_w[0, 2]
    p = []
    for _ in range(100):
        sim.step(5)
        p.append(st.power_watt[0])
    af, bp = sim.model.airframes[0], sim.model.batteries[0]
    expected = hover_mech_power(af, bp, sim.g, af.mass + 5.0) / st.B[0, B_EFFICIENCY] + st.B[0, B_AVIONICS]
    unladen = hover_mech_power(af, bp, sim.g) / st.B[0, B_EFFICIENCY] + st.B[0, B_AVIONICS]
    assert abs(st.pos_w[0, 2] - 8.0) < 0.2 and abs(st.pos_w[0, 2] - z0) < 0.05  # holds altitude with the load
    assert np.mean(p) == pytest.approx(expected, rel=0.03)
    assert np.mean(p) > 1.4 * unladen  # (19/14)^1.5 = 1.58 of the rotor power: the mass loads the battery
    assert np.linalg.norm(lg.pool.position(slot) - st.pos_w[0]) < 0.5  # it hangs under the drone


def test_package_too_heavy_is_refused_without_crashing():
    # (14 + 5) kg · g = 186 N > 0.75 × 240 N
    scn, _ = from_dict(scenario(duration=6, features=[{"maxThrust": 240}]))
    sim = Simulation(scn, record=False)
    s = sim.run()
    refused = [e for e in sim.events if e["event"] == "mission_refused"]
    assert refused and "maxThrust" in refused[0]["reason"]
    assert s["logistics"]["missions_canceled"] == 1 and s["collisions"] == 0
    assert sim.state.task_names[sim.state.task[0]] == "StandBy" and sim.state.pos_w[0, 2] < 0.3
    assert lg_package_parked(sim)


def lg_package_parked(sim) -> bool:
    return all(s.state == "parked" for s in sim.extension(LogisticsExtension).pool.slots)


def test_missions_queue_while_drones_are_busy_and_all_get_served():
    lg = {"missionInterval": 4, "maxMissions": 4, "packageWeight": [0.5, 2.0]}
    scn, _ = from_dict(scenario(n_drones=2, duration=175, logistics=lg))
    sim = Simulation(scn, record=False)
    s = sim.run()["logistics"]
    assert s["missions_generated"] == 4 and s["queue_max"] >= 1  # some waited for a free drone
    assert s["missions_completed"] == 4 and s["queue_length_end"] == 0
    assert max(m["t_assigned"] - m["t_arrival"] for m in s["missions"]) > 10
    assert {m["vehicle"] for m in s["missions"]} == {"DRO001A", "DRO002B"}
    assert s["collisions"] == 0
    assert len(s["drones_flying_per_minute"]) == 3 and max(s["drones_flying_per_minute"]) > 1.0


@pytest.mark.parametrize(
    ("policy", "battery", "expected"),
    [
        ("first-free", [100, 100], "DRO001A"),
        ("nearest", [100, 100], "DRO002B"),
        ("battery-aware", [26, 90], "DRO002B"),
        ("battery-aware", [95, 90], "DRO001A"),
    ],
)
def test_assignment_policy(policy, battery, expected):
    lg = {"policy": policy, "pickupPads": ["p2"], "minBatteryPercent": 25}
    feats = [{"batteryStartPercentage": b} for b in battery]
    scn, _ = from_dict(scenario(n_drones=2, duration=1.5, logistics=lg, features=feats))
    sim = Simulation(scn, record=False)
    sim.run()
    got = [e["vehicle"] for e in sim.events if e["event"] == "mission_assigned"]
    assert got == [expected]
    if policy == "battery-aware":
        ext = sim.extension(LogisticsExtension)
        assert math.isfinite(ext._mission_pct(0, next(iter(ext.missions.values()))))
