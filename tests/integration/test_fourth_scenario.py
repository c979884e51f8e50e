"""The fourth scenario (SIGCOMM'25 demo, flight side) without the network: two drones and a truck with a roof
pad. DRO001A picks up its package, lands on the moving truck (planned ``viaTruck`` ride), rides with it to
the customer's street, takes off and delivers; DRO002B does an ordinary delivery; the truck follows its
road. (With the network, the default of ``fourth.json``, the truck landing is the reaction to coverage loss:
``test_fourth_network.py``.)"""

from __future__ import annotations

import json

import numpy as np
from tests.conftest import SCENARIOS

from skyemu.behaviors.logistics.car import CarPathPlanning
from skyemu.behaviors.logistics.extension import LogisticsExtension
from skyemu.scenario.loader import from_dict
from skyemu.sim import Simulation


def _moving_truck_scenario():
    """fourth.json with the truck leaving on a timer (50 s, 4 m/s): the drone lands on it while it drives."""
    data = json.loads((SCENARIOS / "fourth.json").read_text())
    data["duration"] = 260
    params = data["players"][2]["behaviorParams"]["CarPathPlanning"]
    params.update(startWhen="time", startAt=50, speed=4.0)
    return from_dict(data)[0]


def test_drone_lands_on_the_moving_truck_and_rides_with_it():
    scn = _moving_truck_scenario()
    sim = Simulation(scn, record=False, options={"network": "off"})
    from skyemu.ext.contracts import RadioView

    assert sim.extension(RadioView) is None
    st = sim.state
    car = sim.model.names.index("CAR003C")
    k = car - sim.model.n_drones
    beh = next(b for b in sim.behaviors if isinstance(b, CarPathPlanning))
    drone = beh_drone = 0
    landed_speed = None
    ride_offsets, road_err = [], []
    while sim.t < sim.duration - 1e-9:
        sim.step(25)
        task = st.task_names[st.task[drone]]
        if landed_speed is None and any(e["event"] == "truck_landed" for e in sim.events[-20:]):
            landed_speed = float(st.car_speed[k])
        if task == "RideTruck":
            c, s = np.cos(st.car_yaw[k]), np.sin(st.car_yaw[k])
            rel = st.pos_w[beh_drone] - st.car_pos_w[k]
            ride_offsets.append([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1], rel[2], st.car_speed[k]])
        if st.task_names[st.task[car]] == "Drive":
            road_err.append(beh.cross_track(car, st.car_pos_w[k]))
    s = sim.close()
    assert landed_speed is not None and landed_speed > 2.0  # it landed on the truck while the truck drove
    off = np.array(ride_offsets)
    assert len(off) > 50 and off[:, 3].max() > 2.0  # it rode while the truck moved…
    assert np.ptp(off[:, 0]) < 0.3 and np.ptp(off[:, 1]) < 0.3 and np.ptp(off[:, 2]) < 0.1  # …on its pad
    assert abs(off[0, 0] - (-1.5)) < 0.6  # the pad is 1.5 m behind the truck's centre
    assert max(road_err) < 1.0  # the truck follows its road within 1 m
    lg = s["logistics"]
    assert lg["missions_completed"] == 2 and s["collisions"] == 0
    m1 = next(m for m in lg["missions"] if m["vehicle"] == "DRO001A")
    assert m1["status"] == "Completed"
    pad = np.array(sim.model.pads["customer1"].top_w)
    slot = sim.extension(LogisticsExtension).pool.by_mission(m1["missionId"])
    assert (
        np.hypot(*(sim.extension(LogisticsExtension).pool.position(slot) - pad)[0:2]) < 0.5
    )  # delivered on the customer pad
    tasks = [e["task"] for e in sim.events if e["event"] == "task" and e["vehicle"] == "DRO001A"]
    assert tasks[5:10] == ["TakeOff", "MoveToTruck", "LandOnTruck", "RideTruck", "TakeOff"]
