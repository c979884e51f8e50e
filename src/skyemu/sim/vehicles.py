"""Named accessors over the batched state: ``sim.vehicles["DRO001A"].goto((10, 0, 20), speed=5)``.

The simulation keeps every quantity in arrays over vehicles (:class:`skyemu.sim.state.WorldState`); a
:class:`Vehicle` reads one row of them by name, and :meth:`Vehicle.goto` writes that vehicle's row of the
target array, which the controllers chase.

Target layout, ``sim.state.target`` of shape (N, 10), one row per vehicle (drones first, then cars):

====== ======================================================= =====
column meaning                                                  unit
====== ======================================================= =====
0–2    target position x (east), y (north), z (up), ENU world  m
3–5    feed-forward velocity (what the target itself moves at)  m/s
6      target yaw, counter-clockwise from east                  rad
7–9    feed-forward acceleration (of the target's own motion)   m/s²
====== ======================================================= =====

:meth:`Vehicle.goto` without ``speed`` puts the target at the goal at once (the controller then flies at up
to the airframe's speed limit); with ``speed`` it moves the target towards the goal at that speed every
behaviour tick (50 Hz) with the matching feed-forward velocity, so the drone travels at about ``speed``.
A vehicle driven by :meth:`goto` is marked ``state.manual`` so that scripted behaviours leave its target
alone until :meth:`Vehicle.release`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

ARRIVE_SPEED = 0.5  #: m/s; a vehicle within tolerance and slower than this has arrived


@dataclass
class _Goal:
    pos: np.ndarray  # (3,) m
    speed: float | None  # m/s; None: jump the target to the goal
    tol: float  # m
    carrot: np.ndarray  # (3,) m, the moving target


class Vehicle:
    """One vehicle of a run, by name. Reads are copies of the current state (units in the names)."""

    def __init__(self, fleet: Vehicles, index: int) -> None:
        self._fleet = fleet
        self._sim = fleet.sim
        self.index = index  #: row in every (N, ...) array
        self.name: str = self._sim.model.names[index]
        self.kind: str = self._sim.model.vehicles[index].kind  #: ``drone`` or ``car``
        self.is_drone = index < self._sim.model.n_drones

    def __repr__(self) -> str:
        p = self.pos_w
        return f"<Vehicle {self.name} ({self.kind}) at ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m>"

    # ------------------------------------------------------------------------------------------ state
    @property
    def pos_w(self) -> np.ndarray:
        """(3,) position, ENU world, m."""
        st = self._sim.state
        return (st.pos_w[self.index] if self.is_drone else st.car_pos_w[self._car]).copy()

    @property
    def vel_w(self) -> np.ndarray:
        """(3,) velocity, ENU world, m/s."""
        st = self._sim.state
        return (st.vel_w[self.index] if self.is_drone else st.car_vel_w[self._car]).copy()

    @property
    def quat_w(self) -> np.ndarray:
        """(4,) orientation, scalar-first (w, x, y, z), body to world."""
        st = self._sim.state
        return (st.quat_w[self.index] if self.is_drone else st.car_quat_w[self._car]).copy()

    @property
    def omega_b(self) -> np.ndarray:
        """(3,) body rates, FLU body, rad/s (drones; NaN for cars)."""
        return self._sim.state.omega_b[self.index].copy() if self.is_drone else np.full(3, math.nan)

    @property
    def speed(self) -> float:
        """|velocity|, m/s."""
        return float(np.linalg.norm(self.vel_w))

    @property
    def battery_pct(self) -> float:
        """State of charge, %."""
        st = self._sim.state
        return float((st.soc[self.index] if self.is_drone else st.car_soc[self._car]) * 100.0)

    @property
    def task(self) -> str:
        """Current task label (the ``task`` column of telemetry)."""
        st = self._sim.state
        return st.task_names[st.task[self.index]]

    @property
    def armed(self) -> bool:
        """Motors enabled (drones; False for cars)."""
        return bool(self._sim.state.armed[self.index]) if self.is_drone else False

    @property
    def target(self) -> np.ndarray:
        """(10,) this vehicle's row of ``state.target`` (a writable view; layout in the module docstring)."""
        return self._sim.state.target[self.index]

    @property
    def _car(self) -> int:
        return self.index - self._sim.model.n_drones

    # ------------------------------------------------------------------------------------------ moving
    def goto(
        self,
        pos: Sequence[float] | np.ndarray,
        *,
        speed: float | None = None,
        yaw_deg: float | None = None,
        tolerance_m: float = 0.5,
    ) -> Vehicle:
        """Fly to ``pos`` (x, y, z) ENU m, at ``speed`` m/s (default: as fast as the airframe allows),
        facing ``yaw_deg`` (default: keep). Returns self; poll :attr:`arrived` or use
        :meth:`Vehicles.run_until_arrived`.

        Raises ValueError for a car, a drone without a controller, or a bad position / speed.
        """
        if not self.is_drone:
            raise ValueError(f"{self.name} is a car: cars follow their road route; goto is for drones")
        st = self._sim.state
        if not st.controlled[self.index]:
            raise ValueError(
                f"{self.name} has no controller: add DronePIDControlled to its player's algorithmScripts"
            )
        goal = np.asarray(pos, dtype=float).reshape(-1)
        if goal.shape != (3,) or not np.isfinite(goal).all():
            raise ValueError(f"pos must be three finite numbers (x, y, z) in m, got {pos!r}")
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be > 0 m/s, got {speed!r}")
        if not tolerance_m > 0:
            raise ValueError(f"tolerance_m must be > 0, got {tolerance_m!r}")
        st.manual[self.index] = True
        st.target[self.index, 7:10] = 0.0  # no acceleration feed-forward left from a behaviour
        if yaw_deg is not None:
            st.target[self.index, 6] = math.radians(yaw_deg)
        start = self.pos_w if speed is not None else goal
        self._fleet._goals[self.index] = _Goal(goal, speed, float(tolerance_m), start.copy())
        st.target[self.index, 0:3] = start
        st.target[self.index, 3:6] = 0.0
        self._fleet._ensure_stage()
        return self

    def hold(self) -> Vehicle:
        """Stop where it is now (target = current position, no feed-forward velocity)."""
        return self.goto(self.pos_w)

    def release(self) -> None:
        """Hand the target back to the scripted behaviours (clears ``state.manual``)."""
        self._fleet._goals.pop(self.index, None)
        self._sim.state.manual[self.index] = False
        self._sim.state.target[self.index, 3:6] = 0.0

    @property
    def goal(self) -> np.ndarray | None:
        """(3,) goal of the last :meth:`goto`, m (None when none)."""
        g = self._fleet._goals.get(self.index)
        return None if g is None else g.pos.copy()

    @property
    def arrived(self) -> bool:
        """Within the goal's tolerance and slower than 0.5 m/s (False without a goal)."""
        g = self._fleet._goals.get(self.index)
        if g is None:
            return False
        return bool(np.linalg.norm(self.pos_w - g.pos) <= g.tol and self.speed < ARRIVE_SPEED)


class Vehicles(Mapping[str, Vehicle]):
    """Every vehicle of a run by name (drones then cars, fleet order): ``sim.vehicles["DRO001A"]``."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self._by_name = {n: Vehicle(self, i) for i, n in enumerate(sim.model.names)}
        self._goals: dict[int, _Goal] = {}
        self._stage = False

    def __getitem__(self, name: str) -> Vehicle:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no vehicle {name!r}; the vehicles are {', '.join(self._by_name)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_name)

    def __len__(self) -> int:
        return len(self._by_name)

    def run_until_arrived(self, names: Sequence[str] | None = None, timeout_s: float = 60.0) -> bool:
        """Step until every named vehicle (default: all with a goal) has arrived, or ``timeout_s`` of
        simulated time passed; returns whether they all arrived."""
        sim = self.sim
        which = (
            [self[n] for n in names]
            if names is not None
            else [v for v in self.values() if v.goal is not None]
        )
        end = sim.t + timeout_s
        step = max(1, round(0.1 / sim.dt))
        while not all(v.arrived for v in which):
            if sim.t >= end - 1e-9:
                return False
            sim.step(step)
        return True

    # ------------------------------------------------------------------------------------------ stage
    def _ensure_stage(self) -> None:
        if not self._stage:
            self.sim.fill("goto", self._step)  # right after the behaviours (skyemu.sim.tick)
            self._stage = True

    def _step(self) -> None:
        """Move every goal's carrot towards its goal at its speed (behaviour rate)."""
        st = self.sim.state
        dtb = self.sim.behavior_every * self.sim.dt
        for i, g in self._goals.items():
            if g.speed is None:
                st.target[i, 0:3] = g.pos
                continue
            d = g.pos - g.carrot
            dist = float(np.linalg.norm(d))
            hop = g.speed * dtb
            if dist <= hop:
                g.carrot = g.pos.copy()
                st.target[i, 3:6] = 0.0
            else:
                u = d / dist
                g.carrot = g.carrot + u * hop
                st.target[i, 3:6] = u * g.speed
            st.target[i, 0:3] = g.carrot
