"""The mission drones' float-only target mover gives bitwise the results of :class:`TargetMover`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skyemu.behaviors.logistics.mover import ScalarMover
from skyemu.behaviors.primitives import PROFILE, Limits, Move, TargetMover

LIMITS = Limits(acc_h=2.6, acc_z=3.1, speed_h=30.0, climb=5.0, descent=3.0, yaw_rate=0.8, jerk_time=0.3)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("limits", [LIMITS, Limits()])
def test_scalar_mover_is_bitwise_the_target_mover(seed: int, limits: Limits) -> None:
    """Random successive moves of every mode (with and without heading, some with a goal moving each step,
    some with a jump) step both movers identically: target rows, speeds and the reached flags."""
    rng = np.random.default_rng(seed)
    ref, fast = TargetMover(limits), ScalarMover(limits)
    row_r = np.zeros(10)
    row_r[0:3] = rng.uniform(-50, 50, 3)
    row_f = row_r.copy()
    dt = 0.02
    modes = list(PROFILE)
    for _ in range(12):
        goal = row_r[0:3] + rng.uniform(-80, 80, 3) * rng.choice([0.01, 1.0])
        yaw = float(rng.uniform(-math.pi, math.pi)) if rng.random() < 0.6 else None
        mode = modes[int(rng.integers(len(modes)))]
        vmax, tol = float(rng.uniform(0.3, 25)), float(rng.choice([0.1, 0.5, 5.0]))
        ref.set(Move(goal.copy(), vmax, mode, tol, yaw))
        fast.set(Move(goal.copy(), vmax, mode, tol, yaw))
        drift = rng.uniform(-3, 3, 3) if rng.random() < 0.3 else np.zeros(3)
        for k in range(int(rng.integers(50, 600))):
            drone = row_r[0:3] + rng.normal(0, 0.2, 3)
            if k % 97 == 50:  # a replanned goal: a jump, not a motion
                ref.move.goal = ref.move.goal + 40.0  # type: ignore[union-attr]
                fast.move.goal = fast.move.goal + 40.0  # type: ignore[union-attr]
            elif drift.any():
                ref.move.goal = ref.move.goal + drift * dt  # type: ignore[union-attr]
                fast.move.goal = fast.move.goal + drift * dt  # type: ignore[union-attr]
            r1 = ref.step(dt, row_r, drone)
            r2 = fast.step(dt, row_f, drone)
            assert r1 == r2
            assert np.array_equal(row_r, row_f)
            assert (ref.v, ref.a) == (fast.v, fast.a)
            if r1 and rng.random() < 0.3:
                break
