"""The non-finite guard: a run whose state becomes NaN or infinite stops with an error naming the vehicle,
the quantity and the time, before anything non-finite reaches telemetry, the network or ``summary.json``.

It also stops a run when MuJoCo reports an unstable step (``mjWARN_BADQACC`` and friends: MuJoCo then resets
the state by itself, which would silently teleport every vehicle back to its start).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

_MJ_WARNINGS = {
    mujoco.mjtWarning.mjWARN_BADQACC: "acceleration",
    mujoco.mjtWarning.mjWARN_BADQVEL: "velocity",
    mujoco.mjtWarning.mjWARN_BADQPOS: "position",
}


class NonFiniteStateError(RuntimeError):
    """The simulated state became NaN / infinite (or MuJoCo found it unstable).

    Attributes:
        vehicle: name of the first vehicle concerned ('' when MuJoCo cannot say).
        quantity: what went non-finite, e.g. ``position z`` or ``battery state of charge``.
        t: simulation time of the detection, s.
    """

    def __init__(self, vehicle: str, quantity: str, t: float, value: float | None = None) -> None:
        self.vehicle, self.quantity, self.t = vehicle, quantity, t
        who = f"{vehicle}: " if vehicle else ""
        got = f" ({value})" if value is not None else ""
        super().__init__(
            f"{who}{quantity} is not finite{got} at t = {t:.3f} s; the run stopped. The scenario asks for "
            "something the physics cannot do (check masses, thrust, drag, gravity, positions and timestep)"
        )


class FiniteGuard:
    """Checks a simulation's state arrays; call :meth:`check` as a stage (every physics step is cheap:
    a handful of ``isfinite`` reductions over (N, 3) arrays)."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        st = sim.state
        nd = sim.model.n_drones
        self.names = list(sim.model.names)
        #: (label, array of shape (rows, ...), first row's vehicle index)
        self.arrays: list[tuple[str, np.ndarray, int]] = [
            ("position", st.pos_w, 0),
            ("attitude quaternion", st.quat_w, 0),
            ("velocity", st.vel_w, 0),
            ("body rate", st.omega_b, 0),
            ("rotor speed", st.omega_rotor, 0),
            ("rotor thrust", st.thrust, 0),
            ("battery state of charge", st.soc, 0),
            ("electrical power", st.power_w, 0),
            ("energy used", st.energy_used_j, 0),
            ("target", st.target, 0),
        ]
        if sim.model.n > nd:
            self.arrays += [
                ("position", st.car_pos_w, nd),
                ("velocity", st.car_vel_w, nd),
                ("battery state of charge", st.car_soc, nd),
            ]
        self._mj_seen = {w: 0 for w in _MJ_WARNINGS}
        d = st.data
        #: the few arrays every quantity above derives from or lands in: checked first, cheaply
        self.quick = [a for a in (d.qpos, d.qvel, st.thrust, st.soc, st.power_w, st.target) if a.size]
        if sim.model.n > nd:
            self.quick += [st.car_pos_w, st.car_soc]
        self._warnings = d.warning
        #: (1,) MuJoCo warnings of every kind seen so far (an array: the fused block reads it too)
        self.mj_total = np.array([int(d.warning.number.sum())], dtype=np.int64)

    def check(self) -> None:
        """Raise :class:`NonFiniteStateError` at a new MuJoCo instability (the root cause: MuJoCo then
        resets the state) or the first non-finite value."""
        warnings = self._warnings
        total = int(warnings.number.sum())
        if total == self.mj_total[0] and math.isfinite(sum(float(a.sum()) for a in self.quick)):
            return  # the common case: one sum per array (a NaN or inf anywhere makes the sum non-finite)
        self.mj_total[0] = total
        t = self.sim.t
        for w, what in _MJ_WARNINGS.items():
            n = int(warnings[w].number)
            if n > self._mj_seen[w]:
                self._mj_seen[w] = n
                name = self._dof_vehicle(int(warnings[w].lastinfo))
                raise NonFiniteStateError(name, f"{what} (MuJoCo found the step unstable and reset it)", t)
        for label, arr, row0 in self.arrays:
            if arr.size and not np.isfinite(arr).all():
                self._raise(label, arr, row0, t)
        for a in self.quick:  # not a vehicle's quantity: a package body (MuJoCo state beyond the vehicles)
            if not np.isfinite(a).all():
                raise NonFiniteStateError("", "the state of a package body", t)

    def _dof_vehicle(self, dof: int) -> str:
        """Name of the vehicle owning MuJoCo degree of freedom ``dof`` ('' if none)."""
        mj = self.sim.model.mj
        if not 0 <= dof < mj.nv:
            return ""
        body = int(mj.dof_bodyid[dof])
        i = body - int(getattr(self.sim.model, "drone_body0", 1))
        return self.names[i] if 0 <= i < self.sim.model.n_drones else ""

    def _raise(self, label: str, arr: np.ndarray, row0: int, t: float) -> None:
        bad = ~np.isfinite(arr.reshape(arr.shape[0], -1))
        row, col = (int(x) for x in np.argwhere(bad)[0])
        idx = row0 + row
        name = self.names[idx] if idx < len(self.names) else f"vehicle {idx}"
        axis = "xyz"[col] if arr.ndim == 2 and arr.shape[1] == 3 else (str(col) if arr.ndim == 2 else "")
        quantity = f"{label} {axis}".strip()
        raise NonFiniteStateError(name, quantity, t, float(arr.reshape(arr.shape[0], -1)[row, col]))


def validate_overrides(seed: int | None, duration: float | None) -> None:
    """Refuse a seed or duration override that the scenario schema would refuse (``ValueError``)."""
    from skyemu.scenario.limits import SEED_MAX, TIME_S

    if seed is not None and not (isinstance(seed, int) and 0 <= seed <= SEED_MAX):
        raise ValueError(f"seed must be an integer from 0 to {SEED_MAX} (got {seed!r})")
    if duration is not None and not (math.isfinite(duration) and 0 < duration <= TIME_S):
        raise ValueError(f"duration must be a finite number > 0 and ≤ {TIME_S:g} s (got {duration!r})")


def run_status(sim: Simulation) -> dict[str, object]:
    """``status`` (and ``error``) of a closing run for ``summary.json`` and ``status.json``:
    ``failed`` (an error stopped it), ``interrupted`` (a signal / Ctrl-C), ``completed`` (reached its
    duration) or ``stopped`` (closed earlier from the Python API)."""
    if sim.failure is not None:
        return {"status": "failed", "error": sim.failure}
    if sim.interrupted:
        return {"status": "interrupted"}
    if sim.t >= sim.duration - 1e-9:
        return {"status": "completed"}
    return {"status": "stopped"}
