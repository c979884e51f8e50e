"""Rotor and aerodynamic forces, batched over drones in one compiled kernel.

Per rotor: first-order motor lag on rotor speed ω (time constant ``motorTimeConstant``), speed limited to
[0, ω_max], thrust T = k_f·ω², reaction torque Q = k_m·ω² (sign σ_i).
Body drag: F = −(c_lin + c_quad·|v_r|)·v_r with v_r = v − wind (air-relative velocity).
Optional ground effect (Cheeseman–Bennett) above the z = 0 ground plane. The resulting wrench goes to
MuJoCo's ``xfrc_applied`` (world frame, at the centre of mass); gravity and contacts come from MuJoCo.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.dynamics.frames import quat_to_matrix
from skyemu.model.arrays import (
    ARM_A,
    DRAG_LIN,
    DRAG_QUAD,
    KF,
    KM,
    OMEGA_MAX,
    ROTOR_R,
    SIGMA,
    SX,
    SY,
    TAU_MOTOR,
)

ANGULAR_DAMPING = 0.02  #: N·m per rad/s per kg·m² of inertia scale (rotor/airframe rotational drag)


@nb.njit(cache=True)
def rotor_forces(
    P: np.ndarray,
    dt: float,
    thrust_sp: np.ndarray,
    omega_rotor: np.ndarray,
    pos: np.ndarray,
    quat: np.ndarray,
    vel: np.ndarray,
    omega_b: np.ndarray,
    wind: np.ndarray,
    ground_effect: bool,
    thrust_out: np.ndarray,
    xfrc: np.ndarray,
) -> None:
    """Advance rotor speeds by ``dt`` and write the aerodynamic wrench of every drone.

    Args:
        P: (N, N_AIRFRAME) constants. dt: step, s. thrust_sp: (N, 4) thrust set-points, N.
        omega_rotor: (N, 4) rotor speeds, rad/s (updated in place).
        pos, quat, vel, omega_b: state (m, scalar-first quaternion, m/s world, rad/s body).
        wind: (N, 3) air velocity at each drone, m/s world.
        thrust_out: (N, 4) actual rotor thrusts, N (written; used by the battery model).
        xfrc: (N, 6) MuJoCo ``xfrc_applied`` rows: world force (N) then world torque (N·m) (written).
    """
    n = pos.shape[0]
    for i in range(n):
        kf, km, wmax = P[i, KF], P[i, KM], P[i, OMEGA_MAX]
        alpha = 1.0 - math.exp(-dt / P[i, TAU_MOTOR])
        ge = 1.0
        if ground_effect:
            h = max(pos[i, 2], P[i, ROTOR_R] / 2.0)
            ratio = P[i, ROTOR_R] / (4.0 * h)
            ge = 1.0 / (1.0 - ratio * ratio)
        ft = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        for k in range(4):
            wcmd = min(math.sqrt(max(thrust_sp[i, k], 0.0) / kf), wmax)
            w = omega_rotor[i, k] + alpha * (wcmd - omega_rotor[i, k])
            omega_rotor[i, k] = w
            t = kf * w * w * ge
            thrust_out[i, k] = t
            ft += t
            tx += SX[k] * t
            ty += SY[k] * t
            tz += SIGMA[k] * km * w * w
        a = P[i, ARM_A]
        tx *= a
        ty *= a
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix(quat, i)
        vrx, vry, vrz = vel[i, 0] - wind[i, 0], vel[i, 1] - wind[i, 1], vel[i, 2] - wind[i, 2]
        drag = P[i, DRAG_LIN] + P[i, DRAG_QUAD] * math.sqrt(vrx * vrx + vry * vry + vrz * vrz)
        xfrc[i, 0] = r02 * ft - drag * vrx
        xfrc[i, 1] = r12 * ft - drag * vry
        xfrc[i, 2] = r22 * ft - drag * vrz
        # body torque minus rotational damping, rotated to world
        d = ANGULAR_DAMPING
        bx = tx - d * omega_b[i, 0]
        by = ty - d * omega_b[i, 1]
        bz = tz - d * omega_b[i, 2]
        xfrc[i, 3] = r00 * bx + r01 * by + r02 * bz
        xfrc[i, 4] = r10 * bx + r11 * by + r12 * bz
        xfrc[i, 5] = r20 * bx + r21 * by + r22 * bz
