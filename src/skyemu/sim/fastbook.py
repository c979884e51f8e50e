"""Compiled kernels of the behaviour-rate bookkeeping stages (arming, distance / speed ledger).

Each replaces a handful of NumPy operations on (N,)-arrays, which for small fleets cost far more in
temporaries and dispatch than the arithmetic (a few µs per stage call at N = 1) — see docs/performance.md.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True)
def arm(
    target: np.ndarray,
    pos: np.ndarray,
    vel: np.ndarray,
    in_contact: np.ndarray,
    soc: np.ndarray,
    B: np.ndarray,
    cutoff_col: int,
    cut: np.ndarray,
    controlled: np.ndarray,
    arm_distance: float,
    rest_speed: float,
    armed: np.ndarray,
) -> None:
    """``armed = controlled & alive & ~resting`` per drone (D drones).

    A drone rests when in contact, slower than ``rest_speed`` (m/s) and within ``arm_distance`` (m) of its
    target; it is alive while its cut-off was not reported (``cut``) and its state of charge is above its
    cut-off ``B[i, cutoff_col]``. Args: target (≥D, ≥3) m, pos (D, 3) m, vel (D, 3) m/s, in_contact / cut /
    controlled (D,) bool, soc (D,), B (D, N_BATTERY) battery constants; armed (D,) bool (written)."""
    for i in range(pos.shape[0]):
        dx = target[i, 0] - pos[i, 0]
        dy = target[i, 1] - pos[i, 1]
        dz = target[i, 2] - pos[i, 2]
        far = math.sqrt(dx * dx + dy * dy + dz * dz) > arm_distance
        slow = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2) < rest_speed
        resting = in_contact[i] and slow and not far
        alive = not cut[i] and soc[i] > B[i, cutoff_col]
        armed[i] = controlled[i] and alive and not resting


@nb.njit(cache=True)
def track(
    pos: np.ndarray, vel: np.ndarray, row0: int, prev: np.ndarray, dist: np.ndarray, vmax: np.ndarray
) -> None:
    """Add the distance moved since ``prev`` and raise the maximum speed, rows ``row0 + i`` of the ledger.

    Args: pos (K, 3) m, vel (K, 3) m/s of K vehicles; prev (N, 3) m (updated); dist (N,) m, vmax (N,) m/s."""
    for i in range(pos.shape[0]):
        j = row0 + i
        dx = pos[i, 0] - prev[j, 0]
        dy = pos[i, 1] - prev[j, 1]
        dz = pos[i, 2] - prev[j, 2]
        dist[j] += math.sqrt(dx * dx + dy * dy + dz * dz)
        prev[j, 0], prev[j, 1], prev[j, 2] = pos[i, 0], pos[i, 1], pos[i, 2]
        sp = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
        if sp > vmax[j]:
            vmax[j] = sp


@nb.njit(cache=True)
def contacts_quiet(
    body_awake: np.ndarray, asleep: int, in_contact: np.ndarray, prev_vel: np.ndarray, vel: np.ndarray
) -> None:
    """The contact scan of a step without any MuJoCo contact (and no collision pair open): a drone is in
    contact only while MuJoCo keeps it asleep (``body_awake[i] == asleep``); then the velocity of this scan
    is kept for the next one. Args: body_awake (D,) int (MuJoCo sleep state); in_contact (D,) bool
    (written); prev_vel (D, 3) m/s (written from vel (D, 3) m/s)."""
    for i in range(in_contact.shape[0]):
        in_contact[i] = body_awake[i] == asleep
        prev_vel[i, 0], prev_vel[i, 1], prev_vel[i, 2] = vel[i, 0], vel[i, 1], vel[i, 2]
