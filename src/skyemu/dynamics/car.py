"""Ground vehicles: kinematic bicycle model and battery, batched over cars (compiled kernel).

State per car: position of the base centre (ENU m), heading ψ (rad, CCW from East), speed v (m/s, ≥ −2),
front-wheel steering angle δ (rad). Per step dt, with commands a* (m/s²) and δ* (rad):

    δ ← δ + clamp(δ* − δ, ±steer_rate·dt), |δ| ≤ max_steer
    v ← clamp(v + clamp(a*, −brake, accel)·dt, −2, v_max)     (accel: motorForce, brake: brakeForce)
    ψ ← ψ + v·tan(δ)/L·dt;  x ← x + v·cos ψ·dt;  y ← y + v·sin ψ·dt

Battery, by the drones' interface (capacity = mAh·V, state of charge, cut-off): electrical power
P = P_aux + (m·a⁺ + c_rr·m·g)·v⁺ / η, with η calibrated so that cruising at the reference speed
(``maxSpeedAllowed``, else 10 m/s) lasts ``approxMaxDrivingTime`` and P_aux is 20 % of that budget. At cut-off
the car stops for good.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.scenario.schema import Battery, CarFeatures

WHEEL_RADIUS = 0.6  #: m, the original truck's wheel colliders
C_RR = 0.015  #: rolling-resistance coefficient
MU_TYRE = 0.8  #: tyre friction: caps acceleration and braking at MU·g
STEER_RATE = math.radians(60.0)  #: rad/s, steering actuator
REVERSE_SPEED = 2.0  #: m/s, the largest reverse speed
AUX_SHARE = 0.2  #: share of the cruise power budget spent on auxiliaries
DEFAULT_MAX_SPEED = 30.0  #: m/s when ``maxSpeedAllowed`` is not given
REF_SPEED = 10.0  #: m/s cruise speed of the battery calibration without ``maxSpeedAllowed``

(
    C_WHEELBASE,
    C_MAX_SPEED,
    C_ACCEL,
    C_BRAKE,
    C_MAX_STEER,
    C_STEER_RATE,
    C_MASS,
    C_ENERGY,
    C_START_SOC,
    C_CUTOFF_SOC,
    C_AUX_W,
    C_INV_ETA,
    C_GRAVITY,
    N_CAR,
) = range(14)


def car_matrix(features: list[CarFeatures], battery: Battery, g: float) -> np.ndarray:
    """(C, N_CAR) constants of every car (SI units) from their ``playerFeatures``."""
    out = np.zeros((len(features), N_CAR))
    for k, f in enumerate(features):
        v_max = f.maxSpeedAllowed if f.maxSpeedAllowed is not None else DEFAULT_MAX_SPEED
        energy = f.maxBatteryCapacity / 1000.0 * f.batteryVoltage * 3600.0
        p_budget = energy / (f.approxMaxDrivingTime * 60.0)
        v_ref = f.maxSpeedAllowed if f.maxSpeedAllowed is not None else REF_SPEED
        traction = C_RR * f.weight * g * v_ref  # W at the wheels cruising at v_ref
        out[k, C_WHEELBASE] = f.wheelBase
        out[k, C_MAX_SPEED] = v_max
        out[k, C_ACCEL] = min(2 * f.motorForce / WHEEL_RADIUS / f.weight, MU_TYRE * g)
        out[k, C_BRAKE] = min(4 * f.brakeForce / WHEEL_RADIUS / f.weight, MU_TYRE * g)
        out[k, C_MAX_STEER] = math.radians(f.maxSteerAngle)
        out[k, C_STEER_RATE] = STEER_RATE
        out[k, C_MASS] = f.weight
        out[k, C_ENERGY] = energy
        out[k, C_START_SOC] = f.batteryStartPercentage / 100.0
        out[k, C_CUTOFF_SOC] = battery.cutoffPercent / 100.0
        out[k, C_AUX_W] = AUX_SHARE * p_budget
        out[k, C_INV_ETA] = (1 - AUX_SHARE) * p_budget / traction
        out[k, C_GRAVITY] = g
    return out


@nb.njit(cache=True)
def car_step(
    C: np.ndarray,
    dt: float,
    accel_cmd: np.ndarray,
    steer_cmd: np.ndarray,
    pos: np.ndarray,
    quat: np.ndarray,
    yaw: np.ndarray,
    speed: np.ndarray,
    steer: np.ndarray,
    vel: np.ndarray,
    energy_used: np.ndarray,
    soc: np.ndarray,
    power: np.ndarray,
) -> int:
    """Advance every car by ``dt``; return how many crossed the battery cut-off in this step.

    Args:
        C: (C, N_CAR) constants. accel_cmd, steer_cmd: (C,) m/s², rad.
        pos: (C, 3) m and quat: (C, 4) — the cars' mocap pose (written). yaw, speed, steer: (C,) rad, m/s,
            rad. vel: (C, 3) m/s (written). energy_used (J), soc (0..1), power (W): (C,) battery.
    """
    cut = 0
    for k in range(pos.shape[0]):
        alive = soc[k] > C[k, C_CUTOFF_SOC]
        a = accel_cmd[k] if alive else -C[k, C_BRAKE]
        a = min(max(a, -C[k, C_BRAKE]), C[k, C_ACCEL])
        v0 = speed[k]
        if alive:
            v = min(max(v0 + a * dt, -REVERSE_SPEED), C[k, C_MAX_SPEED])
        else:  # braking to a stop
            v = max(v0 - C[k, C_BRAKE] * dt, 0.0) if v0 > 0 else min(v0 + C[k, C_BRAKE] * dt, 0.0)
        ds = steer_cmd[k] - steer[k]
        lim = C[k, C_STEER_RATE] * dt
        ds = min(max(ds, -lim), lim)
        d = min(max(steer[k] + ds, -C[k, C_MAX_STEER]), C[k, C_MAX_STEER])
        steer[k] = d
        vm = 0.5 * (v0 + v)
        dpsi = vm * math.tan(d) / C[k, C_WHEELBASE] * dt
        pm = yaw[k] + 0.5 * dpsi
        psi = (yaw[k] + dpsi + math.pi) % (2 * math.pi) - math.pi
        cx, cy = math.cos(pm), math.sin(pm)
        pos[k, 0] += vm * cx * dt
        pos[k, 1] += vm * cy * dt
        yaw[k] = psi
        speed[k] = v
        vel[k, 0] = v * math.cos(psi)
        vel[k, 1] = v * math.sin(psi)
        vel[k, 2] = 0.0
        quat[k, 0] = math.cos(psi / 2)
        quat[k, 1] = 0.0
        quat[k, 2] = 0.0
        quat[k, 3] = math.sin(psi / 2)
        # battery
        m = C[k, C_MASS]
        acc = (v - v0) / dt
        wheel = (m * max(acc, 0.0) + C_RR * m * C[k, C_GRAVITY]) * abs(v)
        p = C[k, C_AUX_W] + wheel * C[k, C_INV_ETA] if soc[k] > 0.0 else 0.0
        power[k] = p
        energy_used[k] += p * dt
        s = max(C[k, C_START_SOC] - energy_used[k] / C[k, C_ENERGY], 0.0)
        if alive and s <= C[k, C_CUTOFF_SOC]:
            cut += 1
        soc[k] = s
    return cut
