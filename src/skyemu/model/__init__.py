"""Compile: Scenario -> WorldModel (MjSpec build, airframe and battery parameters).

Imports scenario, mujoco and numpy only; never dynamics, control, sim, viewer or cli.

Layer: may import scenario, frames.
"""

from skyemu.model import energy_check  # noqa: F401  (registers the endurance warnings with the scenario)
from skyemu.model.airframe import Airframe, BatteryParams, airframe, battery_params, energy_report
from skyemu.model.world import GeomKind, PadInfo, WorldModel, compile_world

__all__ = [
    "Airframe",
    "BatteryParams",
    "GeomKind",
    "PadInfo",
    "WorldModel",
    "airframe",
    "battery_params",
    "compile_world",
    "energy_report",
]
