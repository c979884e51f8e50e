"""Wall-clock pacing for real-time runs, and tick-lateness statistics."""

from __future__ import annotations

import time

import numpy as np


class Pacer:
    """Keeps simulated time ``t`` at ``speed`` × wall-clock time; records how late each paced tick was.

    Call :meth:`pace` once per paced tick with the simulated time reached. A tick is *late* when the wall
    clock has already passed the moment it was due; it *missed its deadline* when later than one period.
    """

    def __init__(self, period_s: float, speed: float = 1.0) -> None:
        self.period = period_s
        self.speed = speed
        self.t0_wall: float | None = None
        self.t0_sim = 0.0
        self.lateness: list[float] = []  #: s, ≥ 0, one per paced tick

    def reset(self, t_sim: float) -> None:
        """Re-anchor (after a pause or a speed change) at simulated time ``t_sim``."""
        self.t0_wall = time.perf_counter()
        self.t0_sim = t_sim

    def pace(self, t_sim: float) -> None:
        """Sleep until simulated time ``t_sim`` is due; record lateness if already past due."""
        if self.t0_wall is None:
            self.reset(t_sim)
            return
        due = self.t0_wall + (t_sim - self.t0_sim) / self.speed
        now = time.perf_counter()
        if now < due:
            time.sleep(due - now)
            self.lateness.append(0.0)
        else:
            self.lateness.append(now - due)

    def stats(self) -> dict[str, float]:
        """Lateness p50 / p99 / max (ms) and the count of ticks that missed their deadline."""
        if not self.lateness:
            return {"ticks": 0, "late_ms_p50": 0.0, "late_ms_p99": 0.0, "late_ms_max": 0.0, "missed": 0}
        a = np.asarray(self.lateness) * 1e3
        return {
            "ticks": int(a.size),
            "late_ms_p50": float(np.percentile(a, 50)),
            "late_ms_p99": float(np.percentile(a, 99)),
            "late_ms_max": float(a.max()),
            "missed": int((a > self.period * 1e3).sum()),
        }
