"""Collision events from MuJoCo contacts: drone–drone, drone–tree and drone–building, once per crash, at the
place of impact (landings: see test_second.py and test_runs.py); parked drones asleep in MuJoCo."""

from __future__ import annotations

import mujoco
from tests.conftest import make_scenario

from skyemu.scenario import from_dict
from skyemu.sim import Simulation


def _scn(moves_a, moves_b=None, trees=(), buildings=()):
    pads = [{"name": "a", "kind": "hub", "pos": [0, 0, 0]}, {"name": "b", "kind": "hub", "pos": [40, 0, 0]}]
    players = [
        {"group": "A", "moves": moves_a},
        {"group": "B", "moves": moves_b or [{"do": "wait", "duration": 1}]},
    ]
    scn = make_scenario(
        world={
            "size": [300, 300],
            "origin": [-150, -150],
            "pads": pads,
            "trees": list(trees),
            "buildings": list(buildings),
        },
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


def test_flying_into_a_building_records_the_collision_at_its_wall():
    """The event's position is the contact point on the wall (x = 12 m) within 0.1 m, at the flight height."""
    a = [{"do": "takeoff", "height": 6}, {"do": "goto", "pos": [30, 0, 6], "speed": 5}]
    wall = {"name": "block", "center": [15, 0], "size": [6, 10, 20]}  # west face at x = 12 m
    sim = Simulation(_scn(a, buildings=[wall]), record=False)
    sim.run(until=12)
    hits = [e for e in sim.events if e["event"] == "collision"]
    assert len(hits) == 1 and hits[0]["other"] == "block" and hits[0]["other_kind"] == "building"
    x, y, z = hits[0]["pos"]
    assert abs(x - 12.0) < 0.1
    assert abs(y) < 1.0 and abs(z - 6.0) < 1.0
    assert sim.state.pos_w[0, 0] < 12.0  # the wall stopped it


def _asleep(sim, i):
    d, b = sim.state.data, sim.model.drone_body0 + i
    return int(d.body_awake[b]) == int(mujoco.mjtSleepState.mjS_ASLEEP)


def test_a_parked_drone_sleeps_in_contact_and_wakes_to_fly_as_if_awake():
    """A drone resting on its pad with stopped rotors sleeps (no MuJoCo contacts, still ``in_contact``, not
    armed, zero wrench); its takeoff wakes it and it flies the same path as with sleeping disabled."""
    a = [{"do": "wait", "duration": 4}, {"do": "takeoff", "height": 5}, {"do": "goto", "pos": [5, 0, 5]}]

    def run(sleep: bool):
        sim = Simulation(_scn(a), record=False)
        if not sleep:
            sim.model.mj.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        sim.run(until=3.0)
        parked = (_asleep(sim, 0), bool(sim.contacts.in_contact[0]), bool(sim.state.armed[0]))
        parked_xfrc = sim.state.xfrc[0].copy()
        sim.run(until=9.0)
        return sim, parked, parked_xfrc

    sim, parked, xfrc = run(True)
    assert parked == (True, True, False)
    assert not xfrc.any()
    assert not _asleep(sim, 0) and sim.state.pos_w[0, 2] > 4.0  # woken by its thrust, flying
    ref, parked_ref, _ = run(False)
    assert parked_ref == (False, True, False)
    assert abs(sim.state.pos_w[0] - ref.state.pos_w[0]).max() < 1e-3  # float noise of the resting contact
