"""The fourth scenario with its simulated network (SIGCOMM'25 demo, original §6.4): the missions travel over
the radio; DRO001A's customer lies beyond the base station's range, so on the way there it loses coverage,
keeps its direction while braking, replans to the waiting truck's roof pad, lands on it and rides with it
towards the customer (the truck starts once the drone has landed); DRO002B stays in range and completes its
delivery. Shortened to 175 s: the ride is under way, DRO002B is back at its hub."""

from __future__ import annotations

import json

import numpy as np
from tests.conftest import SCENARIOS

from skyemu.net.simnet.extension import NetworkExtension
from skyemu.scenario.loader import from_dict
from skyemu.sim import Simulation

DURATION = 175.0


def _events(sim, kind, vehicle=None):
    return [e for e in sim.events if e["event"] == kind and (vehicle is None or e.get("vehicle") == vehicle)]


def test_coverage_loss_brake_replan_and_land_on_the_truck():
    data = json.loads((SCENARIOS / "fourth.json").read_text())
    assert data["network"]["mode"] == "sim"  # the scenario runs with the simulated network by default
    data["duration"] = DURATION
    sim = Simulation(from_dict(data)[0], record=False)
    st, net = sim.state, sim.extension(NetworkExtension)
    names = sim.model.names
    d1, d2, car = names.index("DRO001A"), names.index("DRO002B"), names.index("CAR003C")
    k = car - sim.model.n_drones
    brake, ride, online_b = [], [], []
    truck_moved_before_landing = 0.0
    while sim.t < sim.duration - 1e-9:
        sim.step(5)
        task = st.task_names[st.task[d1]]
        online_b.append(bool(net.coverage.online[d2]))
        if task == "EmergencyBrake":
            brake.append([sim.t, *st.vel_w[d1], bool(net.coverage.online[d1])])
        elif task == "RideTruck":
            c, s = np.cos(st.car_yaw[k]), np.sin(st.car_yaw[k])
            rel = st.pos_w[d1] - st.car_pos_w[k]
            ride.append([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1], rel[2], st.car_speed[k]])
        if not _events(sim, "truck_landed"):
            truck_moved_before_landing = max(truck_moved_before_landing, abs(float(st.car_speed[k])))
    s = sim.close()

    # missions went over the radio (acknowledged datagrams with a latency), not the in-process link
    received = [e for e in _events(sim, "mission_received") if "latency_s" in e]
    assert {e["vehicle"] for e in received} == {"DRO001A", "DRO002B"}
    assert all(e["latency_s"] > 0 for e in received)
    assert s["network"]["missions"]["missions_received"] == 2 and s["network"]["pdr"] > 0.3

    # DRO001A: coverage lost on the cruise leg towards its customer, then the brake
    (eb,) = _events(sim, "emergency_brake", "DRO001A")
    lost = [e for e in _events(sim, "coverage_lost", "DRO001A") if e["t"] <= eb["t"]]
    assert lost and eb["t"] - lost[-1]["t"] <= 1.0 + 0.11  # coverageGrace 1 s, network tick 0.1 s
    prev = next(e for e in _events(sim, "task", "DRO001A") if e["task"] == "EmergencyBrake")["previous"]
    assert prev in ("MoveToDelivery", "MoveToCheckPoint") and eb["speed_m_s"] > 10.0
    pad1 = np.array(sim.model.pads["customer1"].top_w)
    bs = sim.extension(NetworkExtension).station_pos[0]
    assert np.hypot(*(np.array(eb["pos"]) - bs)[0:2]) > 340.0  # out at the edge of the station's range
    assert np.hypot(*(pad1 - bs)[0:2]) > 500.0  # the customer is far beyond it
    b = np.array(brake)
    assert len(b) > 20 and not b[:, 4].any()  # braking out of coverage
    v = b[:, 1:4]
    speed = np.linalg.norm(v, axis=1)
    u0 = v[0] / speed[0]
    moving = speed > 1.0
    assert (v[moving] @ u0 / speed[moving]).min() > 0.95  # keeps its last direction while braking
    assert speed[-1] < 0.3 and speed[0] > 10.0  # and comes to a stop

    # replanned to the truck's pad at its altitude, landed on it, rode it
    (el,) = _events(sim, "emergency_truck_landing", "DRO001A")
    assert el["truck"] == "CAR003C" and el["t"] >= eb["t"]
    assert abs(el["altitude_m"] - 40.0) < 1.5  # above the pad at the cruise altitude first
    (tl,) = _events(sim, "truck_landed", "DRO001A")
    assert tl["t"] > el["t"] and truck_moved_before_landing < 0.05  # the truck waited for the drone
    drive = [e for e in _events(sim, "task", "CAR003C") if e["task"] == "Drive"]
    assert drive and abs(drive[0]["t"] - tl["t"]) < 0.1  # and drove off once it had landed
    tasks = [e["task"] for e in _events(sim, "task", "DRO001A")]
    i = tasks.index("EmergencyBrake")
    assert tasks[i : i + 4] == ["EmergencyBrake", "MoveToTruck", "LandOnTruck", "RideTruck"]
    off = np.array(ride)
    assert len(off) > 100 and off[:, 3].max() > 3.0  # rode while the truck drove towards the customer…
    assert np.ptp(off[:, 0]) < 0.3 and np.ptp(off[:, 1]) < 0.3 and np.ptp(off[:, 2]) < 0.1  # …on its pad
    assert abs(off[0, 0] - (-1.5)) < 0.6  # the pad 1.5 m behind the truck's centre
    d_car = np.hypot(*(st.car_pos_w[k] - pad1)[0:2])
    assert d_car < np.hypot(*(np.array(el["pad"]) - pad1)[0:2]) - 100.0  # carried towards the customer
    assert not st.controlled[d1] and st.task_names[st.task[d1]] == "RideTruck"

    # DRO002B stayed in range the whole time and completed its delivery
    assert all(online_b) and not _events(sim, "coverage_lost", "DRO002B")
    assert not _events(sim, "emergency_brake", "DRO002B")
    m2 = next(m for m in s["logistics"]["missions"] if m["vehicle"] == "DRO002B")
    assert m2["status"] == "Completed" and m2["t_delivered"] is not None
    assert s["collisions"] == 0 and s["battery_cutoffs"] == 0
