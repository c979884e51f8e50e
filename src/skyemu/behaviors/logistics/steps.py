"""Mission → steps: the pure expansion of one mission message into the drone's 15-step ``PickAndDelivery``
plan (plus A* waypoints and the truck ride when asked), with no simulation state.

Steps of a mission (v = ``flightPreferences.maxVelocity``, cp1…cp9 the checkpoints at cruise altitude) are
listed in :mod:`skyemu.behaviors.logistics.drone`; :func:`expand_mission` builds them, :func:`rescue_steps`
the emergency truck landing that replaces the rest of a cruise leg.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from skyemu.behaviors.logistics.missions import loc_point, yaw_from_azimuth

SLOW = 0.3  #: m/s, pick-up / delivery descent
TOUCHDOWN_BELOW = 0.05  #: m the pad goal lies below the resting height (firm contact)
TRUCK_DESCENT = 0.8  #: m/s descent onto the truck

#: plan(frm (3,), to (3,)) -> waypoints from frm to to (m), e.g. a grid A* route
Planner = Callable[[np.ndarray, np.ndarray], list[np.ndarray]]


@dataclass
class Step:
    """One step of a mission."""

    state: str
    goal: np.ndarray
    vmax: float
    yaw: float | None = None
    action: str | None = None  #: pickup | deliver | truck | truck_land | ride | truck_takeoff | None
    watch: bool = False  #: a cruise leg carrying the package: coverage loss triggers the truck landing


def expand_mission(
    m: dict[str, Any], home: np.ndarray, rest_z: float, plan: Planner | None = None, ride_truck: bool = False
) -> list[Step]:
    """The steps of mission message ``m`` for a drone resting at ``home`` (body origin, m) ``rest_z`` m above
    the surface: the original checkpoint route, or with ``plan`` the planner's waypoints on each cruise leg;
    with ``ride_truck`` the planned truck ride after the pick-up (``MoveToTruck``, ``LandOnTruck``,
    ``RideTruck``, ``TakeOff``); otherwise the pick-up → delivery cruise is *watched* (coverage loss there
    triggers the emergency truck landing when the mission names a truck)."""
    fp = m["flightPreferences"]
    v = float(fp["maxVelocity"])
    cps = [loc_point(c) for c in fp["initialPath"]]
    yaws = [yaw_from_azimuth(c["azimuth"]) for c in fp["initialPath"]]
    pick_top = loc_point(m["pickupLocation"])
    deliv_top = loc_point(m["deliveryLocation"])
    pick_rest = pick_top + np.array([0, 0, rest_z - TOUCHDOWN_BELOW])
    deliv_rest = deliv_top + np.array([0, 0, rest_z - TOUCHDOWN_BELOW])
    home = home + np.array([0, 0, -TOUCHDOWN_BELOW])

    def legs(frm: np.ndarray, mid: np.ndarray, to: np.ndarray, yaw: float, last: str) -> list[Step]:
        if plan is not None:
            pts = plan(frm, to)
            inner = pts[1:-1] if len(pts) > 2 else [mid]  # a clear leg keeps the original midpoint
            out = [Step("MoveToCheckPoint", p, v, yaw) for p in inner]
            return [*out, Step(last, to, v, yaw)]
        return [Step("MoveToCheckPoint", mid, v, yaw), Step(last, to, v, yaw)]

    steps = [Step("TakeOff", cps[0], v / 2, yaws[0])]
    steps += legs(cps[0], cps[1], cps[2], yaws[1], "MoveToPickupPackage")
    steps += [
        Step("Land", pick_top + np.array([0, 0, 1.0]), v),
        Step("PickUpPackage", pick_rest, SLOW, action="pickup"),
        Step("TakeOff", cps[3], v / 2, yaws[3]),
    ]
    if ride_truck:
        steps += [
            Step("MoveToTruck", cps[3].copy(), v, None, action="truck"),
            Step("LandOnTruck", cps[3].copy(), TRUCK_DESCENT, None, action="truck_land"),
            Step("RideTruck", cps[3].copy(), 0.0, None, action="ride"),
            Step("TakeOff", cps[3].copy(), v / 2, None, action="truck_takeoff"),
            Step("MoveToDelivery", cps[5].copy(), v, yaws[5]),
        ]
    else:
        cruise = legs(cps[3], cps[4], cps[5], yaws[4], "MoveToDelivery")
        for s in cruise:
            s.watch = True
        steps += cruise
    steps += [
        Step("Land", deliv_top + np.array([0, 0, 1.0]), v),
        Step("DeliverPackage", deliv_rest, SLOW, action="deliver"),
        Step("TakeOff", cps[6], v / 2, yaws[6]),
    ]
    steps += legs(cps[6], cps[7], cps[8], yaws[7], "ReturnToHub")
    steps += [Step("Land", home, v), Step("StandBy", home, 0.0)]
    return steps


def rescue_steps(pad_w: np.ndarray, altitude_m: float, v: float) -> list[Step]:
    """The emergency truck landing: above the truck's roof pad ``pad_w`` (3,) at ``altitude_m``, onto it, the
    ride and a take-off (the delivery and the return follow as planned)."""
    here = np.array([pad_w[0], pad_w[1], altitude_m])
    return [
        Step("MoveToTruck", here, v, None, action="truck"),
        Step("LandOnTruck", here.copy(), TRUCK_DESCENT, None, action="truck_land"),
        Step("RideTruck", here.copy(), 0.0, None, action="ride"),
        Step("TakeOff", here.copy(), v / 2, None, action="truck_takeoff"),
    ]
