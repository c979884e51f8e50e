"""skyemu: drones, ground vehicles and a wireless network emulator.

Public facade::

    import skyemu
    scn = skyemu.load("scenarios/first.json")
    sim = skyemu.Simulation(scn, out_dir="runs/demo")
    sim.step(250)                # one second at 250 Hz
    sim.state.pos_w              # (drones, 3) ENU metres, live view of the physics
    summary = sim.run()          # to the scenario's duration; writes the run folder
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from skyemu.scenario import Scenario, ScenarioError, load
from skyemu.sim import Simulation

__all__ = ["Scenario", "ScenarioError", "Simulation", "load", "run"]
__version__ = "0.1.0"


def run(path: str | Path, **kwargs: Any) -> dict[str, Any]:
    """Load the scenario at ``path``, run it to its duration and return the summary."""
    return Simulation(load(path), **kwargs).run()
