"""Behaviours: registry (original script names are registered aliases), target following, scripted
targets, circles, routes with photos, obstacle avoidance, logistics missions and cars, motion primitives.
Behaviours move targets; controllers chase them.

May import scenario, model, sensors and numpy; receives the simulation object at run time (no import of sim
at module level, so sim can import this package).

Layer: may import dynamics, ext, frames, model, net, scenario, sensors.
"""

from skyemu.behaviors import (  # noqa: F401  (registration side effects)
    avoidance,
    circle,
    follow,
    logistics,
    route,
    scripted,
)
from skyemu.behaviors.base import Behavior
from skyemu.behaviors.registry import get, known, register

__all__ = ["Behavior", "get", "known", "register"]
