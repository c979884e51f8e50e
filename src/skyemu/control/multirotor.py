"""Cascaded multirotor controller (PX4 style), batched over drones in one compiled kernel.

position --P--> velocity set-point (limited: horizontal ``maxSpeedManufacturer``, climb/descent rates,
altitude ceiling) --PI--> acceleration --> thrust vector (tilt limited to ``maximumTiltAngle``, thrust
limited to 90 % of ``maxThrust`` to keep attitude authority) --> desired attitude (with target yaw)
--P (geometric SO(3) error)--> body-rate set-point --P + gyroscopic feed-forward--> body torques -->
mixer (:func:`skyemu.control.mixer.mix`) --> per-rotor thrust set-points, N.

Each drone chases its *target* (the original's target sphere): position ``target_pos`` (m), feed-forward
velocity ``target_vel`` (m/s), heading ``target_yaw`` (rad, ENU, CCW from East).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.control.mixer import mix
from skyemu.dynamics.frames import quat_to_matrix
from skyemu.model.arrays import (
    CEILING,
    DRAG_LIN,
    DRAG_QUAD,
    IXX,
    IYY,
    IZZ,
    MASS,
    MAX_CLIMB,
    MAX_DESCENT,
    MAX_SPEED,
    MAX_THRUST,
    MAX_TILT,
    MAX_YAW_RATE,
)

# Gain vector layout (units: 1/s for P position/velocity, 1/s² for I, rad/s per rad, 1/s for rate).
(
    K_POS_XY,
    K_POS_Z,
    K_VEL_XY,
    K_VEL_Z,
    KI_VEL_XY,
    KI_VEL_Z,
    K_ATT_RP,
    K_ATT_YAW,
    K_RATE_RP,
    K_RATE_YAW,
    MAX_RATE_RP,
) = range(11)
N_GAINS = 11
INTEGRATE_RADIUS = 1.0  #: m; velocity integrators run only within this distance of the target…
BRAKE_FRACTION = 0.6  #: share of the tilt-limited horizontal acceleration planned for braking
INTEGRATE_SPEED = 0.5  #: m/s …and below this speed (station keeping against wind, payload, model error)


def default_gains() -> np.ndarray:
    """Gains tuned for the critically damped response documented in docs/physics.md."""
    g = np.zeros(N_GAINS)
    g[K_POS_XY] = 1.0
    g[K_POS_Z] = 1.2
    g[K_VEL_XY] = 2.2
    g[K_VEL_Z] = 3.5
    g[KI_VEL_XY] = 0.3
    g[KI_VEL_Z] = 1.0
    g[K_ATT_RP] = 5.0
    g[K_ATT_YAW] = 2.0
    g[K_RATE_RP] = 14.0
    g[K_RATE_YAW] = 5.0
    g[MAX_RATE_RP] = 3.5
    return g


@nb.njit(cache=True, fastmath=False)
def cascade(
    P: np.ndarray,
    K: np.ndarray,
    g: float,
    dt: float,
    pos: np.ndarray,
    quat: np.ndarray,
    vel: np.ndarray,
    omega_b: np.ndarray,
    target: np.ndarray,
    payload: np.ndarray,
    armed: np.ndarray,
    vel_int: np.ndarray,
    out_thrust: np.ndarray,
) -> None:
    """Compute per-rotor thrust set-points for every drone.

    Args:
        P: (N, N_AIRFRAME) constants (:mod:`skyemu.model.arrays`). K: (N_GAINS,) gains.
        g: gravity, m/s². dt: control period, s.
        pos: (N, 3) m; quat: (N, 4) body→world, scalar first; vel: (N, 3) m/s world;
        omega_b: (N, 3) rad/s body.
        target: (N, 7) target position (m), feed-forward velocity (m/s), yaw (rad).
        payload: (N,) extra mass carried, kg. armed: (N,) bool; disarmed drones get zero thrust.
        vel_int: (N, 3) velocity-error integrators (updated in place), m/s.
        out_thrust: (N, 4) per-rotor thrust set-points, N (written).
    """
    n = pos.shape[0]
    for i in range(n):
        if not armed[i]:
            for k in range(4):
                out_thrust[i, k] = 0.0
            vel_int[i, 0] = vel_int[i, 1] = vel_int[i, 2] = 0.0
            continue
        m = P[i, MASS] + payload[i]
        # ---- position -> velocity set-point
        tz = min(target[i, 2], P[i, CEILING])
        ex, ey, ez = target[i, 0] - pos[i, 0], target[i, 1] - pos[i, 1], tz - pos[i, 2]
        # horizontal: "square-root" P controller, so the set-point speed can always be braked within the
        # tilt-limited deceleration a_h (no overshoot on long moves); linear near the target
        kp = K[K_POS_XY]
        a_h = BRAKE_FRACTION * g * math.tan(P[i, MAX_TILT])
        d = math.sqrt(ex * ex + ey * ey)
        lin = a_h / (kp * kp)
        vmag = kp * d if d <= lin else math.sqrt(2.0 * a_h * (d - 0.5 * lin))
        scale = vmag / d if d > 1e-9 else 0.0
        vx = scale * ex + target[i, 3]
        vy = scale * ey + target[i, 4]
        vz = K[K_POS_Z] * ez + target[i, 5]
        vmax = P[i, MAX_SPEED]
        vh = math.sqrt(vx * vx + vy * vy)
        if vh > vmax:
            vx *= vmax / vh
            vy *= vmax / vh
        vz = min(max(vz, -P[i, MAX_DESCENT]), P[i, MAX_CLIMB])
        vz = min(vz, K[K_POS_Z] * (P[i, CEILING] - pos[i, 2]))  # never climb through the ceiling
        # ---- velocity -> acceleration (PI, integrator frozen while saturated)
        dvx, dvy, dvz = vx - vel[i, 0], vy - vel[i, 1], vz - vel[i, 2]
        ax = K[K_VEL_XY] * dvx + vel_int[i, 0]
        ay = K[K_VEL_XY] * dvy + vel_int[i, 1]
        az = K[K_VEL_Z] * dvz + vel_int[i, 2]
        # thrust vector in world frame, N (gravity and still-air drag feed-forward)
        sp = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
        dr = P[i, DRAG_LIN] + P[i, DRAG_QUAD] * sp
        fx = m * ax + dr * vel[i, 0]
        fy = m * ay + dr * vel[i, 1]
        fz = m * (az + g) + dr * vel[i, 2]
        tmax = 0.9 * P[i, MAX_THRUST]
        fz_cl = min(max(fz, 0.1 * m * g), tmax)
        fh = math.sqrt(fx * fx + fy * fy)
        fh_max = min(fz_cl * math.tan(P[i, MAX_TILT]), math.sqrt(max(tmax * tmax - fz_cl * fz_cl, 0.0)))
        sat = fz != fz_cl
        if fh > fh_max:
            fx *= fh_max / fh
            fy *= fh_max / fh
            sat = True
        fz = fz_cl
        # conditional integration: only near the target and unsaturated, so manoeuvres do not wind it up
        near = ex * ex + ey * ey + ez * ez < INTEGRATE_RADIUS * INTEGRATE_RADIUS
        if not sat and near and sp < INTEGRATE_SPEED:
            vel_int[i, 0] += K[KI_VEL_XY] * dvx * dt
            vel_int[i, 1] += K[KI_VEL_XY] * dvy * dt
            vel_int[i, 2] += K[KI_VEL_Z] * dvz * dt
        # ---- desired attitude from thrust direction and yaw
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        zdx, zdy, zdz = fx / fn, fy / fn, fz / fn
        cy, sy = math.cos(target[i, 6]), math.sin(target[i, 6])
        # y_d = z_d × x_c, x_c = (cos ψ, sin ψ, 0)
        ydx, ydy, ydz = -zdz * sy, zdz * cy, zdx * sy - zdy * cy
        yn = math.sqrt(ydx * ydx + ydy * ydy + ydz * ydz)
        ydx, ydy, ydz = ydx / yn, ydy / yn, ydz / yn
        xdx, xdy, xdz = ydy * zdz - ydz * zdy, ydz * zdx - ydx * zdz, ydx * zdy - ydy * zdx
        # current rotation matrix (columns = body axes in world)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix(quat, i)
        # M = R_dᵀ R ; e_R = ½ vee(M − Mᵀ)
        m01 = xdx * r01 + xdy * r11 + xdz * r21
        m10 = ydx * r00 + ydy * r10 + ydz * r20
        m02 = xdx * r02 + xdy * r12 + xdz * r22
        m20 = zdx * r00 + zdy * r10 + zdz * r20
        m12 = ydx * r02 + ydy * r12 + ydz * r22
        m21 = zdx * r01 + zdy * r11 + zdz * r21
        erx = 0.5 * (m21 - m12)
        ery = 0.5 * (m02 - m20)
        erz = 0.5 * (m10 - m01)
        # ---- attitude -> body-rate set-point
        wmax = K[MAX_RATE_RP]
        wx = min(max(-K[K_ATT_RP] * erx, -wmax), wmax)
        wy = min(max(-K[K_ATT_RP] * ery, -wmax), wmax)
        wz = min(max(-K[K_ATT_YAW] * erz, -P[i, MAX_YAW_RATE]), P[i, MAX_YAW_RATE])
        # ---- rates -> torques (with gyroscopic compensation ω × Jω)
        ox, oy, oz = omega_b[i, 0], omega_b[i, 1], omega_b[i, 2]
        jx, jy, jz = P[i, IXX], P[i, IYY], P[i, IZZ]
        tx = jx * K[K_RATE_RP] * (wx - ox) + (oy * jz * oz - oz * jy * oy)
        ty = jy * K[K_RATE_RP] * (wy - oy) + (oz * jx * ox - ox * jz * oz)
        tzq = jz * K[K_RATE_YAW] * (wz - oz)
        # collective thrust = projection of the thrust vector on the current body z axis
        tc = max(fx * r02 + fy * r12 + fz * r22, 0.0)
        mix(P, i, tc, tx, ty, tzq, out_thrust)
