"""Frame helpers for the compiled kernels (scalars in, scalars out: no allocation on the hot path)."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def quat_to_matrix(
    quat: np.ndarray, i: int
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Rotation matrix (body → world, row-major r00 … r22; columns are the body axes in the world frame) of
    the scalar-first unit quaternion ``quat[i]``."""
    qw, qx, qy, qz = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
    return (
        1 - 2 * (qy * qy + qz * qz),
        2 * (qx * qy - qw * qz),
        2 * (qx * qz + qw * qy),
        2 * (qx * qy + qw * qz),
        1 - 2 * (qx * qx + qz * qz),
        2 * (qy * qz - qw * qx),
        2 * (qx * qz - qw * qy),
        2 * (qy * qz + qw * qx),
        1 - 2 * (qx * qx + qy * qy),
    )
