"""Rotor and aerodynamic forces, batched over drones in one compiled kernel.

Per rotor k (n = ``P[i, N_ROT]`` rotors, any layout): first-order motor lag on the rotor speed ω_k with
separate time constants for speeding up and slowing down, speed limited to [0, ω_max], thrust
T_k = k_f·ω_k² (times the optional Cheeseman–Bennett ground-effect factor), reaction torque σ_k·k_m·ω_k².

Aerodynamics, in the body frame with the air-relative velocity v_b = Rᵀ(v − wind):

* rotor (H-force / blade-flapping) drag, as RotorPy and the Gazebo multicopter plugin model it:
  F = −Σ_k ω_k · diag(k_d, k_d, k_dz) · v_b (``rotorDrag``, ``rotorDragZ``), applied at the hubs, so a
  rotating body also feels the hub-velocity part: τ = −Σ_k ω_k·r_k × diag(k_d, k_d, k_dz)·(ω_b × r_k)
  (damping that scales with the rotors, not a fixed constant);
* body drag F = −(c_lin + c_quad·|v_b|)·v_b with separate quadratic coefficients in the x-y plane and along z.

The wrench goes to MuJoCo's ``xfrc_applied`` (world frame, at the centre of mass); gravity, contacts and the
gyroscopic term come from MuJoCo.

A *parked* drone (no thrust asked, every rotor slower than :data:`W_PARK`, ground speed below :data:`V_PARK`
and body rate below :data:`W_BODY_PARK`) gets its rotors stopped and an exactly zero wrench: the residual
forces (≈ 1e-5 N of a spinning-down rotor, drag at the 1e-5 m/s contact jitter, the wind's drag that the
pad's friction holds) are far below anything that moves it, and an exact zero lets MuJoCo put the resting
drone to sleep (its contacts then cost nothing; any non-zero wrench — the first thrust — wakes it).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.dynamics.frames import quat_to_matrix
from skyemu.model.arrays import (
    DRAG_LIN,
    DRAG_QUAD,
    DRAG_QUAD_Z,
    KF,
    KM,
    N_ROT,
    OMEGA_MAX,
    ROT_S,
    ROT_X,
    ROT_Y,
    ROTOR_DRAG,
    ROTOR_DRAG_Z,
    ROTOR_R,
    TAU_DOWN,
    TAU_MOTOR,
)

W_PARK = 1.0  #: rad/s, rotors slower than this on a drone asking no thrust are stopped (parked)
V_PARK = 1e-2  #: m/s, ground speed below which a drone with stopped rotors is parked
W_BODY_PARK = 1e-2  #: rad/s, body rate below which a drone with stopped rotors is parked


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
        P: (N, N_AIRFRAME) constants. dt: step, s. thrust_sp: (N, MAX_ROTORS) thrust set-points, N.
        omega_rotor: (N, MAX_ROTORS) rotor speeds, rad/s (updated in place).
        pos, quat, vel, omega_b: state (m, scalar-first quaternion, m/s world, rad/s body).
        wind: (N, 3) air velocity at each drone, m/s world.
        thrust_out: (N, MAX_ROTORS) actual rotor thrusts, N (written; used by the battery model).
        xfrc: (N, 6) MuJoCo ``xfrc_applied`` rows: world force (N) then world torque (N·m) (written).
    """
    for i in range(pos.shape[0]):
        _rotor_forces_one(
            P, dt, thrust_sp, omega_rotor, pos, quat, vel, omega_b, wind, ground_effect, thrust_out, xfrc, i
        )


@nb.njit(cache=True, parallel=True)
def rotor_forces_par(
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
    """:func:`rotor_forces` with the drones spread over all cores (numba ``prange``; same results)."""
    for i in nb.prange(pos.shape[0]):
        _rotor_forces_one(
            P, dt, thrust_sp, omega_rotor, pos, quat, vel, omega_b, wind, ground_effect, thrust_out, xfrc, i
        )


@nb.njit(cache=True, inline="always")
def _rotor_forces_one(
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
    i: int,
) -> None:
    """:func:`rotor_forces` for drone ``i``."""
    kf, km, wmax = P[i, KF], P[i, KM], P[i, OMEGA_MAX]
    a_up = 1.0 - math.exp(-dt / P[i, TAU_MOTOR])
    a_dn = a_up if P[i, TAU_DOWN] == P[i, TAU_MOTOR] else 1.0 - math.exp(-dt / P[i, TAU_DOWN])
    nr = int(P[i, N_ROT])
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix(quat, i)
    ge_on = ground_effect and r22 > 0.0
    rr = P[i, ROTOR_R]
    kd, kdz = P[i, ROTOR_DRAG], P[i, ROTOR_DRAG_Z]
    has_rd = kd > 0.0 or kdz > 0.0
    ox, oy, oz = omega_b[i, 0], omega_b[i, 1], omega_b[i, 2]
    ft = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    wsum = 0.0
    dx = 0.0  # hub-velocity rotor-drag moments (rotational damping from the rotors)
    dy = 0.0
    dz = 0.0
    for k in range(nr):
        wcmd = min(math.sqrt(max(thrust_sp[i, k], 0.0) / kf), wmax)
        w0 = omega_rotor[i, k]
        w = w0 + (a_up if wcmd > w0 else a_dn) * (wcmd - w0)
        omega_rotor[i, k] = w
        x, y, s = P[i, ROT_X + 3 * k], P[i, ROT_Y + 3 * k], P[i, ROT_S + 3 * k]
        ge = 1.0
        if ge_on:
            h = max(pos[i, 2] + r20 * x + r21 * y, rr / 2.0)
            ratio = rr / (4.0 * h)
            ge = 1.0 / (1.0 - ratio * ratio)
        t = kf * w * w * ge
        thrust_out[i, k] = t
        ft += t
        tx += y * t
        ty -= x * t
        tz += s * km * w * w
        if has_rd:
            wsum += w
            dx += w * y * y
            dy += w * x * x
            dz += w * (x * x + y * y)
    for k in range(nr, thrust_out.shape[1]):
        thrust_out[i, k] = 0.0
    # air-relative velocity in the body frame
    vwx, vwy, vwz = vel[i, 0] - wind[i, 0], vel[i, 1] - wind[i, 1], vel[i, 2] - wind[i, 2]
    vbx = r00 * vwx + r10 * vwy + r20 * vwz
    vby = r01 * vwx + r11 * vwy + r21 * vwz
    vbz = r02 * vwx + r12 * vwy + r22 * vwz
    sp = math.sqrt(vbx * vbx + vby * vby + vbz * vbz)
    cxy = P[i, DRAG_LIN] + P[i, DRAG_QUAD] * sp + kd * wsum
    cz = P[i, DRAG_LIN] + P[i, DRAG_QUAD_Z] * sp + kdz * wsum
    fbx = -cxy * vbx
    fby = -cxy * vby
    fbz = ft - cz * vbz
    xfrc[i, 0] = r00 * fbx + r01 * fby + r02 * fbz
    xfrc[i, 1] = r10 * fbx + r11 * fby + r12 * fbz
    xfrc[i, 2] = r20 * fbx + r21 * fby + r22 * fbz
    bx = tx - kdz * dx * ox
    by = ty - kdz * dy * oy
    bz = tz - kd * dz * oz
    xfrc[i, 3] = r00 * bx + r01 * by + r02 * bz
    xfrc[i, 4] = r10 * bx + r11 * by + r12 * bz
    xfrc[i, 5] = r20 * bx + r21 * by + r22 * bz
    if _parked_rotors(thrust_sp, omega_rotor, i, nr) and _at_rest(vel, omega_b, i):
        for k in range(nr):
            omega_rotor[i, k] = 0.0
            thrust_out[i, k] = 0.0
        for c in range(6):
            xfrc[i, c] = 0.0


@nb.njit(cache=True, inline="always")
def _parked_rotors(thrust_sp: np.ndarray, omega_rotor: np.ndarray, i: int, nr: int) -> bool:
    """True when drone ``i`` asks no thrust and every rotor turns slower than :data:`W_PARK`."""
    for k in range(nr):  # noqa: SIM110  (a plain loop compiles to the fastest numba code)
        if thrust_sp[i, k] > 0.0 or omega_rotor[i, k] >= W_PARK:
            return False
    return True


@nb.njit(cache=True, inline="always")
def _at_rest(vel: np.ndarray, omega_b: np.ndarray, i: int) -> bool:
    """True when drone ``i`` moves slower than :data:`V_PARK` and turns slower than :data:`W_BODY_PARK`."""
    v2 = vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2
    w2 = omega_b[i, 0] ** 2 + omega_b[i, 1] ** 2 + omega_b[i, 2] ** 2
    return v2 < V_PARK * V_PARK and w2 < W_BODY_PARK * W_BODY_PARK
