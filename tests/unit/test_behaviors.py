"""Behaviour registry: a user behaviour registered by name validates and drives the target."""

from __future__ import annotations

import numpy as np
import pytest
from tests.conftest import make_scenario

from skyemu.behaviors import Behavior, get, register
from skyemu.scenario import ScenarioError
from skyemu.sim import Simulation


@register("HopTest")
class HopTest(Behavior):
    """Target 5 m up after 1 s."""

    def update(self, t: float, dt: float) -> None:
        if t >= 1.0:
            self.sim.state.target[self.idx, 2] = 5.0
            self.sim.set_tasks(self.idx, "Hop")


def test_registered_behaviour_runs_from_a_scenario():
    scn = make_scenario(player={"algorithmScripts": ["DronePIDControlled", "HopTest"]}, duration=8)
    sim = Simulation(scn, record=False)
    sim.run()
    assert sim.state.pos_w[0, 2] == pytest.approx(5.0, abs=0.3)
    assert sim.state.task_names[sim.state.task[0]] == "Hop"
    assert get("HopTest") is HopTest


def test_unregistered_name_is_a_validation_error():
    with pytest.raises(ScenarioError) as ei:
        make_scenario(player={"algorithmScripts": ["DronePIDControlled", "NotRegisteredHop"]})
    assert "unknown script 'NotRegisteredHop'" in str(ei.value.problems[0])


def test_drone_without_controller_stays_on_its_pad():
    scn = make_scenario(player={"algorithmScripts": []}, duration=3)
    sim = Simulation(scn, record=False)
    sim.state.target[0, 2] = 10
    sim.run()
    assert sim.state.pos_w[0, 2] < 0.3 and not np.any(sim.state.armed)
