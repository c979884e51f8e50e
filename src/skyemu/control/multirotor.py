"""Cascaded multirotor controller (PX4 style), batched over drones in one compiled kernel.

position --P (square-root law near the braking limit)--> velocity set-point (+ target velocity; limited:
horizontal ``maxSpeedManufacturer``, climb/descent rates, altitude ceiling, descent slowed to what the thrust
margin can brake) --PID (anti-windup always active)--> acceleration (+ target acceleration) --> thrust vector
(gravity and drag feed-forward; tilt limited to ``maximumTiltAngle``, thrust to 90 % of ``maxThrust``,
vertical
first) --> desired attitude (with target yaw) --P (geometric SO(3) error) + angular-rate feed-forward-->
body-rate set-point --PID (D on the measured rate, I with anti-windup) + gyroscopic term--> body torques -->
mixer (:func:`skyemu.control.mixer.mix`) --> per-rotor thrust set-points, N.

Gains are derived per drone from its airframe at every step (a few flops) by the rule of
:func:`gains_for` (docs/physics.md "gain rule"): the rate loop's bandwidth is limited by the motor time
constant, the control period and the torque authority; the outer loops are fixed fractions of the inner ones.

Each drone chases its *target* (the original's target sphere): row ``target[i]`` = position (m), feed-forward
velocity (m/s), heading (rad, ENU, CCW from East), feed-forward acceleration (m/s², columns 7–9).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.control.mixer import SAT_RP, SAT_THRUST, SAT_YAW, mix
from skyemu.dynamics.frames import quat_to_matrix
from skyemu.model.arrays import (
    CEILING,
    DRAG_LIN,
    DRAG_QUAD,
    DRAG_QUAD_Z,
    IXX,
    IYY,
    IZZ,
    KF,
    MASS,
    MAX_CLIMB,
    MAX_DESCENT,
    MAX_SPEED,
    MAX_THRUST,
    MAX_TILT,
    MAX_YAW_RATE,
    N_ROT,
    ROTOR_DRAG,
    ROTOR_DRAG_Z,
    TAU_DOWN,
    TAU_MOTOR,
    TAU_X_MAX,
    TAU_Y_MAX,
    TAU_Z_MAX,
)

# Gain-rule constants (dimensionless unless stated), see gains_for.
(
    RATE_BW_TAU,  # rate-loop bandwidth ≤ this / τ_motor
    RATE_BW_DT,  # ... ≤ this / control period
    RATE_BW_MAX,  # ... ≤ this, rad/s
    RATE_AUTH,  # ... ≤ this · α_max / max rate (torque authority)
    ATT_RATIO,  # attitude P = this · rate bandwidth
    VEL_RATIO,  # horizontal velocity P = this · attitude P
    POS_RATIO,  # position P = this · velocity P
    VELZ_TAU,  # vertical velocity P ≤ this / τ_motor
    VELZ_MAX,  # ... ≤ this, 1/s
    KI_RATIO,  # velocity I = this · P²
    MAX_RATE_RP,  # roll/pitch rate limit, rad/s
    BRAKE_FRACTION,  # share of the tilt- / thrust-limited acceleration planned for braking
    YAW_RATIO,  # yaw rate bandwidth = this · roll/pitch rate bandwidth
    # fixed gains of the previous controller, kept for the learning environments' low-level action modes
    # (skyemu.envs: ctbr / attitude commands, velocity mode); the cascade itself does not use them
    K_POS_XY,  # 1/s
    K_POS_Z,  # 1/s
    K_ATT_RP,  # rad/s per rad
    K_RATE_RP,  # 1/s
    K_RATE_YAW,  # 1/s
) = range(18)
N_GAINS = 18
N_GAIN_VALUES = 18  #: gains_for's 17 values + tan(tilt), cached in the memory row when a drone arms
(M_VI, M_RI, M_WPREV, M_YAWPREV, M_ZFF, M_INIT, M_GAINS) = (0, 3, 6, 9, 10, 13, 14)
N_MEM = M_GAINS + N_GAIN_VALUES
FF_RADIUS = 10.0  #: m; the target's velocity/acceleration feed-forward halves at about this distance
THRUST_HEADROOM = 0.9  #: share of maxThrust the position loops may use (the rest keeps attitude authority)


def default_gains() -> np.ndarray:
    """The gain-rule constants documented in docs/physics.md."""
    g = np.zeros(N_GAINS)
    g[RATE_BW_TAU] = 2.0
    g[RATE_BW_DT] = 0.2
    g[RATE_BW_MAX] = 60.0
    g[RATE_AUTH] = 2.0
    g[ATT_RATIO] = 0.25
    g[VEL_RATIO] = 0.4
    g[POS_RATIO] = 0.4
    g[VELZ_TAU] = 0.35
    g[VELZ_MAX] = 5.0
    g[KI_RATIO] = 0.1
    g[MAX_RATE_RP] = 3.5
    g[BRAKE_FRACTION] = 0.5
    g[YAW_RATIO] = 0.5
    g[K_POS_XY], g[K_POS_Z], g[K_ATT_RP], g[K_RATE_RP], g[K_RATE_YAW] = 1.0, 1.2, 5.0, 14.0, 5.0
    return g


@nb.njit(cache=True, inline="always")
def _rate_pd(bw: float, tau: float) -> tuple[float, float]:
    """(P, D) of a rate loop J·ω̇ = u/(τs + 1), u = J·(P·e − D·ω̇): both poles at −bw when τ·bw ≥ ½
    (D = 2τ·bw − 1, P = τ·bw²), else D = 0 and P = bw·(1 − τ·bw) puts the slow pole at −bw."""
    x = tau * bw
    if x <= 0.5:
        return bw * (1.0 - x), 0.0
    return tau * bw * bw, 2.0 * x - 1.0


@nb.njit(cache=True)
def gains_for(P: np.ndarray, i: int, K: np.ndarray, dt: float) -> tuple:
    """Gains of drone ``i`` for control period ``dt`` (s).

    Returns (kp_rate_rp, kd_rate_rp, ki_rate_rp, kp_rate_y, kd_rate_y, ki_rate_y, k_att, k_att_yaw,
    k_vel, ki_vel, k_pos, k_vel_z, ki_vel_z, k_pos_z, max_rate_rp, α_rp, α_yaw); rate gains multiply the
    inertia; α are the roll/pitch and yaw angular-acceleration authorities about hover, rad/s².
    """
    tau = 0.5 * (P[i, TAU_MOTOR] + P[i, TAU_DOWN])
    alpha = min(P[i, TAU_X_MAX] / P[i, IXX], P[i, TAU_Y_MAX] / P[i, IYY])  # rad/s², roll/pitch authority
    wmax = min(K[MAX_RATE_RP], math.sqrt(max(alpha, 1e-9)))
    bw = min(K[RATE_BW_TAU] / tau, K[RATE_BW_DT] / dt, K[RATE_BW_MAX], K[RATE_AUTH] * alpha / wmax)
    kp, kd = _rate_pd(bw, tau)
    bwy = K[YAW_RATIO] * bw  # yaw saturation only scales yaw down (mixer): no authority cap
    kpy, kdy = _rate_pd(bwy, tau)
    k_att = K[ATT_RATIO] * bw
    k_att_y = min(K[ATT_RATIO] * bwy, 2.5)
    k_vel = K[VEL_RATIO] * k_att
    k_pos = K[POS_RATIO] * k_vel
    k_vz = min(K[VELZ_TAU] / tau, K[VELZ_MAX], 0.5 * k_att + k_vel)
    alpha_z = P[i, TAU_Z_MAX] / P[i, IZZ]
    return (
        kp,
        kd,
        0.1 * kp * bw,
        kpy,
        kdy,
        0.1 * kpy * bwy,
        k_att,
        k_att_y,
        k_vel,
        K[KI_RATIO] * k_vel * k_vel,
        k_pos,
        k_vz,
        K[KI_RATIO] * k_vz * k_vz,
        K[POS_RATIO] * k_vz,
        wmax,
        alpha,
        alpha_z,
    )


@nb.njit(cache=True, inline="always")
def _sqrt_law(d: float, kp: float, a: float) -> float:
    """Speed toward a goal ``d`` m away: kp·d near it, √(2·a·(d − d₀)) farther (brakes within ``a``)."""
    lin = a / (kp * kp)
    return kp * d if d <= lin else math.sqrt(2.0 * a * (d - 0.5 * lin))


@nb.njit(cache=True, inline="always")
def _integrate(acc: float, gain_err: float, dt: float, saturated: bool, lim: float) -> float:
    """Anti-windup integrator: frozen while saturated unless the error unwinds it; clamped to ±``lim``."""
    if saturated and gain_err * acc > 0.0:
        return acc
    return min(max(acc + gain_err * dt, -lim), lim)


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
    mem: np.ndarray,
    out_thrust: np.ndarray,
) -> None:
    """Compute per-rotor thrust set-points for every drone.

    Args:
        P: (N, N_AIRFRAME) constants (:mod:`skyemu.model.arrays`). K: (N_GAINS,) gain-rule constants.
        g: gravity, m/s². dt: control period, s.
        pos: (N, 3) m; quat: (N, 4) body→world, scalar first; vel: (N, 3) m/s world;
        omega_b: (N, 3) rad/s body.
        target: (N, ≥7) target position (m), feed-forward velocity (m/s), yaw (rad), and when the row has 10
            columns, feed-forward acceleration (m/s²).
        payload: (N,) extra mass carried, kg. armed: (N,) bool; disarmed drones get zero thrust.
        mem: (N, N_MEM) controller memory (integrators, previous rates and set-points; updated in place).
        out_thrust: (N, MAX_ROTORS) per-rotor thrust set-points, N (written).
    """
    for i in range(pos.shape[0]):
        _cascade_one(P, K, g, dt, pos, quat, vel, omega_b, target, payload, armed, mem, out_thrust, i)


@nb.njit(cache=True, parallel=True)
def cascade_par(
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
    mem: np.ndarray,
    out_thrust: np.ndarray,
) -> None:
    """:func:`cascade` with the drones spread over all cores (numba ``prange``; same results)."""
    for i in nb.prange(pos.shape[0]):
        _cascade_one(P, K, g, dt, pos, quat, vel, omega_b, target, payload, armed, mem, out_thrust, i)


@nb.njit(cache=True, inline="always")
def _cascade_one(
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
    mem: np.ndarray,
    out_thrust: np.ndarray,
    i: int,
) -> None:
    """:func:`cascade` for drone ``i``."""
    has_acc = target.shape[1] >= 10
    if not armed[i]:
        for k in range(out_thrust.shape[1]):
            out_thrust[i, k] = 0.0
        for k in range(N_MEM):
            mem[i, k] = 0.0
        return
    if mem[i, M_INIT] == 0.0:  # (re-)armed: derive and cache the gains, start the memories
        gv = gains_for(P, i, K, dt)
        for k in range(N_GAIN_VALUES - 1):
            mem[i, M_GAINS + k] = gv[k]
        mem[i, M_GAINS + N_GAIN_VALUES - 1] = math.tan(P[i, MAX_TILT])
        mem[i, M_WPREV] = omega_b[i, 0]
        mem[i, M_WPREV + 1] = omega_b[i, 1]
        mem[i, M_WPREV + 2] = omega_b[i, 2]
        mem[i, M_YAWPREV] = target[i, 6]
        mem[i, M_ZFF] = 0.0
        mem[i, M_ZFF + 1] = 0.0
        mem[i, M_ZFF + 2] = 1.0
        mem[i, M_INIT] = 1.0
    G0 = M_GAINS
    kpr, kdr, kir = mem[i, G0], mem[i, G0 + 1], mem[i, G0 + 2]
    kpy, kdy, kiy = mem[i, G0 + 3], mem[i, G0 + 4], mem[i, G0 + 5]
    k_att, k_att_y, k_v, ki_v, k_p = (
        mem[i, G0 + 6],
        mem[i, G0 + 7],
        mem[i, G0 + 8],
        mem[i, G0 + 9],
        mem[i, G0 + 10],
    )
    k_vz, ki_vz, k_pz, wmax = mem[i, G0 + 11], mem[i, G0 + 12], mem[i, G0 + 13], mem[i, G0 + 14]
    al, alz, tan_tilt = mem[i, G0 + 15], mem[i, G0 + 16], mem[i, G0 + 17]
    m = P[i, MASS] + payload[i]
    tmax = THRUST_HEADROOM * P[i, MAX_THRUST]
    # ---- position -> velocity set-point
    tz = min(target[i, 2], P[i, CEILING])
    ex, ey, ez = target[i, 0] - pos[i, 0], target[i, 1] - pos[i, 1], tz - pos[i, 2]
    # feed-forward fades out while far from the target: a lagging drone pursues it directly instead of
    # flying the target's path behind it (and spending its tilt budget on the target's acceleration)
    e2 = (ex * ex + ey * ey + ez * ez) / (FF_RADIUS * FF_RADIUS)
    sff = 1.0 / (1.0 + e2 * e2)
    afx = sff * target[i, 7] if has_acc else 0.0
    afy = sff * target[i, 8] if has_acc else 0.0
    afz = sff * target[i, 9] if has_acc else 0.0
    a_h = K[BRAKE_FRACTION] * g * tan_tilt
    d = math.sqrt(ex * ex + ey * ey)
    vmag = _sqrt_law(d, k_p, a_h)
    scale = vmag / d if d > 1e-9 else 0.0
    vx = scale * ex + sff * target[i, 3]
    vy = scale * ey + sff * target[i, 4]
    if ez >= 0.0:
        vz = k_pz * ez
    else:  # descending: brake within what the thrust margin delivers
        a_dec = K[BRAKE_FRACTION] * max(tmax / m - g, 0.05 * g)
        vz = -_sqrt_law(-ez, k_pz, a_dec)
    vz += sff * target[i, 5]
    vmax = P[i, MAX_SPEED]
    vh = math.sqrt(vx * vx + vy * vy)
    if vh > vmax:
        vx *= vmax / vh
        vy *= vmax / vh
    vz = min(max(vz, -P[i, MAX_DESCENT]), P[i, MAX_CLIMB])
    vz = min(vz, k_pz * (P[i, CEILING] - pos[i, 2]))  # never climb through the ceiling
    # ---- velocity -> acceleration (PID: P on error, I with anti-windup, feed-forward acceleration)
    dvx, dvy, dvz = vx - vel[i, 0], vy - vel[i, 1], vz - vel[i, 2]
    ax = afx + k_v * dvx + mem[i, M_VI]
    ay = afy + k_v * dvy + mem[i, M_VI + 1]
    az = afz + k_vz * dvz + mem[i, M_VI + 2]
    # thrust vector in world frame, N (gravity and still-air drag feed-forward)
    sp = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
    nr = P[i, N_ROT]
    wsum = nr * math.sqrt(m * g / (nr * P[i, KF]))
    drh = P[i, DRAG_LIN] + P[i, DRAG_QUAD] * sp + P[i, ROTOR_DRAG] * wsum
    drz = P[i, DRAG_LIN] + P[i, DRAG_QUAD_Z] * sp + P[i, ROTOR_DRAG_Z] * wsum
    fx = m * ax + drh * vel[i, 0]
    fy = m * ay + drh * vel[i, 1]
    fz = m * (az + g) + drz * vel[i, 2]
    fz_cl = min(max(fz, 0.1 * m * g), tmax)
    fh = math.sqrt(fx * fx + fy * fy)
    fh_max = min(fz_cl * tan_tilt, math.sqrt(max(tmax * tmax - fz_cl * fz_cl, 0.0)))
    sat_z = fz != fz_cl
    sat_h = fh > fh_max
    if sat_h:
        fx *= fh_max / fh
        fy *= fh_max / fh
    fz = fz_cl
    lim_h = g * tan_tilt  # the integrator may use the whole tilt budget (steady wind)
    lim_z = 0.6 * g
    mem[i, M_VI] = _integrate(mem[i, M_VI], ki_v * dvx, dt, sat_h, lim_h)
    mem[i, M_VI + 1] = _integrate(mem[i, M_VI + 1], ki_v * dvy, dt, sat_h, lim_h)
    mem[i, M_VI + 2] = _integrate(mem[i, M_VI + 2], ki_vz * dvz, dt, sat_z, lim_z)
    # ---- desired attitude from thrust direction and yaw
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    zdx, zdy, zdz = fx / fn, fy / fn, fz / fn
    yaw_t = target[i, 6]
    cy, sy = math.cos(yaw_t), math.sin(yaw_t)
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
    # ---- angular-rate feed-forward: rotation of the feed-forward thrust axis, and the target yaw rate
    ffx, ffy, ffz = afx, afy, afz + g
    ffn = math.sqrt(ffx * ffx + ffy * ffy + ffz * ffz)
    ffx, ffy, ffz = ffx / ffn, ffy / ffn, ffz / ffn
    px, py, pz = mem[i, M_ZFF], mem[i, M_ZFF + 1], mem[i, M_ZFF + 2]
    wfx = (py * ffz - pz * ffy) / dt  # world angular rate of the thrust axis, rad/s
    wfy = (pz * ffx - px * ffz) / dt
    wfz = (px * ffy - py * ffx) / dt
    mem[i, M_ZFF], mem[i, M_ZFF + 1], mem[i, M_ZFF + 2] = ffx, ffy, ffz
    dyaw = (yaw_t - mem[i, M_YAWPREV] + math.pi) % (2.0 * math.pi) - math.pi
    mem[i, M_YAWPREV] = yaw_t
    wfz += dyaw / dt
    # ---- attitude -> body-rate set-point (P + feed-forward in the body frame)
    bfx = r00 * wfx + r10 * wfy + r20 * wfz
    bfy = r01 * wfx + r11 * wfy + r21 * wfz
    bfz = r02 * wfx + r12 * wfy + r22 * wfz
    # square-root law: large errors are corrected at rates the torque authority can stop
    wx = min(max(-math.copysign(_sqrt_law(abs(erx), k_att, 0.5 * al), erx) + bfx, -wmax), wmax)
    wy = min(max(-math.copysign(_sqrt_law(abs(ery), k_att, 0.5 * al), ery) + bfy, -wmax), wmax)
    wz = -math.copysign(_sqrt_law(abs(erz), k_att_y, 0.5 * alz), erz) + bfz
    wz = min(max(wz, -P[i, MAX_YAW_RATE]), P[i, MAX_YAW_RATE])
    # collective thrust = projection of the thrust vector on the current body z axis
    tc = max(fx * r02 + fy * r12 + fz * r22, 0.0)
    rate_loop(P, i, dt, tc, wx, wy, wz, kpr, kdr, kir, kpy, kdy, kiy, omega_b, mem, out_thrust)


@nb.njit(cache=True, inline="always")
def rate_loop(
    P: np.ndarray,
    i: int,
    dt: float,
    thrust: float,
    wx: float,
    wy: float,
    wz: float,
    kpr: float,
    kdr: float,
    kir: float,
    kpy: float,
    kdy: float,
    kiy: float,
    omega_b: np.ndarray,
    mem: np.ndarray,
    out_thrust: np.ndarray,
) -> None:
    """The cascade's innermost stages for drone ``i``: body-rate set-point (wx, wy, wz) rad/s → torques (PID
    with D on the measured rate, I with anti-windup, gyroscopic compensation ω × Jω) → mixer with collective
    ``thrust`` N → ``out_thrust[i]`` per-rotor set-points, N. Gains as :func:`gains_for` returns them (they
    multiply the inertia); ``mem[i]`` holds the previous rates and the integrators (updated). Also the entry
    of the learning envs' low-level action modes (:mod:`skyemu.envs`)."""
    ox, oy, oz = omega_b[i, 0], omega_b[i, 1], omega_b[i, 2]
    dox = (ox - mem[i, M_WPREV]) / dt
    doy = (oy - mem[i, M_WPREV + 1]) / dt
    doz = (oz - mem[i, M_WPREV + 2]) / dt
    mem[i, M_WPREV], mem[i, M_WPREV + 1], mem[i, M_WPREV + 2] = ox, oy, oz
    jx, jy, jz = P[i, IXX], P[i, IYY], P[i, IZZ]
    ex_, ey_, ez_ = wx - ox, wy - oy, wz - oz
    tx = jx * (kpr * ex_ + mem[i, M_RI] - kdr * dox) + (oy * jz * oz - oz * jy * oy)
    ty = jy * (kpr * ey_ + mem[i, M_RI + 1] - kdr * doy) + (oz * jx * ox - ox * jz * oz)
    tzq = jz * (kpy * ez_ + mem[i, M_RI + 2] - kdy * doz)
    flags = mix(P, i, thrust, tx, ty, tzq, out_thrust)
    sat_rp = (flags & (SAT_RP | SAT_THRUST)) != 0
    sat_y = (flags & SAT_YAW) != 0
    mem[i, M_RI] = _integrate(mem[i, M_RI], kir * ex_, dt, sat_rp, 0.3 * kpr)
    mem[i, M_RI + 1] = _integrate(mem[i, M_RI + 1], kir * ey_, dt, sat_rp, 0.3 * kpr)
    mem[i, M_RI + 2] = _integrate(mem[i, M_RI + 2], kiy * ez_, dt, sat_y, 0.3 * kpy)
