"""Battery and electrical power, batched over drones (compiled kernel).

Power: P = Σ_i T_i^{3/2}·c_ind / η + P_avionics (momentum theory per rotor, c_ind = 1/√(2ρπR²)), with η
calibrated so unladen hover lasts ``approxMaxFlightTime`` (or a physical efficiency). Energy capacity
E = mAh·V. State of charge SoC = start − used/E. Terminal voltage V = n_cells·OCV(SoC) − I·R_int with
I = P / V_oc (LiPo open-circuit curve below). At SoC ≤ cut-off the motors are disarmed for good.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from skyemu.model.arrays import (
    B_AVIONICS,
    B_CELLS,
    B_CUTOFF_SOC,
    B_EFFICIENCY,
    B_ENERGY,
    B_INDUCED,
    B_R_INTERNAL,
    B_START_SOC,
)

#: LiPo cell open-circuit voltage (V) at SoC 0, 0.1, …, 1.0 (typical discharge curve).
OCV_SOC = np.array([3.27, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.97, 4.06, 4.20])


@nb.njit(cache=True)
def battery_step(
    B: np.ndarray,
    dt: float,
    thrust: np.ndarray,
    armed: np.ndarray,
    energy_used: np.ndarray,
    soc: np.ndarray,
    power: np.ndarray,
    voltage: np.ndarray,
    ocv: np.ndarray,
) -> int:
    """Advance every battery by ``dt``; return how many drones crossed the cut-off in this step.

    Args:
        B: (N, N_BATTERY) constants. thrust: (N, 4) actual rotor thrusts, N.
        armed: (N,) bool, cleared when a battery reaches cut-off.
        energy_used: (N,) J; soc: (N,) 0..1; power: (N,) W; voltage: (N,) V (all updated in place).
        ocv: (11,) cell open-circuit voltage table.
    """
    n = thrust.shape[0]
    cut = 0
    for i in range(n):
        p = 0.0
        if soc[i] > 0.0:
            for k in range(4):
                t = max(thrust[i, k], 0.0)
                p += t * np.sqrt(t)
            p = p * B[i, B_INDUCED] / B[i, B_EFFICIENCY] + B[i, B_AVIONICS]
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
            cut += 1
    return cut
