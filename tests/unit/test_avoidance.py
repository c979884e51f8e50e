"""Obstacle avoidance: free-distance geometry, the original slide-right rule, the VFH planner, validation."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from tests.conftest import make_scenario

from skyemu.behaviors.avoidance import free_distance
from skyemu.scenario import ScenarioError, from_dict
from skyemu.sim import Simulation

LIDAR = {"lidarRange": 50, "numRaysHorizontal": 360, "pointsPerSecond": 7000, "mount": "level"}
WALL = {"name": "wall", "center": [40, 0], "size": [4, 30, 40]}  # across the x axis, 38–42 m


def test_free_distance_of_a_disc():
    pts = np.array([[10.0, 0.0]])
    th = np.radians([0, 45, 90, 180, 5])
    dirs = np.stack([np.cos(th), np.sin(th)], axis=1)
    free = free_distance(pts, dirs, 1.0)
    assert free[0] == pytest.approx(9.0)  # head-on: centre stops 1 m short
    assert np.isinf(free[1]) and np.isinf(free[2]) and np.isinf(free[3])
    lat = 10 * np.sin(np.radians(5))  # 0.87 m to the side: grazes the disc
    assert free[4] == pytest.approx(10 * np.cos(np.radians(5)) - np.sqrt(1 - lat**2))
    assert np.isinf(free_distance(np.zeros((0, 2)), dirs, 1.0)).all()
    assert free_distance(np.array([[0.5, 0.0]]), dirs[:1], 1.0)[0] == 0.0  # already touching


def _run(behavior, duration, extra=None):
    params = {"waypoints": [[0, 0, 10], [80, 0, 10]], "speed": 5, "loop": False, "start": 0.5}
    params.update(extra or {})
    scn = make_scenario(
        player={
            "prefabName": "prefabDrone1Lidar",
            "lidarFeatures": LIDAR,
            "algorithmScripts": ["DronePIDControlled", behavior],
            "behaviorParams": {behavior: params},
        },
        world={
            "size": [300, 300],
            "origin": [-150, -150],
            "pads": [{"name": "hub", "kind": "hub", "pos": [0, 0, 0]}],
            "buildings": [WALL],
        },
        duration=duration,
    )
    sim = Simulation(scn, record=False)
    sim.run()
    return sim


def test_vfh_goes_round_a_wall_and_the_plain_route_hits_it():
    sim = _run("DroneVFHAvoidance", 45)
    ev = [e["event"] for e in sim.events]
    assert "collision" not in ev and "avoid" in ev and "route_done" in ev
    assert sim.state.pos_w[0] == pytest.approx([80, 0, 10], abs=0.5)
    near = [e for e in sim.events if e["event"] == "task" and e["task"] == "Avoid"]
    assert near  # the task label shows the manoeuvre
    plain = _run("DroneSimpleRoutePlanning", 20, {"photoInterval": 0})
    hits = [e for e in plain.events if e["event"] == "collision"]
    assert hits and hits[0]["other"] == "wall"


def test_original_rule_slides_the_target_right():
    sim = _run("DroneObstacleAvoidance", 14)
    slid = [e for e in sim.events if e["event"] == "avoid"]
    assert slid  # a return within 10 m ahead triggered the rule
    # heading +x: "right" is −y; the wall is 30 m wide, so the target slid past its southern end
    assert sim.state.target[0, 1] < -5.0


def test_avoidance_without_lidar_warns_and_params_are_validated():
    player = {
        "prefabName": "prefabDrone1Camera",
        "algorithmScripts": ["DronePIDControlled", "DroneVFHAvoidance"],
    }
    data = make_scenario(player=player).model_dump(mode="json", exclude_none=True)
    _, warnings = from_dict(data)
    assert any(w.path == "players[0].algorithmScripts[1]" and "needs a LiDAR" in w.message for w in warnings)
    bad = copy.deepcopy(player)
    bad.update(prefabName="prefabDrone1Lidar", lidarFeatures=LIDAR)
    bad["behaviorParams"] = {"DroneVFHAvoidance": {"safetyRadius": -1}}
    with pytest.raises(ScenarioError) as e:
        make_scenario(player=bad)
    assert "behaviorParams.DroneVFHAvoidance.safetyRadius" in str(e.value)


def test_default_routes_are_the_originals():
    from skyemu.behaviors.avoidance import OriginalAvoidanceParams, VFHParams
    from skyemu.behaviors.route import RouteParams

    assert RouteParams().waypoints[0] == (374.1, 245.6, 40.0) and len(RouteParams().waypoints) == 9
    assert OriginalAvoidanceParams().waypoints[-1] == (344.0, 242.5, 60.0)
    assert VFHParams().waypoints == OriginalAvoidanceParams().waypoints
