"""Car speed and steering controllers, batched over cars (compiled kernel).

Each car chases its target row (``WorldState.target``): a point on the road ahead (the path follower's
look-ahead point) and a velocity whose norm is the speed set-point. Zero target velocity means "stop at the
target point" (speed set-point √(brake·d), 0 within :data:`STOP_RADIUS`).

* speed: PI on the speed error → acceleration command (m/s², limited by the dynamics);
* steering: pure pursuit towards the target point, δ = atan(2·L·sin α / l_d), α the bearing of the point in
  the car frame and l_d its distance; wheels straight within 1 m of the point.

Unlike the original's PID on the bearing angle with a 10° dead zone, pure pursuit on a look-ahead point
follows a road centre line to a fraction of a metre (tested: within 1 m).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from skyemu.dynamics.car import C_BRAKE, C_MAX_SPEED, C_MAX_STEER, C_WHEELBASE

K_SPEED = 3.0  #: 1/s, speed error → acceleration
KI_SPEED = 0.3  #: 1/s², integral gain
I_LIMIT = 2.0  #: m/s, integrator clamp
STOP_RADIUS = 0.3  #: m


@nb.njit(cache=True)
def car_control(
    C: np.ndarray,
    dt: float,
    target: np.ndarray,
    controlled: np.ndarray,
    pos: np.ndarray,
    yaw: np.ndarray,
    speed: np.ndarray,
    speed_int: np.ndarray,
    accel_cmd: np.ndarray,
    steer_cmd: np.ndarray,
) -> None:
    """Write ``accel_cmd`` (m/s²) and ``steer_cmd`` (rad) of every car.

    Args:
        C: (C, N_CAR) constants. target: (C, 7) pos (m), velocity (m/s), yaw. controlled: (C,) bool; others
            brake to a stop with straight wheels. pos: (C, 3) m; yaw, speed: (C,). speed_int: (C,) integrator.
    """
    for k in range(pos.shape[0]):
        if not controlled[k]:
            accel_cmd[k] = -C[k, C_BRAKE] if speed[k] > 0 else C[k, C_BRAKE] if speed[k] < 0 else 0.0
            steer_cmd[k] = 0.0
            speed_int[k] = 0.0
            continue
        dx = target[k, 0] - pos[k, 0]
        dy = target[k, 1] - pos[k, 1]
        dist = math.sqrt(dx * dx + dy * dy)
        c, s = math.cos(yaw[k]), math.sin(yaw[k])
        fx = c * dx + s * dy  # target in the car frame
        fy = -s * dx + c * dy
        tv = math.sqrt(target[k, 3] ** 2 + target[k, 4] ** 2)
        if tv > 0.01:
            v_sp = min(tv, C[k, C_MAX_SPEED])
        elif dist < STOP_RADIUS or fx < 0.0:
            v_sp = 0.0
        else:
            v_sp = min(math.sqrt(C[k, C_BRAKE] * (dist - STOP_RADIUS)), C[k, C_MAX_SPEED])
        e = v_sp - speed[k]
        speed_int[k] = min(max(speed_int[k] + e * dt, -I_LIMIT), I_LIMIT)
        if v_sp == 0.0:
            speed_int[k] = 0.0
        accel_cmd[k] = K_SPEED * e + KI_SPEED * speed_int[k]
        if dist > 1.0 and fx > -0.5 * dist:
            alpha = math.atan2(fy, fx)
            d = math.atan2(2.0 * C[k, C_WHEELBASE] * math.sin(alpha), dist)
            steer_cmd[k] = min(max(d, -C[k, C_MAX_STEER]), C[k, C_MAX_STEER])
        else:
            steer_cmd[k] = 0.0
