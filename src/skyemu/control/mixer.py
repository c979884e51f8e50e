"""Quad-X mixer: collective thrust and body torques -> per-rotor thrusts, with saturation priorities.

Allocation (rotors FL, FR, BL, BR at (±a, ±a)): T = Σ t_i, τx = a·(t_FL − t_FR + t_BL − t_BR),
τy = a·(−t_FL − t_FR + t_BL + t_BR), τz = κ·Σ σ_i t_i (σ = +1 for clockwise rotors FL, BR).
Its inverse is exact because the sign patterns are orthogonal. When rotors saturate, roll/pitch keep
priority over collective thrust, and yaw is scaled down first.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from skyemu.model.arrays import ARM_A, KF, KM, MAX_THRUST, SIGMA, SX, SY


@nb.njit(cache=True)
def mix(P: np.ndarray, i: int, thrust: float, tx: float, ty: float, tz: float, out: np.ndarray) -> None:
    """Write rotor thrusts (N) of drone ``i`` into ``out[i, :4]`` for collective ``thrust`` (N) and body
    torques ``tx, ty, tz`` (N·m)."""
    tmax = P[i, MAX_THRUST] / 4.0
    a4 = 4.0 * P[i, ARM_A]
    k4 = 4.0 * P[i, KM] / P[i, KF]
    # roll/pitch and yaw parts per rotor (scalars: no allocation on the hot path)
    r0 = (SX[0] * tx + SY[0] * ty) / a4
    r1 = (SX[1] * tx + SY[1] * ty) / a4
    r2 = (SX[2] * tx + SY[2] * ty) / a4
    r3 = (SX[3] * tx + SY[3] * ty) / a4
    yaw = tz / k4
    y0, y1, y2, y3 = SIGMA[0] * yaw, SIGMA[1] * yaw, SIGMA[2] * yaw, SIGMA[3] * yaw
    hi = max(r0, r1, r2, r3)
    lo = min(r0, r1, r2, r3)
    if hi - lo > tmax:  # even roll/pitch cannot be met: scale them
        s = tmax / (hi - lo)
        r0, r1, r2, r3 = r0 * s, r1 * s, r2 * s, r3 * s
        hi *= s
        lo *= s
    c = min(max(thrust / 4.0, -lo), tmax - hi)
    s = min(
        _yaw_room(c + r0, y0, tmax),
        _yaw_room(c + r1, y1, tmax),
        _yaw_room(c + r2, y2, tmax),
        _yaw_room(c + r3, y3, tmax),
    )
    s = max(s, 0.0)
    out[i, 0] = min(max(c + r0 + s * y0, 0.0), tmax)
    out[i, 1] = min(max(c + r1 + s * y1, 0.0), tmax)
    out[i, 2] = min(max(c + r2 + s * y2, 0.0), tmax)
    out[i, 3] = min(max(c + r3 + s * y3, 0.0), tmax)


@nb.njit(cache=True, inline="always")
def _yaw_room(base: float, y: float, tmax: float) -> float:
    """Largest share (≤ 1) of yaw part ``y`` that keeps ``base + share·y`` within [0, tmax]."""
    if y > 1e-12:
        return min(1.0, (tmax - base) / y)
    if y < -1e-12:
        return min(1.0, base / -y)
    return 1.0
