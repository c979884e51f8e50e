"""A :class:`~skyemu.behaviors.primitives.TargetMover` on plain Python floats, for the mission drones.

:meth:`TargetMover.step` spends most of its time creating and combining (3,)-arrays (a dozen NumPy calls of
≈ 1 µs each per drone and tick); in the city scenario hundreds of mission drones step their mover every
behaviour tick. :class:`ScalarMover` computes the same thing with the same floating-point operations in the
same order on Python floats: the results are bitwise the same (the NumPy dot products of (3,)-vectors it
replaces sum x·x + y·y + z·z left to right, as here; ``tests/unit/test_logistics_mover.py`` checks the
equality on random moves, moving goals included).
"""

from __future__ import annotations

import math

import numpy as np

from skyemu.behaviors.primitives import (
    GOAL_JUMP_SPEED,
    PROFILE,
    YAW_TOLERANCE,
    Move,
    TargetMover,
)

_TWO_PI = 2 * math.pi
_ZERO3 = (0.0, 0.0, 0.0)


class ScalarMover(TargetMover):
    """:class:`TargetMover` with a float-only :meth:`step` (same results). ``_goal_prev`` and ``_goal_vel``
    are (3,) tuples of floats, m and m/s."""

    def set(self, move: Move) -> None:
        """Start a new move (the speed carries over, clamped to the new maximum)."""
        super().set(move)
        self._goal_vel = _ZERO3  # type: ignore[assignment]

    def step(self, dt: float, target: np.ndarray, drone_pos: np.ndarray) -> bool:
        """Advance ``target`` (a row: pos, vel, yaw[, acc]) by ``dt`` s; True once the move is reached."""
        mv = self.move
        if mv is None:
            return True
        gx, gy, gz = mv.goal.tolist()
        mx = my = mz = 0.0
        prev = self._goal_prev
        if prev is not None and dt > 0:
            px, py, pz = prev  # type: ignore[misc]
            vx, vy, vz = (gx - px) / dt, (gy - py) / dt, (gz - pz) / dt
            if math.sqrt(vx * vx + vy * vy + vz * vz) < GOAL_JUMP_SPEED:
                mx, my, mz = vx, vy, vz
        self._goal_prev = (gx, gy, gz)  # type: ignore[assignment]
        cx, cy, cz = self._goal_vel  # type: ignore[misc]
        dx, dy, dz = mx - cx, my - cy, mz - cz
        ndv = math.sqrt(dx * dx + dy * dy + dz * dz)
        lim = self.limits
        acc_c = lim.along((dx / ndv, dy / ndv, dz / ndv))[0] if ndv > 1e-9 else math.inf  # type: ignore[arg-type]
        if ndv > acc_c * dt:
            f = acc_c * dt / ndv
            dx, dy, dz = dx * f, dy * f, dz * f
        vgx, vgy, vgz = cx + dx, cy + dy, cz + dz
        self._goal_vel = (vgx, vgy, vgz)  # type: ignore[assignment]
        row = target.tolist()
        tx, ty, tz = row[0] + vgx * dt, row[1] + vgy * dt, row[2] + vgz * dt
        ex, ey, ez = gx - tx, gy - ty, gz - tz
        dist = math.sqrt(ex * ex + ey * ey + ez * ez)
        has_acc = len(row) >= 10
        # heading (TargetMover._turn)
        yaw_done = True
        if mv.yaw is not None:
            err = (mv.yaw - row[6] + math.pi) % _TWO_PI - math.pi
            turn = min(abs(err), lim.yaw_rate * dt)
            row[6] += math.copysign(turn, err)
            yaw_done = abs(err) - turn < YAW_TOLERANCE
        if dist > 1e-9:
            ux, uy, uz = ex / dist, ey / dist, ez / dist
            acc_lim, v_lim = lim.along((ux, uy, uz))  # type: ignore[arg-type]
            acc_mode, dec_mode = PROFILE[mv.mode]
            acc = min(acc_mode, acc_lim)
            dec = min(dec_mode, acc_lim) if dec_mode > 0 else 0.0
            vmax = min(mv.vmax, v_lim)
            step, v_new, a_new = self._profile(dist, vmax, acc, dec, dt)
            tx, ty, tz = tx + ux * step, ty + uy * step, tz + uz * step
            row[3], row[4], row[5] = ux * v_new + vgx, uy * v_new + vgy, uz * v_new + vgz
            if has_acc:
                row[7], row[8], row[9] = ux * a_new, uy * a_new, uz * a_new
            self._v, self.a = v_new, a_new
            dist -= step
        else:
            row[3], row[4], row[5] = vgx, vgy, vgz
            if has_acc:
                row[7] = row[8] = row[9] = 0.0
        row[0], row[1], row[2] = tx, ty, tz
        at_goal = dist < 0.02
        qx, qy, qz = drone_pos.tolist()
        ex, ey, ez = gx - qx, gy - qy, gz - qz
        err_drone = math.sqrt(ex * ex + ey * ey + ez * ez)
        if mv.mode == "RouthToTargetThroughCheckPoint":  # passed at speed
            target[:] = row
            return at_goal and err_drone < mv.tolerance
        if at_goal and self._v < 0.05:  # arrived: the target stays on the goal (moving with it)
            row[0], row[1], row[2] = gx, gy, gz
            row[3], row[4], row[5] = vgx, vgy, vgz
            if has_acc:
                row[7] = row[8] = row[9] = 0.0
            self._v = self.a = 0.0
        target[:] = row
        return at_goal and err_drone < mv.tolerance and yaw_done
