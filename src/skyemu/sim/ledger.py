"""Per-vehicle accounting: task changes (time and energy per task), distance flown, maximum speed."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from skyemu.sim.fastbook import track
from skyemu.sim.state import WorldState


class Ledger:
    """Accumulates what the summary reports.

    Energy per task is the difference of each drone's cumulative electrical energy at task boundaries, so
    the hot path only integrates one total per drone.
    """

    def __init__(self, state: WorldState) -> None:
        self.state = state
        n = state.model.n
        self.task_energy_j: list[dict[str, float]] = [defaultdict(float) for _ in range(n)]
        self.task_time_s: list[dict[str, float]] = [defaultdict(float) for _ in range(n)]
        self.mark_t = np.zeros(n)
        self.mark_e = np.zeros(n)
        self.distance_m = np.zeros(n)
        self.max_speed = np.zeros(n)
        self._prev = state.all_pos_w()

    def _energy(self, i: int) -> float:
        return float(self.state.energy_used_j[i]) if i < self.state.model.n_drones else 0.0

    def close_task(self, i: int, t: float) -> None:
        """Book time and energy since the last change to vehicle ``i``'s current task."""
        name = self.state.task_names[self.state.task[i]]
        e = self._energy(i)
        self.task_energy_j[i][name] += e - self.mark_e[i]
        self.task_time_s[i][name] += t - self.mark_t[i]
        self.mark_e[i] = e
        self.mark_t[i] = t

    def track(self) -> None:
        """Accumulate distance and maximum speed (call at a fixed rate)."""
        st = self.state
        track(st.pos_w, st.vel_w, 0, self._prev, self.distance_m, self.max_speed)
        if len(st.car_pos_w):
            track(st.car_pos_w, st.car_vel_w, st.model.n_drones, self._prev, self.distance_m, self.max_speed)

    def finish(self, t: float) -> None:
        """Book the open task of every vehicle up to ``t``."""
        for i in range(self.state.model.n):
            self.close_task(i, t)
