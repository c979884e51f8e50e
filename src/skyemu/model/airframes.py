"""Airframe presets (re-exported from :mod:`skyemu.scenario.airframes`, which the scenario schema uses)."""

from skyemu.scenario.airframes import preset, preset_features, preset_names

__all__ = ["preset", "preset_features", "preset_names"]
