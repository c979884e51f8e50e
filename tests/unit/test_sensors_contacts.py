"""Collision events from MuJoCo contacts: drone–drone and drone–tree, once per crash (landings: see
test_second.py and test_runs.py)."""

from __future__ import annotations

from tests.conftest import make_scenario

from skyemu.scenario import from_dict
from skyemu.sim import Simulation


def _scn(moves_a, moves_b=None, trees=()):
    pads = [{"name": "a", "kind": "hub", "pos": [0, 0, 0]}, {"name": "b", "kind": "hub", "pos": [40, 0, 0]}]
    players = [
        {"group": "A", "moves": moves_a},
        {"group": "B", "moves": moves_b or [{"do": "wait", "duration": 1}]},
    ]
    scn = make_scenario(
        world={"size": [300, 300], "origin": [-150, -150], "pads": pads, "trees": list(trees)},
        duration=20,
    )
    data = scn.model_dump(mode="json", exclude_none=True)
    base = data["players"][0]
    data["players"] = []
    for p in players:
        q = dict(base, group=p["group"])
        q["algorithmScripts"] = ["DronePIDControlled", "ScriptedTarget"]
        q["behaviorParams"] = {"ScriptedTarget": {"moves": p["moves"]}}
        data["players"].append(q)
    data["spawn"] = [{"group": "A", "pads": ["a"]}, {"group": "B", "pads": ["b"]}]
    return from_dict(data)[0]


def test_head_on_drones_collide_once_each_and_landings_do_not_count():
    a = [{"do": "takeoff", "height": 8}, {"do": "goto", "pos": [40, 0, 8.2], "speed": 6}]
    b = [{"do": "takeoff", "height": 8}, {"do": "goto", "pos": [0, 0, 8.2], "speed": 6}]
    sim = Simulation(_scn(a, b), record=False)
    sim.run(until=12)
    hits = [e for e in sim.events if e["event"] == "collision"]
    dd = [e for e in hits if e["other_kind"] == "drone"]
    assert len(dd) == 1 and {dd[0]["vehicle"], dd[0]["other"]} == {"DRO001A", "DRO002B"}
    assert dd[0]["rel_speed"] > 4.0
    assert sim.state.collisions[0] >= 1 and sim.state.collisions[1] >= 1


def test_pushing_into_a_tree_crown_is_one_collision():
    a = [{"do": "takeoff", "height": 6}, {"do": "goto", "pos": [20, 0, 6], "speed": 5}]
    sim = Simulation(_scn(a, trees=[{"pos": [10, 0], "height": 8, "crownRadius": 2.5}]), record=False)
    sim.run(until=15)
    hits = [e for e in sim.events if e["event"] == "collision"]
    assert len(hits) == 1 and hits[0]["other"] == "tree0_crown" and hits[0]["other_kind"] == "tree"
    assert sim.state.collisions[0] == 1  # the drone keeps pushing into the crown: still one crash
