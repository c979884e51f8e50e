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
    a = P[i, ARM_A]
    kappa = P[i, KM] / P[i, KF]
    r = np.empty(4)
    y = np.empty(4)
    for k in range(4):
        r[k] = (SX[k] * tx + SY[k] * ty) / (4.0 * a)
        y[k] = SIGMA[k] * tz / (4.0 * kappa)
    hi, lo = r.max(), r.min()
    if hi - lo > tmax:  # even roll/pitch cannot be met: scale them
        s = tmax / (hi - lo)
        for k in range(4):
            r[k] *= s
        hi *= s
        lo *= s
    c = min(max(thrust / 4.0, -lo), tmax - hi)
    s = 1.0
    for k in range(4):
        base = c + r[k]
        if y[k] > 1e-12:
            s = min(s, (tmax - base) / y[k])
        elif y[k] < -1e-12:
            s = min(s, base / -y[k])
    s = max(s, 0.0)
    for k in range(4):
        out[i, k] = min(max(c + r[k] + s * y[k], 0.0), tmax)
