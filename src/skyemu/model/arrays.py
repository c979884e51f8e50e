"""Per-drone constants packed into one float64 matrix for the compiled (numba) hot-path kernels.

Column indices are module constants; ``P[i, MASS]`` is drone i's unladen mass. One matrix keeps the
kernels' argument lists short (numba's dispatch cost grows with the number of arguments).
"""

from __future__ import annotations

import math

import numpy as np

from skyemu.model.airframe import Airframe, BatteryParams

#: Per-rotor sign patterns for rotors FL, FR, BL, BR (see :mod:`skyemu.model.airframe`):
#: τx = a·Σ SX_i·T_i, τy = a·Σ SY_i·T_i, τz = κ·Σ SIGMA_i·T_i.
SX = (1.0, -1.0, 1.0, -1.0)
SY = (-1.0, -1.0, 1.0, 1.0)
SIGMA = (1.0, -1.0, -1.0, 1.0)

(
    MASS,
    IXX,
    IYY,
    IZZ,
    ARM_A,
    KF,
    KM,
    OMEGA_MAX,
    TAU_MOTOR,
    MAX_THRUST,
    MAX_TILT,
    MAX_SPEED,
    MAX_CLIMB,
    MAX_DESCENT,
    MAX_YAW_RATE,
    CEILING,
    DRAG_QUAD,
    DRAG_LIN,
    ROTOR_R,
    N_AIRFRAME,
) = range(20)

(
    B_ENERGY,
    B_START_SOC,
    B_CUTOFF_SOC,
    B_EFFICIENCY,
    B_AVIONICS,
    B_INDUCED,
    B_CELLS,
    B_R_INTERNAL,
    N_BATTERY,
) = range(9)


def airframe_matrix(afs: list[Airframe]) -> np.ndarray:
    """(N, N_AIRFRAME) matrix of airframe constants (SI units)."""
    out = np.zeros((len(afs), N_AIRFRAME))
    for i, a in enumerate(afs):
        out[i, MASS] = a.mass
        out[i, IXX], out[i, IYY], out[i, IZZ] = a.inertia
        out[i, ARM_A] = a.arm / math.sqrt(2)
        out[i, KF] = a.kf
        out[i, KM] = a.km
        out[i, OMEGA_MAX] = a.omega_max
        out[i, TAU_MOTOR] = a.tau_motor
        out[i, MAX_THRUST] = a.max_thrust
        out[i, MAX_TILT] = a.max_tilt
        out[i, MAX_SPEED] = a.max_speed
        out[i, MAX_CLIMB] = a.max_climb
        out[i, MAX_DESCENT] = a.max_descent
        out[i, MAX_YAW_RATE] = a.max_yaw_rate
        out[i, CEILING] = a.ceiling
        out[i, DRAG_QUAD] = a.drag_quad
        out[i, DRAG_LIN] = a.drag_lin
        out[i, ROTOR_R] = a.rotor_radius
    return out


def battery_matrix(bats: list[BatteryParams]) -> np.ndarray:
    """(N, N_BATTERY) matrix of battery constants."""
    out = np.zeros((len(bats), N_BATTERY))
    for i, b in enumerate(bats):
        out[i, B_ENERGY] = b.energy_j
        out[i, B_START_SOC] = b.start_soc
        out[i, B_CUTOFF_SOC] = b.cutoff_soc
        out[i, B_EFFICIENCY] = b.efficiency
        out[i, B_AVIONICS] = b.avionics_w
        out[i, B_INDUCED] = b.induced_coef
        out[i, B_CELLS] = b.cells
        out[i, B_R_INTERNAL] = b.r_internal
    return out
