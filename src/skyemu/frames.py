"""Frame helpers: yaw and Euler angles of scalar-first (w, x, y, z) quaternions, ENU world frame.

The one place these formulas live (behaviours, logs, status messages and the viewer use them). A leaf module:
imports NumPy and the standard library only, so every package may use it.
"""

from __future__ import annotations

import math

import numpy as np


def yaw_of(quat: np.ndarray) -> np.ndarray | float:
    """Yaw (rad, ENU: counter-clockwise from east) of quaternions ``quat`` (..., 4); a float for one (4,)."""
    q = np.asarray(quat, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return float(yaw) if q.ndim == 1 else yaw


def euler_deg(quat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw (ZYX, degrees) of quaternions ``quat`` (N, 4): three (N,) arrays."""
    q = np.asarray(quat, dtype=np.float64).reshape(-1, 4)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(roll), np.degrees(pitch), np.degrees(yaw)


def quat_from_euler(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 4) scalar-first quaternions of ZYX Euler angles roll, pitch, yaw (rad, (N,) each); the inverse
    of :func:`euler_deg` (in radians)."""
    r, p, y = (np.asarray(a, dtype=np.float64).reshape(-1) / 2 for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=1,
    )


def compass_deg(yaw_rad: float) -> float:
    """Compass heading (deg, clockwise from north, [0, 360)) of an ENU yaw (rad), the original's azimuth."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0
