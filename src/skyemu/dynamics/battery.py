"""Battery and electrical power, batched over drones (compiled kernel).

Rotor power per rotor k (momentum theory with the induced-velocity solution in forward and axial flight,
plus the blade profile power of Zeng, Xu & Zhang 2019; see :func:`skyemu.model.airframe.rotor_power`):

    v_i = v_h² / √(V_e² + (V_c + v_i)²),  v_h² = T_k / (2ρA)
    P_k = max((1 + k)·T_k·v_i + T_k·V_c, 0) + (δ/8)·ρ·s·A·ω_k³·R³·(1 + 3·V_e²/(ω_k·R)²)

with V_c the air speed through the disc along the body z axis (climb, or the forward tilt of the disc: the
work against gravity and drag) and V_e the edgewise air speed, both from v_b = Rᵀ(v − wind). In climb
(V_c > 0) the induced velocity keeps its level-flight value: ideal momentum theory's induced relief would
offset up to half of the climb work at low climb rates, which performance practice does not credit, so a
climb always costs at least the work against gravity. Electrical
P = Σ_k P_k / η + P_avionics, η calibrated so unladen hover lasts ``approxMaxFlightTime`` (or a physical
drive-train efficiency). Energy capacity E = mAh·V. State of charge SoC = start − used/E. Terminal voltage
V = n_cells·OCV(SoC) − I·R_int with I = P / V_oc (LiPo open-circuit curve below). At SoC ≤ cut-off the
motors are disarmed for good.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.dynamics.frames import quat_to_matrix
from skyemu.model.arrays import (
    B_AVIONICS,
    B_CELLS,
    B_CUTOFF_SOC,
    B_EFFICIENCY,
    B_ENERGY,
    B_K_IND,
    B_PROFILE,
    B_R_INTERNAL,
    B_RHO_AREA2,
    B_ROTOR_R,
    B_START_SOC,
)

#: LiPo cell open-circuit voltage (V) at SoC 0, 0.1, …, 1.0 (typical discharge curve).
OCV_SOC = np.array([3.27, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.97, 4.06, 4.20])


@nb.njit(cache=True, inline="always")
def _induced(vh2: float, vc: float, ve: float, v0: float) -> float:
    """Induced velocity, m/s: Newton on v·√(V_e² + (V_c + v)²) = v_h² from ``v0`` (the previous step's
    solution; ≤ 0: start from the axial-flight solution and iterate to convergence)."""
    if ve <= 1e-3:  # axial flight: closed form
        return -0.5 * vc + math.sqrt(0.25 * vc * vc + vh2)
    its = 1  # the solution moves little between physics steps: one Newton step from the last one
    v = v0
    if v <= 0.0:
        v = -0.5 * vc + math.sqrt(0.25 * vc * vc + vh2)
        its = 6
    for _ in range(its):
        s = math.sqrt(ve * ve + (vc + v) ** 2)
        v = max(v - (v * s - vh2) / max(s + v * (vc + v) / max(s, 1e-9), 1e-9), 1e-6)
    return v


@nb.njit(cache=True)
def battery_step(
    B: np.ndarray,
    dt: float,
    thrust: np.ndarray,
    omega_rotor: np.ndarray,
    quat: np.ndarray,
    vel: np.ndarray,
    wind: np.ndarray,
    armed: np.ndarray,
    v_induced: np.ndarray,
    energy_used: np.ndarray,
    soc: np.ndarray,
    power: np.ndarray,
    voltage: np.ndarray,
    ocv: np.ndarray,
) -> int:
    """Advance every battery by ``dt``; return how many drones crossed the cut-off in this step.

    Args:
        B: (N, N_BATTERY) constants. thrust: (N, MAX_ROTORS) actual rotor thrusts, N.
        omega_rotor: (N, MAX_ROTORS) rotor speeds, rad/s. quat: (N, 4); vel, wind: (N, 3) m/s world.
        armed: (N,) bool, cleared when a battery reaches cut-off.
        v_induced: (N,) induced velocity of the previous step, m/s (warm start; updated in place).
        energy_used: (N,) J; soc: (N,) 0..1; power: (N,) W; voltage: (N,) V (all updated in place).
        ocv: (11,) cell open-circuit voltage table.
    """
    cut = 0
    for i in range(thrust.shape[0]):
        cut += _battery_step_one(
            B,
            dt,
            thrust,
            omega_rotor,
            quat,
            vel,
            wind,
            armed,
            v_induced,
            energy_used,
            soc,
            power,
            voltage,
            ocv,
            i,
        )
    return cut


@nb.njit(cache=True, parallel=True)
def battery_step_par(
    B: np.ndarray,
    dt: float,
    thrust: np.ndarray,
    omega_rotor: np.ndarray,
    quat: np.ndarray,
    vel: np.ndarray,
    wind: np.ndarray,
    armed: np.ndarray,
    v_induced: np.ndarray,
    energy_used: np.ndarray,
    soc: np.ndarray,
    power: np.ndarray,
    voltage: np.ndarray,
    ocv: np.ndarray,
) -> int:
    """:func:`battery_step` with the drones spread over all cores (numba ``prange``; same results)."""
    cut = 0
    for i in nb.prange(thrust.shape[0]):
        cut += _battery_step_one(
            B,
            dt,
            thrust,
            omega_rotor,
            quat,
            vel,
            wind,
            armed,
            v_induced,
            energy_used,
            soc,
            power,
            voltage,
            ocv,
            i,
        )
    return cut


@nb.njit(cache=True, inline="always")
def _battery_step_one(
    B: np.ndarray,
    dt: float,
    thrust: np.ndarray,
    omega_rotor: np.ndarray,
    quat: np.ndarray,
    vel: np.ndarray,
    wind: np.ndarray,
    armed: np.ndarray,
    v_induced: np.ndarray,
    energy_used: np.ndarray,
    soc: np.ndarray,
    power: np.ndarray,
    voltage: np.ndarray,
    ocv: np.ndarray,
    i: int,
) -> int:
    """:func:`battery_step` for drone ``i``."""
    p = 0.0
    if soc[i] > 0.0:
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix(quat, i)
        vwx, vwy, vwz = vel[i, 0] - wind[i, 0], vel[i, 1] - wind[i, 1], vel[i, 2] - wind[i, 2]
        vbx = r00 * vwx + r10 * vwy + r20 * vwz
        vby = r01 * vwx + r11 * vwy + r21 * vwz
        vc = r02 * vwx + r12 * vwy + r22 * vwz
        ve = math.sqrt(vbx * vbx + vby * vby)
        # per-drone induced velocity at the mean rotor thrust (the rotors of one drone share its
        # airspeed; thrust differences between them change the induced power only to second order)
        tsum = 0.0
        nr = 0
        w1 = 0.0
        w3 = 0.0
        for k in range(thrust.shape[1]):
            t = thrust[i, k]
            if t > 0.0:
                tsum += t
                nr += 1
            w = omega_rotor[i, k]
            w1 += w
            w3 += w * w * w
        pm = 0.0
        if nr > 0:
            v = _induced(tsum / nr / B[i, B_RHO_AREA2], min(vc, 0.0), ve, v_induced[i])  # climb: no relief
            v_induced[i] = v
            pm = max((1.0 + B[i, B_K_IND]) * tsum * v + tsum * vc, 0.0)
        rr = B[i, B_ROTOR_R]
        # profile: c0·ω³·(1 + 3·V_e²/(ωR)²) summed over the rotors
        pm += B[i, B_PROFILE] * (w3 + 3.0 * ve * ve / (rr * rr) * w1)
        p = pm / B[i, B_EFFICIENCY] + B[i, B_AVIONICS]
    power[i] = p
    energy_used[i] += p * dt
    s = B[i, B_START_SOC] - energy_used[i] / B[i, B_ENERGY]
    s = max(s, 0.0)
    soc[i] = s
    x = s * 10.0
    j = min(int(x), 9)
    v_oc = B[i, B_CELLS] * (ocv[j] + (ocv[j + 1] - ocv[j]) * (x - j))
    current = p / v_oc
    voltage[i] = v_oc - current * B[i, B_R_INTERNAL]
    if armed[i] and s <= B[i, B_CUTOFF_SOC]:
        armed[i] = False
        return 1
    return 0
