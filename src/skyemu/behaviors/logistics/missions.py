"""Missions: the generator (ids, arrival times, pads, weights, priorities), the original's message shape
and its 9-checkpoint route.

Coordinates: a ``Location`` is ``{"latitude": N (m), "longitude": E (m), "altitude": U (m), "azimuth": deg}``
(original §0: latitude = Unity z = North, longitude = Unity x = East; azimuth = compass heading, clockwise
from North, normalised to [0, 360) — the original left it in [−90, 270)).
"""

from __future__ import annotations

import math
import uuid
from typing import Any

import numpy as np

from skyemu.net.apps.messages import CLOCK_EPOCH, clock, drone_info, location  # noqa: F401 (re-exported)
from skyemu.scenario.schema import Logistics


def azimuth_deg(frm: np.ndarray, to: np.ndarray) -> float:
    """Compass heading (deg, clockwise from North, [0, 360)) of the horizontal travel ``frm`` → ``to``."""
    dx, dy = float(to[0] - frm[0]), float(to[1] - frm[1])
    if abs(dx) < 1e-9 and abs(dy) < 1e-9:
        return 0.0
    return (90.0 - math.degrees(math.atan2(dy, dx))) % 360.0


def yaw_from_azimuth(az_deg: float) -> float:
    """ENU yaw (rad, CCW from East) of a compass heading."""
    return math.radians(90.0 - az_deg)


def loc_point(loc: dict[str, float]) -> np.ndarray:
    """ENU point of a ``Location``."""
    return np.array([loc["longitude"], loc["latitude"], loc["altitude"]], dtype=float)


def checkpoints(start: np.ndarray, pickup: np.ndarray, delivery: np.ndarray, alt: float) -> list[dict]:
    """The original's 9 checkpoints at cruise altitude ``alt`` with headings per leg (§6.1 item 3)."""

    def at(p: np.ndarray) -> np.ndarray:
        return np.array([p[0], p[1], alt])

    mid = lambda a, b: 0.5 * (a + b)  # noqa: E731
    cps = [
        at(start),
        at(mid(start, pickup)),
        at(pickup),
        at(pickup),
        at(mid(pickup, delivery)),
        at(delivery),
        at(delivery),
        at(mid(delivery, start)),
        at(start),
    ]
    legs = [(start, pickup)] * 3 + [(pickup, delivery)] * 3 + [(delivery, start)] * 3
    return [location(p, azimuth_deg(a, b)) for p, (a, b) in zip(cps, legs, strict=True)]


class MissionGenerator:
    """Creates missions as the original ``MissionGenerator`` (plus a seeded random stream).

    Args:
        cfg: the ``logistics`` section. pickups, customers: pad names (sorted by name, as the original).
        pad_top: name -> (3,) top centre of each pad. rng: a seeded generator.
    """

    def __init__(
        self,
        cfg: Logistics,
        pickups: list[str],
        customers: list[str],
        pad_top: dict[str, np.ndarray],
        rng: np.random.Generator,
    ) -> None:
        self.cfg = cfg
        self.pickups = sorted(pickups)
        self.customers = sorted(customers)
        self.pad_top = pad_top
        self.rng = rng
        self.n = 0
        self._next_pick = 0
        self._next_cust = 0

    def interval(self) -> float:
        """Seconds until the next mission (fixed, uniform [low, high] or exponential with that mean)."""
        iv = self.cfg.missionInterval
        if self.cfg.intervalDistribution == "uniform":
            assert isinstance(iv, tuple)
            return float(self.rng.uniform(iv[0], iv[1]))
        assert not isinstance(iv, tuple)
        if self.cfg.intervalDistribution == "exponential":
            return float(self.rng.exponential(iv)) if iv > 0 else 0.0
        return float(iv)

    def _choose(self, names: list[str], busy: set[str], which: str) -> str:
        free = [n for n in names if n not in busy] or names
        if self.cfg.randomPickupAndDelivery:
            return free[int(self.rng.integers(len(free)))]
        # sequential: the next pad in name order that is not in use (cycling)
        start = self._next_pick if which == "pickup" else self._next_cust
        for k in range(len(names)):
            name = names[(start + k) % len(names)]
            if name in free:
                nxt = (names.index(name) + 1) % len(names)
                if which == "pickup":
                    self._next_pick = nxt
                else:
                    self._next_cust = nxt
                return name
        return free[0]

    def new(self, t: float, busy_pickups: set[str], busy_customers: set[str]) -> dict[str, Any]:
        """A new ``Pending`` mission arriving at simulation time ``t``."""
        lo, hi = self.cfg.packageWeight
        pickup = self._choose(self.pickups, busy_pickups, "pickup")
        customer = self._choose(self.customers, busy_customers, "customer")
        weight = round(float(self.rng.uniform(lo, hi)), 2)
        prio = int(self.cfg.priorities[int(self.rng.integers(len(self.cfg.priorities)))])
        return self.make(t, pickup, customer, weight, prio)

    def make(self, t: float, pickup: str, customer: str, weight: float, priority: int) -> dict[str, Any]:
        """A mission message from explicit values (also used for the scenario's fixed missions)."""
        self.n += 1
        mid = str(uuid.UUID(int=int(self.rng.integers(0, 2**63)) << 64 | self.n, version=4))
        return {
            "missionId": mid,
            "arrivalDateTime": clock(t),
            "action": "PickAndDelivery",
            "missionStatus": "Pending",
            "deliveryLocation": location(self.pad_top[customer]),
            "packageWeight": weight,
            "priority": priority,
            "pickupLocation": location(self.pad_top[pickup]),
            # skyemu additions (the original identified pads by position only)
            "pickupPad": pickup,
            "deliveryPad": customer,
            "arrivalTime": round(t, 3),
        }


def flight_preferences(
    mission: dict[str, Any], start: np.ndarray, max_velocity: float, max_altitude: float
) -> dict[str, Any]:
    """The ``flightPreferences`` the centre adds when it assigns ``mission`` to a drone standing at
    ``start``: speed, cruise altitude, the 9 checkpoints, no avoid zones."""
    pick = loc_point(mission["pickupLocation"])
    deliv = loc_point(mission["deliveryLocation"])
    return {
        "maxVelocity": max_velocity,
        "maxAltitude": max_altitude,
        "initialPath": checkpoints(start, pick, deliv, max_altitude),
        "avoidZones": [{"latitude": 0, "longitude": 0, "radius": 0}],
    }
