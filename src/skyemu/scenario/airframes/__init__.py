"""Airframe presets: one JSON file per airframe with its ``playerFeatures`` values and their sources.

``"airframe": "crazyflie2"`` in a drone player fills every ``playerFeatures`` key the entry does not set
from ``crazyflie2.json``. This module only reads data files (it is imported by the scenario schema, so it
lives in the scenario package; :mod:`skyemu.model.airframes` re-exports it).
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

_DIR = Path(__file__).resolve().parent


def preset_names() -> list[str]:
    """Names of the shipped presets (file stems), sorted."""
    return sorted(p.stem for p in _DIR.glob("*.json"))


@cache
def preset(name: str) -> dict[str, Any]:
    """The whole preset record: ``name``, ``title``, ``features``, ``sources``.

    Raises:
        ValueError: unknown name (the message lists the known ones).
    """
    path = _DIR / f"{name}.json"
    if not name.replace("_", "").isalnum() or not path.is_file():
        raise ValueError(f"airframe: unknown preset {name!r}; known: {', '.join(preset_names())}")
    return json.loads(path.read_text())


def preset_features(name: str) -> dict[str, Any]:
    """A copy of preset ``name``'s ``playerFeatures`` values."""
    return dict(preset(name)["features"])
