"""Catalogue of script names a scenario may list, by the player key they belong to.

The original system attached Unity components by name (``dynamicScripts``, ``algorithmScripts``,
``otherInternalScripts``, ``lidarFeatures.scriptName``, ``depthCameraFeatures.scriptName``,
``communicationFeatures.scriptName``). Every name its four scenario files use is known here. A name is
either *implemented* by a skyemu behaviour/stage, or *inert*: accepted and doing nothing (Unity animation and
logging components whose job skyemu does elsewhere). Behaviours registered at run time from Python
(:func:`skyemu.behaviors.register`) add their names through :func:`register_script_name`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel

ScriptKey = Literal[
    "dynamicScripts", "algorithmScripts", "otherInternalScripts", "lidar", "depthCamera", "communication"
]

#: name -> one-line description. Inert names say so.
_CATALOGUE: dict[str, dict[str, str]] = {
    "dynamicScripts": {
        "DroneDynamics": "multirotor rigid-body dynamics (skyemu.dynamics; always on for drones)",
        "CarDynamics": "ground-vehicle dynamics (kinematic bicycle model)",
        "MoveDroneFromKeyboard": "keyboard moves the target (live viewer); inert when headless",
    },
    "algorithmScripts": {
        "DronePIDControlled": "cascaded position/velocity/attitude/rate controller chasing the target",
        "ScriptedTarget": "timed list of take-off / goto / land / wait moves of the target (skyemu)",
        "CircleTarget": "target flies a horizontal circle (skyemu; benchmarks and demos)",
        "DroneRouthPlanning": "mission target motion (logistics)",
        "DroneCurrentState": "mission state machine (logistics)",
        "DroneInternalLogistics": "mission database (logistics)",
        "DroneInternalLogistics2": "mission database, second-scenario variant (logistics)",
        "DroneSimpleRoutePlanning": "looping waypoint route with depth photos",
        "DroneSimpleRoutePlanningAndObstacleAvoidance": "route with LiDAR obstacle avoidance",
        "DroneObstacleAvoidance": "route with LiDAR obstacle avoidance",
        "DronePathPlanning": "drone route of the fourth scenario",
        "CarPIDControlled": "car speed and steering controller",
        "CarPathPlanning": "car road route",
        "CarCurrentState": "car state (inert; a stub in the original)",
        "CarInternalLogistics": "car mission database (inert; a stub in the original)",
    },
    "otherInternalScripts": {
        "Drone1Animation": "propeller animation of the Unity model (inert)",
        "Drone2Animation": "propeller animation of the Unity model (inert)",
        "DroneJoinedToPackage": "package joint (packages attach by a weld constraint in skyemu)",
        "CarAndDronesLogger": "per-vehicle CSV logger (inert; telemetry.parquet replaces it)",
    },
    "lidar": {"LidarSensor": "LiDAR ray-cast sensor"},
    "depthCamera": {"DepthCamera": "ray-cast depth camera"},
    "communication": {
        "DroneCommunication": "status reports / missions over the network",
        "DroneSimpleCommunication": "status reports / missions (second-scenario variant)",
        "VehicleCommunication": "status reports and connectivity reaction (fourth scenario)",
    },
}

#: Names the original's JSON files contain with a typo or OCR variant, mapped to the real name.
ALIASES: dict[str, str] = {"DronelAnimation": "Drone1Animation"}


def known_names(key: ScriptKey) -> list[str]:
    """Sorted script names accepted under ``key``."""
    return sorted(_CATALOGUE[key])


def describe(key: ScriptKey, name: str) -> str | None:
    """The description of ``name`` under ``key`` or ``None`` if unknown."""
    return _CATALOGUE[key].get(ALIASES.get(name, name))


def register_script_name(key: ScriptKey, name: str, description: str = "user behaviour") -> None:
    """Make ``name`` a valid entry under ``key`` (used by the behaviour registry)."""
    _CATALOGUE[key].setdefault(name, description)


def canonical(name: str) -> str:
    """The catalogue spelling of ``name`` (resolves :data:`ALIASES`)."""
    return ALIASES.get(name, name)


#: behaviour name -> pydantic model of its ``behaviorParams`` entry
_PARAMS: dict[str, type[BaseModel]] = {}


def register_params(name: str, model: type[BaseModel]) -> None:
    """Declare the parameter model of behaviour ``name`` (validated under ``behaviorParams.<name>``)."""
    _PARAMS[name] = model


def params_model(name: str) -> type[BaseModel] | None:
    """The parameter model of behaviour ``name``, or ``None`` if it takes no parameters."""
    return _PARAMS.get(canonical(name))
