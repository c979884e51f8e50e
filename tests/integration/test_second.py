"""The second scenario (paper §4.2): four drones with different sensors and behaviours in a city block.

The LiDAR drone D crosses two buildings with the VFH planner and finishes with zero collisions; the same
route flown without avoidance (and a shortened copy of the scenario with D alone) collides.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pyarrow.parquet as pq
from tests.conftest import SCENARIOS

from skyemu.scenario import from_dict, load
from skyemu.sim import Simulation


def test_second_scenario_full_run(tmp_path):
    scn = load(SCENARIOS / "second.json")
    sim = Simulation(scn, out_dir=tmp_path / "r")
    summary = sim.run()
    ev = sim.events
    assert summary["collisions"] == 0 and not [e for e in ev if e["event"] == "collision"]
    v = summary["vehicles"]
    # D: route with obstacle avoidance, finished
    done = [e for e in ev if e["event"] == "route_done" and e["vehicle"] == "DRO004D"]
    assert done and done[0]["avoidances"] >= 2
    assert v["DRO004D"]["final_task"] == "RouteDone"
    assert np.allclose(sim.state.pos_w[3], [344.0, 242.5, 60.0], atol=1.0)
    # A and B: pickup -> delivery with landings, resting on the customer pads
    for i, pad in ((0, "customer1"), (1, "customer2")):
        top = np.array(sim.model.pads[pad].top_w)
        assert np.linalg.norm(sim.state.pos_w[i, :2] - top[:2]) < 0.5
        assert abs(sim.state.pos_w[i, 2] - top[2]) < 0.5 and not sim.state.armed[i]
    # C: looping route, a depth photo every 30 s
    shots = [e for e in ev if e["event"] == "photo"]
    assert [round(e["t"]) for e in shots] == [31, 61, 91, 121, 151]
    imgs = sorted((tmp_path / "r" / "images" / "DRO003C").glob("*.png"))
    assert len(imgs) == 10
    assert summary["sensors"]["camera"]["photos"] == {"DRO003C": 5}
    # D's LiDAR: 7000 rays/s of 360 → 19.4 scans/s; decimated point cloud and telemetry column
    lid = summary["sensors"]["lidar"]["vehicles"]["DRO004D"]
    assert abs(lid["scans"] - 180 * 7000 / 360) <= 2
    assert 2.0 < lid["min_distance_m"] < 10.0
    pts = pq.read_table(tmp_path / "r" / "lidar.parquet").to_pydict()
    assert len(set(pts["scan"])) > 100 and set(pts["vehicle"]) == {"DRO004D"}
    tel = pq.read_table(tmp_path / "r" / "telemetry.parquet", columns=["vehicle", "lidar_nearest_m"])
    names = tel.column("vehicle").to_pylist()
    near = np.array(tel.column("lidar_nearest_m").to_pylist(), dtype=float)
    is_d = np.array([n == "DRO004D" for n in names])
    assert np.isnan(near[~is_d]).all() and np.isfinite(near[is_d]).any()


def _only_d(behavior: str, duration: float) -> dict:
    raw = json.loads((SCENARIOS / "second.json").read_text())
    d = copy.deepcopy(raw)
    p = next(x for x in d["players"] if x["group"] == "D")
    params = p["behaviorParams"]["DroneVFHAvoidance"]
    p["algorithmScripts"] = ["DronePIDControlled", behavior]
    p["behaviorParams"] = {behavior: {**params, "photoInterval": 0}}
    d["players"] = [p]
    d["spawn"] = [s for s in d["spawn"] if s["group"] == "D"]
    d["duration"] = duration
    return d


def test_same_route_without_avoidance_collides():
    scn, _ = from_dict(_only_d("DroneSimpleRoutePlanning", 25))
    sim = Simulation(scn, record=False)
    sim.run()
    hits = [e for e in sim.events if e["event"] == "collision"]
    assert hits and hits[0]["other"] == "office_tower" and hits[0]["rel_speed"] > 2.0
    assert not [e for e in sim.events if e["event"] == "route_done"]


def test_shortened_copy_with_avoidance_alone():
    scn, _ = from_dict(_only_d("DroneVFHAvoidance", 110))
    sim = Simulation(scn, record=False)
    sim.run()
    assert not [e for e in sim.events if e["event"] == "collision"]
    assert [e for e in sim.events if e["event"] == "route_done"]
