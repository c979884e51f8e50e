"""Missions: the original's checkpoint route and message shape, the generator, the in-process link, rules."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skyemu.behaviors.logistics.link import InProcessLink
from skyemu.behaviors.logistics.missions import (
    MissionGenerator,
    azimuth_deg,
    checkpoints,
    flight_preferences,
    loc_point,
)
from skyemu.scenario import ScenarioError, from_dict
from skyemu.scenario.schema import Logistics

MISSION_KEYS = {
    "missionId",
    "arrivalDateTime",
    "action",
    "missionStatus",
    "deliveryLocation",
    "packageWeight",
    "priority",
    "pickupLocation",
}


def test_checkpoint_route_is_the_originals():
    start, pick, deliv = np.array([0.0, 0, 0]), np.array([100.0, 0, 10]), np.array([100.0, 100, 5])
    cps = checkpoints(start, pick, deliv, 80.0)
    pts = [loc_point(c) for c in cps]
    assert len(pts) == 9
    assert all(p[2] == 80.0 for p in pts)  # every checkpoint at cruise altitude
    np.testing.assert_allclose(pts[1][:2], [50, 0])  # midpoints
    np.testing.assert_allclose(pts[4][:2], [100, 50])
    np.testing.assert_allclose(pts[7][:2], [50, 50])
    np.testing.assert_allclose(pts[2], pts[3])  # cp4 = cp3, cp7 = cp6
    np.testing.assert_allclose(pts[5], pts[6])
    np.testing.assert_allclose(pts[8][:2], start[:2])
    # headings: compass azimuth of each leg (east = 90, north = 0, south-west = 225)
    assert [c["azimuth"] for c in cps] == pytest.approx([90] * 3 + [0] * 3 + [225] * 3)
    assert azimuth_deg(np.zeros(3), np.array([0.0, -1, 0])) == pytest.approx(180)


def test_generator_sequential_and_message_shape():
    cfg = Logistics(packageWeight=(0.1, 5.0))
    tops = {n: np.array([i * 10.0, 0, 0]) for i, n in enumerate(["p2", "p1", "c1", "c2", "c3"])}
    gen = MissionGenerator(cfg, ["p2", "p1"], ["c3", "c1", "c2"], tops, np.random.default_rng(1))
    ms = [gen.new(float(t), set(), set()) for t in range(6)]
    assert [m["pickupPad"] for m in ms] == ["p1", "p2"] * 3  # pads in name order, cycling
    assert [m["deliveryPad"] for m in ms] == ["c1", "c2", "c3"] * 2
    for m in ms:
        assert set(m) >= MISSION_KEYS
        assert m["action"] == "PickAndDelivery" and m["missionStatus"] == "Pending"
        assert 0.1 <= m["packageWeight"] <= 5.0 and m["priority"] in (0, 1, 2)
        json.dumps(m)  # JSON-able
    assert len({m["missionId"] for m in ms}) == 6
    busy = gen.new(7.0, {"p1"}, {"c1", "c2"})  # pads in use are skipped
    assert busy["pickupPad"] == "p2" and busy["deliveryPad"] == "c3"
    fp = flight_preferences(ms[0], np.zeros(3), 19.0, 100.0)
    assert fp["maxVelocity"] == 19.0 and len(fp["initialPath"]) == 9 and fp["avoidZones"]


def test_generator_is_deterministic_and_intervals():
    tops = {"p": np.zeros(3), "c": np.ones(3)}

    def ids(seed):
        g = MissionGenerator(Logistics(), ["p"], ["c"], tops, np.random.default_rng(seed))
        return [g.new(0.0, set(), set())["missionId"] for _ in range(3)]

    assert ids(5) == ids(5) and ids(5) != ids(6)
    g = MissionGenerator(
        Logistics(missionInterval=(2, 4), intervalDistribution="uniform"),
        ["p"],
        ["c"],
        tops,
        np.random.default_rng(0),
    )
    iv = [g.interval() for _ in range(200)]
    assert min(iv) >= 2 and max(iv) <= 4
    g = MissionGenerator(
        Logistics(missionInterval=10, intervalDistribution="exponential"),
        ["p"],
        ["c"],
        tops,
        np.random.default_rng(0),
    )
    assert np.mean([g.interval() for _ in range(2000)]) == pytest.approx(10, rel=0.1)


def test_in_process_link_delivers_copies():
    link = InProcessLink()
    got, status = [], []
    link.on_receive(1, got.append)
    link.on_status(lambda i, s: status.append((i, s)))
    msg = {"missionId": "x", "nested": {"a": 1}}
    link.send(1, msg)
    link.send(2, msg)  # nobody listens: dropped
    link.report(1, {"playerName": "DRO001A"})
    assert got == [msg] and got[0] is not msg
    assert status == [(1, {"playerName": "DRO001A"})]


def _scn(**logistics):
    return {
        "name": "t",
        "players": [
            {
                "algorithmScripts": ["DronePIDControlled", "DroneInternalLogistics"],
                "playerFeatures": {"unladenWeight": 14, "maxThrust": 294},
            }
        ],
        "world": {
            "pads": [
                {"name": "hub", "pos": [0, 0, 0]},
                {"name": "p", "kind": "pickup", "pos": [20, 0, 0]},
                {"name": "c", "kind": "customer", "pos": [0, 20, 0]},
            ]
        },
        "logistics": logistics,
    }


@pytest.mark.parametrize(
    ("section", "path", "text"),
    [
        ({"pickupPads": ["nope"]}, "logistics.pickupPads[0]", "does not exist"),
        ({"missionInterval": 5, "intervalDistribution": "uniform"}, "logistics", "[low, high]"),
        (
            {"missions": [{"pickup": "p", "customer": "c", "viaTruck": "CAR009X"}]},
            "logistics.missions[0].viaTruck",
            "not a car",
        ),
        (
            {"missions": [{"pickup": "p", "customer": "zz"}]},
            "logistics.missions[0].customer",
            "does not exist",
        ),
        ({"policy": "random"}, "logistics.policy", "first-free"),
    ],
)
def test_bad_logistics_sections_are_clear_errors(section, path, text):
    with pytest.raises(ScenarioError) as e:
        from_dict(_scn(**section))
    assert any(p.path == path and text in p.message for p in e.value.problems), e.value.problems


def test_behaviour_params_are_validated():
    data = _scn()
    data["players"][0]["behaviorParams"] = {"DroneInternalLogistics": {"route": "zigzag"}}
    with pytest.raises(ScenarioError) as e:
        from_dict(data)
    assert any("behaviorParams.DroneInternalLogistics.route" in p.path for p in e.value.problems)
