"""The third scenario (paper §4.3): two delivery drones in a city with 18 pickup and 18 customer pads, a base
station on a mast above the roofs, benches, a parked car — the whole 300 s run with its simulated network
(missions and status reports over the radio), its files and plots."""

from __future__ import annotations

import csv
import json

from tests.conftest import SCENARIOS

from skyemu import load
from skyemu.analysis.plots import plot_run
from skyemu.sim import Simulation


def test_third_scenario_runs_delivers_and_plots(tmp_path):
    scn = load(SCENARIOS / "third.json")
    pads = scn.world.pads
    assert sum(p.kind == "pickup" for p in pads) == 18 and sum(p.kind == "customer" for p in pads) == 18
    assert scn.world.baseStations and any(o.kind == "bench" for o in scn.world.objects)
    assert any(o.kind == "car" for o in scn.world.objects)
    run = tmp_path / "run"
    sim = Simulation(scn, out_dir=run)
    s = sim.run()
    lg = s["logistics"]
    assert s["completed"] and s["collisions"] == 0 and s["battery_cutoffs"] == 0
    assert lg["missions_completed"] >= 2 and lg["missions_generated"] >= 3  # missions keep coming
    assert {m["vehicle"] for m in lg["missions"] if m["status"] == "Completed"} == {"DRO001A", "DRO002B"}
    assert lg["delivery_time_s"]["mean"] > 0 and lg["energy_per_delivered_kg_wh"] > 0
    assert len(lg["drones_flying_per_minute"]) == 5
    # the network: the drones are covered most of the time and lose it only down in the street canyons
    net = s["network"]
    assert net["mode"] == "sim" and net["pdr"] > 0.5
    mis = net["missions"]
    assert mis["missions_received"] == mis["missions_sent"] == lg["missions_generated"]
    assert mis["missions_undeliverable"] == 0
    assigned = [e for e in sim.events if e["event"] == "mission_assigned"]
    over_air = [e for e in sim.events if e["event"] == "mission_received" and "latency_s" in e]
    assert len(over_air) == len(assigned) and all(0 < e["latency_s"] < 0.1 for e in over_air)
    attach = {e["vehicle"] for e in sim.events if e["event"] == "attach" and e["t"] == 0.0}
    assert attach == {"DRO001A", "DRO002B"}
    for name in ("DRO001A", "DRO002B"):
        assert net["nodes"][name]["time_out_of_coverage_s"] < 0.3 * 300
    task = {}
    for e in sim.events:
        if e["event"] == "task":
            task[e["vehicle"]] = e["task"]
        elif e["event"] == "coverage_lost":
            assert task[e["vehicle"]] in ("Land", "TakeOff", "PickUpPackage", "DeliverPackage"), e
    for f in ("network.parquet", "network_links.csv", "rssi/DRO001A_rssi.csv", "rssi/DRO002B_rssi.csv"):
        assert (run / f).exists(), f
    assert set(lg["task_execution_time_s"]) >= {"TakeOff", "MoveToCheckPoint", "Land", "PickUpPackage"}
    with open(run / "missions.csv", newline="") as f:
        rows = list(csv.reader(f))
    # the original MissionLogger header (reference/original-system.md, MissionsLogs_yyyyMMdd_HHmmss.csv)
    original = [
        "PlayerName",
        "CurrentTime",
        "Latitude",
        "Longitude",
        "Altitude",
        "Azimuth",
        "BatteryLevel",
        "CurrentState",
        "MissionId",
        "MissionStatus",
        "arrivalDateTime",
        "action",
        "priority",
        "packageWeight",
    ]
    assert rows[0] == original and len(rows) - 1 == 2 * 300
    summary = json.loads((run / "summary.json").read_text())
    assert summary["logistics"]["missions_completed"] == lg["missions_completed"]
    files = plot_run(run)
    names = {p.name for p in files}
    assert {
        "altitude.png",
        "trajectories_3d.png",
        "battery_per_task.png",
        "battery_missions.png",
        "mission_timeline.png",
        "rssi.png",
        "coverage_map.png",
    } <= names
    for p in files:
        assert p.stat().st_size > 10_000, p
