"""Shared fixtures: scenario builders for physics tests."""

from __future__ import annotations

import atexit
import copy
import os
import shutil
import tempfile
from pathlib import Path

import pytest

from skyemu.scenario import from_dict

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"

# the compiled-world cache of large fleets (skyemu.model.cache) goes to a folder of this test session only
if "SKYEMU_WORLD_CACHE" not in os.environ:
    _WORLDS = tempfile.mkdtemp(prefix="skyemu-test-worlds-")
    os.environ["SKYEMU_WORLD_CACHE"] = _WORLDS
    atexit.register(shutil.rmtree, _WORLDS, ignore_errors=True)

DRONE = {
    "prefabName": "prefabDrone1CameraLidar",
    "group": "A",
    "type": "Drone",
    "playerFeatures": {
        "unladenWeight": 14,
        "approxMaxFlightTime": 20,
        "maxBatteryCapacity": 3000,
        "batteryVoltage": 11.1,
        "maxAltitude": 80,
        "maxThrust": 294,
        "maxSpeedManufacturer": 30,
        "maximumTiltAngle": 15,
        "propellerMaxRPM": 7000,
    },
    "algorithmScripts": ["DronePIDControlled"],
}


def make_scenario(features: dict | None = None, player: dict | None = None, **top):
    """A one-drone scenario on an open 400 m field (hub pad at the origin area), overrides merged in."""
    p = copy.deepcopy(DRONE)
    p["playerFeatures"].update(features or {})
    p.update(player or {})
    data = {
        "name": "test",
        "duration": 60,
        "players": [p],
        "world": {
            "size": [400, 400],
            "origin": [-200, -200],
            "pads": [{"name": "hub", "kind": "hub", "pos": [0, 0, 0]}],
        },
    }
    data.update(top)
    scn, _ = from_dict(data)
    return scn


@pytest.fixture
def scenario_factory():
    return make_scenario
