"""The original system's message shapes: the simulated wall clock, ``Location`` and ``DroneInfo``.

Coordinates: a ``Location`` is ``{"latitude": N (m), "longitude": E (m), "altitude": U (m), "azimuth": deg}``
(original §0: latitude = Unity z = North, longitude = Unity x = East; azimuth = compass heading, clockwise
from North, in [0, 360)). One builder of the drone status message (:func:`drone_info`) serves the drones'
event reports and the periodic network reports.
"""

from __future__ import annotations

import datetime as dt_
from typing import Any

import numpy as np

from skyemu.frames import compass_deg

#: simulated wall clock of ``arrivalDateTime`` / ``currentTime`` at t = 0
CLOCK_EPOCH = dt_.datetime(2025, 7, 24, 10, 0, 0)


def clock(t: float, fmt: str = "%Y-%m-%d_%H-%M-%S") -> str:
    """The simulated wall-clock time ``t`` s after the start, formatted as the original."""
    return (CLOCK_EPOCH + dt_.timedelta(seconds=t)).strftime(fmt)


def location(p: np.ndarray | tuple[float, float, float], az: float = 0.0) -> dict[str, float]:
    """A ``Location`` dict of ENU point ``p``."""
    return {
        "latitude": round(float(p[1]), 4),
        "longitude": round(float(p[0]), 4),
        "altitude": round(float(p[2]), 4),
        "azimuth": round(az, 4),
    }


def drone_info(
    name: str,
    t: float,
    pos_w: np.ndarray,
    yaw_rad: float,
    battery_pct: float | None,
    state: str,
    mission_id: str | None = None,
    mission_status: str | None = None,
) -> dict[str, Any]:
    """The original's ``DroneInfo`` status message (the one builder: drones' event reports and the periodic
    network reports use it).

    ``currentTime`` is the simulated wall clock (:func:`clock`, ``HH:MM:SS``), ``t`` the simulation time
    (s); ``positionOrientation`` a ``Location`` of ENU point ``pos_w`` (m) with the compass heading of the
    ENU yaw ``yaw_rad``; ``batteryLevel`` in % (None for vehicles without a modelled battery).
    """
    return {
        "playerName": name,
        "currentTime": clock(t, "%H:%M:%S"),
        "t": round(float(t), 3),
        "positionOrientation": location(pos_w, compass_deg(yaw_rad)),
        "batteryLevel": None if battery_pct is None else round(float(battery_pct), 2),
        "currentState": state,
        "missionId": mission_id,
        "missionStatus": mission_status,
    }
