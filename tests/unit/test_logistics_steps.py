"""The pure mission → steps expansion: the original 15 steps, A* legs, the planned truck ride, the rescue."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from skyemu.behaviors.logistics.missions import flight_preferences, location
from skyemu.behaviors.logistics.steps import SLOW, TOUCHDOWN_BELOW, expand_mission, rescue_steps

HOME = np.array([0.0, 0.0, 0.2])
PICK = np.array([50.0, 0.0, 0.1])
CUST = np.array([50.0, 80.0, 0.1])


def mission(**extra):
    m = {"pickupLocation": location(PICK), "deliveryLocation": location(CUST), **extra}
    m["flightPreferences"] = flight_preferences(m, HOME, 8.0, 30.0)
    return m


def test_the_original_fifteen_steps_with_their_goals_and_speeds():
    steps = expand_mission(mission(), HOME, 0.2)
    assert [s.state for s in steps] == [
        "TakeOff", "MoveToCheckPoint", "MoveToPickupPackage", "Land", "PickUpPackage",
        "TakeOff", "MoveToCheckPoint", "MoveToDelivery", "Land", "DeliverPackage",
        "TakeOff", "MoveToCheckPoint", "ReturnToHub", "Land", "StandBy",
    ]  # fmt: skip
    assert [s.vmax for s in steps[:5]] == [4.0, 8.0, 8.0, 8.0, SLOW]
    np.testing.assert_allclose(steps[4].goal, PICK + np.array([0, 0, 0.2 - TOUCHDOWN_BELOW]))
    np.testing.assert_allclose(steps[9].goal, CUST + np.array([0, 0, 0.2 - TOUCHDOWN_BELOW]))
    np.testing.assert_allclose(steps[-1].goal, HOME - [0, 0, TOUCHDOWN_BELOW])
    assert all(s.goal[2] == pytest.approx(30.0) for s in steps if s.state.startswith("MoveTo"))
    assert [s.watch for s in steps] == [k in (6, 7) for k in range(15)]  # the loaded cruise is watched
    assert [s.action for s in steps if s.action] == ["pickup", "deliver"]


def test_a_planner_replaces_the_checkpoint_midpoints():
    calls = []

    def plan(frm, to):
        calls.append((frm.copy(), to.copy()))
        return [frm, (frm + to) / 2 + [0, 5, 0], (frm + to) / 2 - [0, 5, 0], to]

    steps = expand_mission(mission(), HOME, 0.2, plan)
    assert len(calls) == 3 and len(steps) == 18  # each of the three legs gets two waypoints
    assert [s.state for s in steps[1:4]] == ["MoveToCheckPoint", "MoveToCheckPoint", "MoveToPickupPackage"]


def test_planned_truck_ride_and_rescue_steps():
    steps = expand_mission(mission(viaTruck="TRK001A"), HOME, 0.2, ride_truck=True)
    states = [s.state for s in steps]
    i = states.index("MoveToTruck")
    assert states[i : i + 5] == ["MoveToTruck", "LandOnTruck", "RideTruck", "TakeOff", "MoveToDelivery"]
    assert not any(s.watch for s in steps)
    goals = [s.goal for s in steps[i : i + 4]]
    assert all(g is not h for g, h in itertools.pairwise(goals))  # steps own their goals
    r = rescue_steps(np.array([10.0, 20.0, 1.5]), 25.0, 8.0)
    assert [s.action for s in r] == ["truck", "truck_land", "ride", "truck_takeoff"]
    np.testing.assert_allclose(r[0].goal, [10.0, 20.0, 25.0])
