"""The geodetic frame of a run: ENU metres about ``world.geoOrigin`` ↔ WGS84 latitude / longitude / altitude.

The world's ENU frame (x east, y north, z up, metres) is the local tangent plane at the origin; pymap3d does
the WGS84 geodesy (no hand-written ellipsoid maths). Altitudes are metres above mean sea level as MAVLink's
``alt`` fields (the geoid is taken as the ellipsoid: the origin altitude is the ground's MSL altitude).
MAVLink's local frame is NED: :func:`enu_to_ned` / :func:`ned_to_enu` swap axes, :func:`yaw_enu_to_ned`
converts headings (ENU yaw is counter-clockwise from east, NED yaw clockwise from north).

Part of the world model (below the sensors, the behaviours and the interop package, which all use it);
:mod:`skyemu.interop.geodetic` re-exports it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d

from skyemu.scenario.interop import GeoOrigin


@dataclass(frozen=True)
class GeoFrame:
    """WGS84 origin of the ENU frame: ``lat0``, ``lon0`` (deg), ``alt0`` (m MSL)."""

    lat0: float
    lon0: float
    alt0: float

    @classmethod
    def of(cls, origin: GeoOrigin | None) -> GeoFrame:
        """The frame of a scenario's ``world.geoOrigin`` (the documented default when None)."""
        o = origin if origin is not None else GeoOrigin()
        return cls(o.lat, o.lon, o.alt)

    def to_geodetic(self, pos_w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ENU positions ``pos_w`` (N, 3) m → latitude (N,) deg, longitude (N,) deg, altitude (N,) m MSL."""
        p = np.asarray(pos_w, dtype=float).reshape(-1, 3)
        lat, lon, alt = pymap3d.enu2geodetic(p[:, 0], p[:, 1], p[:, 2], self.lat0, self.lon0, self.alt0)
        return np.asarray(lat, float), np.asarray(lon, float), np.asarray(alt, float)

    def to_enu(self, lat: np.ndarray | float, lon: np.ndarray | float, alt: np.ndarray | float) -> np.ndarray:
        """Latitude, longitude (deg) and altitude (m MSL), scalars or (N,) → ENU positions (N, 3) m."""
        e, n, u = pymap3d.geodetic2enu(lat, lon, alt, self.lat0, self.lon0, self.alt0)
        return np.stack([np.atleast_1d(e), np.atleast_1d(n), np.atleast_1d(u)], axis=-1).astype(float)


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """ENU vectors (..., 3) → NED vectors (..., 3) (a new array)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """NED vectors (..., 3) → ENU vectors (..., 3) (a new array); the map is its own inverse."""
    return enu_to_ned(v)


def yaw_enu_to_ned(yaw: np.ndarray | float) -> np.ndarray | float:
    """ENU yaw (rad, CCW from east) → NED yaw / heading (rad, CW from north), wrapped to (-π, π]."""
    return _wrap(np.pi / 2 - np.asarray(yaw)) if np.ndim(yaw) else float(_wrap(np.pi / 2 - yaw))


def yaw_ned_to_enu(yaw: np.ndarray | float) -> np.ndarray | float:
    """NED yaw (rad, CW from north) → ENU yaw (rad, CCW from east), wrapped to (-π, π]."""
    return yaw_enu_to_ned(yaw)


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return np.pi - np.mod(np.pi - np.asarray(a), 2 * np.pi)


def frame_of(scenario: object) -> GeoFrame:
    """The geodetic frame of a scenario (its ``world.geoOrigin``; the default when it has no world)."""
    world = getattr(scenario, "world", None)
    return GeoFrame.of(getattr(world, "geoOrigin", None))
