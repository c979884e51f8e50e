"""Describe: the scenario file format (typed schema, original-format loader, procedural city, errors).

Imports pydantic, numpy, the standard library and the pure-data ``network`` section model
(:mod:`skyemu.net.config`, which imports only the channel library); never sim, viewer or cli.

Layer: may import net.
"""

from skyemu.scenario.errors import Problem, ScenarioError
from skyemu.scenario.fleet import VehicleSpec, fleet
from skyemu.scenario.loader import from_dict, load, load_with_warnings
from skyemu.scenario.schema import CarPlayer, DronePlayer, Scenario

__all__ = [
    "CarPlayer",
    "DronePlayer",
    "Problem",
    "Scenario",
    "ScenarioError",
    "VehicleSpec",
    "fleet",
    "from_dict",
    "load",
    "load_with_warnings",
]
