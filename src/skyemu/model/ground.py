"""Height of the surface under a point (re-exported from :mod:`skyemu.scenario.footprints`, where the
scenario's pad rules can use it too)."""

from skyemu.scenario.footprints import Footprints

__all__ = ["Footprints"]
