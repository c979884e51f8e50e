"""Compiled (numba) kernels of the learning environments, batched over drones.

Lower action modes bypass the outer stages of :func:`skyemu.control.multirotor.cascade`:
``ctbr`` (collective thrust + body rates) enters at the rate loop, ``attitude`` (roll, pitch, yaw rate,
thrust) at the attitude loop; both end in the same quad-X mixer (:func:`skyemu.control.mixer.mix`).
Also here: the kinematic observation (position, roll/pitch/yaw, velocity, angular velocity) and the
counter-based random numbers that make per-sub-environment resets reproducible without a Python loop.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.control.multirotor import gains_for, rate_loop
from skyemu.dynamics.frames import quat_to_matrix
from skyemu.model.arrays import KF, MASS, N_ROT, OMEGA_MAX


@nb.njit(cache=True)
def rotor_command(P: np.ndarray, g: float, a: np.ndarray, scale: float, out_thrust: np.ndarray) -> None:
    """Normalised rotor speeds → per-rotor thrust set-points.

    ω_k = ω_hover·(1 + scale·a_k) (gym-pybullet-drones' RPM action: scale 0.05), clipped to [0, ω_max];
    thrust set-point = k_f·ω_k² (the rotor kernel turns it back into a speed command).

    Args:
        P: (N, N_AIRFRAME). g: m/s². a: (N, n_rotors) or (N, 1) actions in [−1, 1] (one column: all rotors).
        scale: fraction of the hover speed per unit action. out_thrust: (N, MAX_ROTORS) N (written).
    """
    n = a.shape[0]
    one = a.shape[1] == 1
    for i in range(n):
        kf = P[i, KF]
        nr = int(P[i, N_ROT])
        w_hover = math.sqrt(P[i, MASS] * g / (nr * kf))
        for k in range(nr):
            ak = a[i, 0] if one else a[i, k]
            w = min(max(w_hover * (1.0 + scale * ak), 0.0), P[i, OMEGA_MAX])
            out_thrust[i, k] = kf * w * w


@nb.njit(cache=True, inline="always")
def _rates_to_rotors(
    P: np.ndarray,
    K: np.ndarray,
    dt: float,
    i: int,
    thrust: float,
    wx: float,
    wy: float,
    wz: float,
    omega_b: np.ndarray,
    mem: np.ndarray,
    out: np.ndarray,
) -> None:
    """The cascade's body-rate loop and mixer (:func:`skyemu.control.multirotor.rate_loop`) with drone
    ``i``'s gains (:func:`~skyemu.control.multirotor.gains_for`)."""
    kpr, kdr, kir, kpy, kdy, kiy = gains_for(P, i, K, dt)[0:6]
    rate_loop(P, i, dt, thrust, wx, wy, wz, kpr, kdr, kir, kpy, kdy, kiy, omega_b, mem, out)


@nb.njit(cache=True)
def ctbr_command(
    P: np.ndarray,
    K: np.ndarray,
    dt: float,
    cmd: np.ndarray,
    omega_b: np.ndarray,
    mem: np.ndarray,
    out_thrust: np.ndarray,
) -> None:
    """Collective thrust + body rates → rotor thrust set-points.

    Args:
        K: (N_GAINS,) gain-rule constants. dt: control period, s.
        cmd: (N, 4) collective thrust (N) and body-rate set-points ω_x, ω_y, ω_z (rad/s, body FLU).
        omega_b: (N, 3) measured body rates, rad/s. mem: (N, N_MEM) controller memory (updated).
        out_thrust: (N, MAX_ROTORS) N (written).
    """
    for i in range(cmd.shape[0]):
        _rates_to_rotors(P, K, dt, i, cmd[i, 0], cmd[i, 1], cmd[i, 2], cmd[i, 3], omega_b, mem, out_thrust)


@nb.njit(cache=True)
def attitude_command(
    P: np.ndarray,
    K: np.ndarray,
    dt: float,
    cmd: np.ndarray,
    quat: np.ndarray,
    omega_b: np.ndarray,
    mem: np.ndarray,
    out_thrust: np.ndarray,
) -> None:
    """Roll, pitch, yaw rate and collective thrust → rotor thrust set-points.

    The desired attitude is R_d = R_z(ψ)·R_y(θ_d)·R_x(φ_d) with the drone's current heading ψ; the
    geometric SO(3) error times the cascade's attitude gain gives the roll/pitch rate set-points (limited
    to its rate limit); the yaw rate is commanded directly.

    Args:
        cmd: (N, 4) roll φ_d (rad), pitch θ_d (rad), yaw rate (rad/s), collective thrust (N).
        quat: (N, 4) scalar-first body→world. omega_b: (N, 3) rad/s. mem: (N, N_MEM) (updated).
        out_thrust: (N, MAX_ROTORS) N (written).
    """
    for i in range(cmd.shape[0]):
        gk = gains_for(P, i, K, dt)
        k_att, wmax = gk[6], gk[14]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix(quat, i)
        psi = math.atan2(r10, r00)
        cf, sf = math.cos(cmd[i, 0]), math.sin(cmd[i, 0])
        ct, st = math.cos(cmd[i, 1]), math.sin(cmd[i, 1])
        cp, sp = math.cos(psi), math.sin(psi)
        # R_d columns (x_d, y_d, z_d) of Rz(ψ)Ry(θ)Rx(φ)
        xdx, xdy, xdz = cp * ct, sp * ct, -st
        ydx, ydy, ydz = cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf
        zdx, zdy, zdz = cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf
        m02 = xdx * r02 + xdy * r12 + xdz * r22
        m20 = zdx * r00 + zdy * r10 + zdz * r20
        m12 = ydx * r02 + ydy * r12 + ydz * r22
        m21 = zdx * r01 + zdy * r11 + zdz * r21
        erx = 0.5 * (m21 - m12)
        ery = 0.5 * (m02 - m20)
        wx = min(max(-k_att * erx, -wmax), wmax)
        wy = min(max(-k_att * ery, -wmax), wmax)
        _rates_to_rotors(P, K, dt, i, cmd[i, 3], wx, wy, cmd[i, 2], omega_b, mem, out_thrust)


@nb.njit(cache=True, inline="always")
def _kin_row(
    pos: np.ndarray,
    quat: np.ndarray,
    vel: np.ndarray,
    omega_b: np.ndarray,
    origin: np.ndarray,
    i: int,
    out: np.ndarray,
) -> None:
    qw, qx, qy, qz = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
    out[i, 0] = pos[i, 0] - origin[i, 0]
    out[i, 1] = pos[i, 1] - origin[i, 1]
    out[i, 2] = pos[i, 2] - origin[i, 2]
    out[i, 3] = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = min(max(2.0 * (qw * qy - qz * qx), -1.0), 1.0)
    out[i, 4] = math.asin(s)
    out[i, 5] = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    out[i, 6] = vel[i, 0]
    out[i, 7] = vel[i, 1]
    out[i, 8] = vel[i, 2]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix(quat, i)
    ox, oy, oz = omega_b[i, 0], omega_b[i, 1], omega_b[i, 2]
    out[i, 9] = r00 * ox + r01 * oy + r02 * oz
    out[i, 10] = r10 * ox + r11 * oy + r12 * oz
    out[i, 11] = r20 * ox + r21 * oy + r22 * oz


@nb.njit(cache=True)
def kinematic_obs(
    pos: np.ndarray,
    quat: np.ndarray,
    vel: np.ndarray,
    omega_b: np.ndarray,
    origin: np.ndarray,
    out: np.ndarray,
) -> None:
    """Kinematic observation rows: position relative to ``origin`` (m), roll, pitch, yaw (rad, ZYX),
    velocity (m/s, world), angular velocity (rad/s, world) — gym-pybullet-drones' 12 KIN values.

    Args: pos, vel (N, 3); quat (N, 4); omega_b (N, 3) body; origin (N, 3); out (N, ≥12), written [:, :12].
    """
    for i in range(pos.shape[0]):
        _kin_row(pos, quat, vel, omega_b, origin, i, out)


@nb.njit(cache=True)
def hover_outputs(
    pos: np.ndarray,
    quat: np.ndarray,
    vel: np.ndarray,
    omega_b: np.ndarray,
    origin: np.ndarray,
    target: np.ndarray,
    over: np.ndarray,
    obs: np.ndarray,
    reward: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    bad: np.ndarray,
) -> int:
    """Hover-v0's observation (kinematics, :func:`kinematic_obs`), reward max(0, 2 − ‖p − p*‖⁴), terminated
    (‖p − p*‖ < 10⁻⁴ m) and truncated (|x|, |y| > 1.5 m, z > 2 m, |roll|, |pitch| > 0.4 rad, ``over``, or a
    non-finite state) for every sub-env in one pass.

    Args: pos, vel, omega_b, origin (N, 3); quat (N, 4); target (3,) m; over (N,) bool (time limit passed);
    obs (N, ≥12) [:, :12] written; reward (N,), terminated, truncated, bad (N,) bool written (bad: a
    non-finite kinematic value). Returns the number of bad sub-envs.
    """
    nbad = 0
    for i in range(pos.shape[0]):
        _kin_row(pos, quat, vel, omega_b, origin, i, obs)
        finite = True
        for c in range(12):
            if not math.isfinite(obs[i, c]):
                finite = False
        dx, dy, dz = obs[i, 0] - target[0], obs[i, 1] - target[1], obs[i, 2] - target[2]
        d2 = dx * dx + dy * dy + dz * dz
        reward[i] = max(0.0, 2.0 - d2 * d2) if finite else 0.0
        terminated[i] = d2 < 1e-8
        truncated[i] = (
            abs(obs[i, 0]) > 1.5
            or abs(obs[i, 1]) > 1.5
            or obs[i, 2] > 2.0
            or abs(obs[i, 3]) > 0.4
            or abs(obs[i, 4]) > 0.4
            or over[i]
            or not finite
        )
        bad[i] = not finite
        nbad += not finite
    return nbad


_M64 = (1 << 64) - 1


@nb.njit(cache=True, inline="always")
def _splitmix(x: np.uint64) -> np.uint64:
    x = x + np.uint64(0x9E3779B97F4A7C15)
    z = x
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@nb.njit(cache=True)
def episode_uniform(seed: np.ndarray, episode: np.ndarray, idx: np.ndarray, out: np.ndarray) -> None:
    """Counter-based uniform numbers in [−1, 1): ``out[j, c]`` depends only on (seed, episode) of row
    ``idx[j]`` and the column c, so one sub-environment's reset draws the same numbers whether it runs
    alone or as sub-env k of a batch.

    Args: seed (N,) uint64; episode (N,) uint64; idx (M,) rows to draw for; out (M, C) (written).
    """
    for j in range(idx.shape[0]):
        i = idx[j]
        h = _splitmix(_splitmix(seed[i]) ^ episode[i])
        for c in range(out.shape[1]):
            h = _splitmix(h + np.uint64(c))
            out[j, c] = (h >> np.uint64(11)) * (2.0 / 9007199254740992.0) - 1.0
