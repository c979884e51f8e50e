"""The fused drone step: several filled core slots of the tick run in one compiled call.

The tick (:mod:`skyemu.sim.tick`) stays the contract: each slot keeps its name, place, rate and function, and
:attr:`Simulation.stage_names <skyemu.sim.simulation.Simulation.stage_names>` lists them as before. What
changes is how a run of *adjacent* slots that the core filled (and no extension replaced) is executed:
``arming, ledger, wind, control, rotors, physics, battery, guard`` — whichever of them are filled with the
core's own functions and sit next to each other in the tick — run as one call of :func:`drone_block`, which
executes exactly the same kernels in exactly the same order (bit-identical results), for one step or for
several consecutive steps when no other stage is due in between. A slot an extension takes over with
``Simulation.fill(..., replace=True)`` (e.g. the learning envs' ``control``) is a Python stage again and
splits the run into the blocks before and after it.

``physics`` is part of a block only for small fleets (:data:`FUSE_PHYSICS_MAX` drones): the block then calls
MuJoCo's C ``mj_step`` itself, through its address in ``libmujoco`` (the same library the ``mujoco`` bindings
use), which saves the binding's per-call overhead (≈ 0.8 µs per step). For larger fleets that overhead is
negligible and ``mj_step`` goes through the bindings, which turn a MuJoCo fatal error into a Python
exception (a fatal error in a direct call ends the process with MuJoCo's message instead).

Per-drone loops run on all cores (numba ``prange``) from :data:`PARALLEL_MIN` drones; each drone's arithmetic
is independent of the others, so results are the same with any number of threads.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import mujoco
import numba as nb
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic
from numba.np.numpy_support import carray

from skyemu.control.multirotor import cascade, cascade_par
from skyemu.dynamics.battery import OCV_SOC, battery_step, battery_step_par
from skyemu.dynamics.rotors import rotor_forces, rotor_forces_par
from skyemu.model.arrays import B_CUTOFF_SOC
from skyemu.sim.fastbook import arm, track

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation, Stage

# numba's OpenMP workers sleep between parallel regions instead of spinning: on a machine whose cores are
# shared with other jobs a spinning worker holds a core the main thread needs (measured at N = 1000 on the
# loaded 2-core VM: 2 threads took 14x the serial time with spinning workers, 0.65x with sleeping ones)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

#: bits of :func:`drone_block`'s ``bits``: which slots the block runs
ARMING, LEDGER, CONTROL, ROTORS, PHYSICS, BATTERY, GUARD = 1, 2, 4, 8, 16, 32, 64
#: status bits of :func:`drone_block`'s return value (low two bits; the rest is the steps done)
CUT, GUARD_FAIL = 1, 2
_MJ_STEP = mujoco.mj_step
_KERNELS = {"arm": arm, "track": track, "cascade": cascade, "rotor_forces": rotor_forces,
            "battery_step": battery_step}  # fmt: skip
FUSE_PHYSICS_MAX = 64  #: drones; up to this fleet size a block calls ``mj_step`` itself
#: drones; from this fleet size the per-drone kernels run on all cores. Measured on the 2-core VM
#: (docs/performance.md, "Both cores"): no gain at N = 1000 (1 thread 0.79, 2 threads 0.83 CPU µs per
#: drone-step), a hint of one at N = 10 000; so only very large fleets use it.
PARALLEL_MIN = 4096
MAX_CHUNK = 1000  #: steps; the longest run of steps one block call covers


def same_kernels(**fns: object) -> bool:
    """Whether each named function is the kernel a block calls (``mj_step``: the bindings' ``mujoco.mj_step``,
    whose C function a block calls directly, and that function's address is found)."""
    for name, fn in fns.items():
        if name == "mj_step":
            if fn is not _MJ_STEP or not mj_step_address():
                return False
        elif fn is not _KERNELS[name]:
            return False
    return True


def mj_step_address() -> int:
    """Address of MuJoCo's C ``mj_step`` in the ``libmujoco`` the bindings loaded; 0 when not found."""
    global _MJ_STEP_ADDRESS
    if _MJ_STEP_ADDRESS is None:
        _MJ_STEP_ADDRESS = 0
        libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
        if libs:
            try:
                lib = ctypes.CDLL(libs[-1])
                _MJ_STEP_ADDRESS = int(ctypes.cast(lib.mj_step, ctypes.c_void_p).value or 0)
            except (OSError, AttributeError):
                pass
    return _MJ_STEP_ADDRESS


_MJ_STEP_ADDRESS: int | None = None


def _call_ptr2_typer(typingctx, fn, a, b):  # type: ignore[no-untyped-def]
    """Call the C function ``void fn(void*, void*)`` at address ``fn`` with the addresses ``a``, ``b``."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [vp, vp])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], vp), builder.inttoptr(args[2], vp)])
        return context.get_dummy_value()

    return sig, codegen


_call_ptr2: Callable[[int, int, int], None] = intrinsic(_call_ptr2_typer)  # type: ignore[assignment]


@nb.njit(cache=True)
def _all_finite(a: np.ndarray) -> bool:
    """True when every element of ``a`` (any shape) is finite."""
    for x in a.ravel():  # noqa: SIM110  (a plain loop compiles to the fastest numba code)
        if not np.isfinite(x):
            return False
    return True


@nb.njit(cache=True)
def guard_ok(
    warn_number: np.ndarray,
    mj_total: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    thrust: np.ndarray,
    soc: np.ndarray,
    power: np.ndarray,
    target: np.ndarray,
) -> bool:
    """The guard's quick test (:class:`skyemu.sim.guard.FiniteGuard`) in one compiled call: no new MuJoCo
    warning since ``mj_total[0]`` (count of all kinds) and every value of the listed arrays finite. False
    sends the run to the guard's full check, which names the vehicle and quantity."""
    total = 0
    for w in range(warn_number.shape[0]):
        total += warn_number[w]
    if total != mj_total[0]:
        return False
    for a in (qpos, qvel, soc, power):
        if not _all_finite(a):
            return False
    return _all_finite(thrust) and _all_finite(target)


#: rows of the block's address table (:meth:`Block.table`): each array as (address, rows, columns)
(
    T_P, T_B, T_K, T_QPOS, T_QVEL, T_TARGET, T_PAYLOAD, T_ARMED, T_CONTROLLED, T_IN_CONTACT, T_CUT, T_MEM,
    T_THRUST_SP, T_OMEGA_ROTOR, T_THRUST, T_XFRC, T_AIR, T_V_IND, T_ENERGY, T_SOC, T_POWER, T_VOLTAGE, T_OCV,
    T_PREV, T_DIST, T_VMAX, T_WARN, T_MJ_TOTAL, T_FLOATS,
) = range(29)  # fmt: skip
N_ARRAYS = 29
#: rows of the table after the arrays: integers
T_RATES, T_FLAGS, T_MUJOCO = N_ARRAYS, N_ARRAYS + 1, N_ARRAYS + 2  # (every_c, every_b), (par, ground
N_TABLE = N_ARRAYS + 3  # effect), (mj_step address, mjModel*, mjData*); T_FLOATS: g, dt, arm distance, rest


def _voidptr_typer(typingctx, addr):  # type: ignore[no-untyped-def]
    """The integer ``addr`` as a ``void*`` (for ``numba.carray``)."""
    sig = types.voidptr(types.intp)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], context.get_value_type(types.voidptr))

    return sig, codegen


_voidptr: Callable[[int], Any] = intrinsic(_voidptr_typer)  # type: ignore[assignment]


@nb.njit(cache=True, inline="always")
def _f2(tab: np.ndarray, r: int) -> np.ndarray:
    """The float64 matrix of table row ``r``."""
    return carray(_voidptr(tab[r, 0]), (tab[r, 1], tab[r, 2]), np.float64)


@nb.njit(cache=True, inline="always")
def _f1(tab: np.ndarray, r: int) -> np.ndarray:
    """The float64 vector of table row ``r``."""
    return carray(_voidptr(tab[r, 0]), tab[r, 1], np.float64)


@nb.njit(cache=True, inline="always")
def _b1(tab: np.ndarray, r: int) -> np.ndarray:
    """The bool vector of table row ``r``."""
    return carray(_voidptr(tab[r, 0]), tab[r, 1], np.bool_)


@nb.njit(cache=True)
def drone_block(
    bits: int,
    k0: int,
    m: int,
    tab: np.ndarray,
) -> int:
    """Run the slots named by ``bits`` for steps ``k0 … k0 + m − 1``, each at its rate (control every
    ``every_c`` steps, arming / ledger / guard every ``every_b``), in the tick's order, with the same kernels
    and arguments as the separate stages of :class:`~skyemu.sim.simulation.Simulation`.

    The arrays come as an address table ``tab`` (N_TABLE, 3) int64 — (address, rows, columns) per ``T_*`` row,
    :meth:`Block.table` — so that the call costs one argument's dispatch instead of thirty. Stops after the
    step in which a battery reached its cut-off (``CUT``: its events are reported in Python) or the guard's
    quick test failed (``GUARD_FAIL``: the guard's full check runs in Python). Returns
    ``steps_done · 4 + status``. Shapes and units as in the kernels called (D drones)."""
    every_c, every_b = tab[T_RATES, 0], tab[T_RATES, 1]
    ground_effect = tab[T_FLAGS, 1] != 0
    mj_step, mj_m, mj_d = tab[T_MUJOCO, 0], tab[T_MUJOCO, 1], tab[T_MUJOCO, 2]
    fl = _f1(tab, T_FLOATS)
    g, dt, arm_distance, rest_speed = fl[0], fl[1], fl[2], fl[3]
    P, B, K = _f2(tab, T_P), _f2(tab, T_B), _f1(tab, T_K)
    nd = P.shape[0]
    qpos_all, qvel_all = _f1(tab, T_QPOS), _f1(tab, T_QVEL)
    qpos = qpos_all[: 7 * nd].reshape((nd, 7))
    qvel = qvel_all[: 6 * nd].reshape((nd, 6))
    pos, quat, vel, omega = qpos[:, 0:3], qpos[:, 3:7], qvel[:, 0:3], qvel[:, 3:6]
    target, payload = _f2(tab, T_TARGET), _f1(tab, T_PAYLOAD)
    armed, controlled, in_contact, cut = (
        _b1(tab, T_ARMED),
        _b1(tab, T_CONTROLLED),
        _b1(tab, T_IN_CONTACT),
        _b1(tab, T_CUT),
    )
    mem, thrust_sp, omega_rotor = _f2(tab, T_MEM), _f2(tab, T_THRUST_SP), _f2(tab, T_OMEGA_ROTOR)
    thrust, xfrc, air_w = _f2(tab, T_THRUST), _f2(tab, T_XFRC), _f2(tab, T_AIR)
    v_induced, energy, soc = _f1(tab, T_V_IND), _f1(tab, T_ENERGY), _f1(tab, T_SOC)
    power, voltage, ocv = _f1(tab, T_POWER), _f1(tab, T_VOLTAGE), _f1(tab, T_OCV)
    prev, dist, vmax = _f2(tab, T_PREV), _f1(tab, T_DIST), _f1(tab, T_VMAX)
    warn_number = carray(_voidptr(tab[T_WARN, 0]), (tab[T_WARN, 1], tab[T_WARN, 2]), np.int32)[:, 1]
    mj_total = carray(_voidptr(tab[T_MJ_TOTAL, 0]), tab[T_MJ_TOTAL, 1], np.int64)
    dtc = every_c * dt
    tgt = target[:nd]
    for s in range(m):
        j = k0 + s
        beh = j % every_b == 0
        if bits & ARMING and beh and nd > 0:
            arm(
                target,
                pos,
                vel,
                in_contact,
                soc,
                B,
                B_CUTOFF_SOC,
                cut,
                controlled,
                arm_distance,
                rest_speed,
                armed,
            )
        if bits & LEDGER and beh:
            track(pos, vel, 0, prev, dist, vmax)
        if bits & CONTROL and j % every_c == 0:
            cascade(P, K, g, dtc, pos, quat, vel, omega, tgt, payload, armed, mem, thrust_sp)
        if bits & ROTORS:
            rotor_forces(
                P, dt, thrust_sp, omega_rotor, pos, quat, vel, omega, air_w, ground_effect, thrust, xfrc
            )
        if bits & PHYSICS:
            _call_ptr2(mj_step, mj_m, mj_d)
        status = 0
        if bits & BATTERY:
            n_cut = battery_step(
                B,
                dt,
                thrust,
                omega_rotor,
                quat,
                vel,
                air_w,
                armed,
                v_induced,
                energy,
                soc,
                power,
                voltage,
                ocv,
            )
            if n_cut > 0:
                status |= CUT
        if (
            bits & GUARD
            and beh
            and not guard_ok(warn_number, mj_total, qpos_all, qvel_all, thrust, soc, power, target)
        ):
            status |= GUARD_FAIL
        if status:
            return (s + 1) * 4 + status
    return m * 4


class Block:
    """A run of adjacent core slots executed by :func:`drone_block` (built by the simulation's tick plan).

    Args:
        sim: the simulation. bits: the slots (``ARMING | … | GUARD``). stages: the stages it stands for.
    """

    def __init__(self, sim: Simulation, bits: int, stages: list[Stage]) -> None:
        from skyemu.sim.simulation import ARM_DISTANCE, REST_SPEED

        self.sim = sim
        self.bits = bits
        self.stages = stages
        self.names = [s.name for s in stages]
        self.every = [s.every for s in stages]
        self.physics = bool(bits & PHYSICS)
        self.par = sim.model.n_drones >= PARALLEL_MIN  #: per-drone kernels on all cores (:meth:`_run_par`)
        st = sim.state
        d = st.data
        nd = sim.model.n_drones
        if nd:
            assert st.pos_w.base is not None and d.qpos.flags.c_contiguous  # the views the table rebuilds
        # (array, rows, columns) per T_* row; the arrays are allocated once and written in place (never
        # rebound), so their addresses hold for the run; ``self.keep`` keeps them alive with the block
        arrays: list[np.ndarray] = [
            st.P, st.B, sim.gains, d.qpos, d.qvel, st.target, st.payload_kg, st.armed, st.controlled,
            sim.contacts.in_contact, sim._cut_reported, st.vel_int, st.thrust_sp, st.omega_rotor, st.thrust,
            st.xfrc, sim.wind.air_w, st.v_induced, st.energy_used_j, st.soc, st.power_watt, st.voltage_v,
            OCV_SOC, sim.ledger._prev, sim.ledger.distance_m, sim.ledger.max_speed, d.warning.number,
            sim.guard.mj_total, np.array([float(sim.g), float(sim.dt), ARM_DISTANCE, REST_SPEED]),
        ]  # fmt: skip
        assert len(arrays) == N_ARRAYS
        tab = np.zeros((N_TABLE, 3), dtype=np.int64)
        for r, a in enumerate(arrays):
            if r == T_WARN:  # int32 view of (lastinfo, number) records: the table holds the records
                base = a.base if a.base is not None else a
                assert a.strides[0] == 8 and a.dtype == np.int32
                tab[r] = (a.ctypes.data - 4, a.shape[0], 2)
                self.warn_base = base
                continue
            assert a.flags.c_contiguous, r
            tab[r] = (a.ctypes.data, a.shape[0], a.shape[1] if a.ndim > 1 else 1)
        self.keep = arrays
        self.table = tab
        tab[T_RATES] = (sim.control_every, sim.behavior_every, 0)
        tab[T_FLAGS] = (nd >= PARALLEL_MIN, bool(sim.ground_effect), 0)
        tab[T_MUJOCO] = (mj_step_address() if self.physics else 0, sim.model.mj._address, d._address)
        self.args = (tab,)

    def _run_par(self, k0: int, m: int) -> int:
        """:func:`drone_block` for large fleets, with the per-drone kernels on all cores: the same kernels in
        the same order, called from here (a cached compiled caller of ``parallel=True`` kernels is not safe
        to reload from numba's cache; at this fleet size the calls' dispatch is negligible)."""
        sim, st, bits = self.sim, self.sim.state, self.bits
        ce, be, dt, g = sim.control_every, sim.behavior_every, sim.dt, sim.g
        air, gd = sim.wind.air_w, st.data
        for s in range(m):
            j = k0 + s
            beh = j % be == 0
            if bits & ARMING and beh:
                sim._stage_arming()
            if bits & LEDGER and beh:
                track(st.pos_w, st.vel_w, 0, sim.ledger._prev, sim.ledger.distance_m, sim.ledger.max_speed)
            if bits & CONTROL and j % ce == 0:
                nd = sim.model.n_drones
                cascade_par(st.P, sim.gains, g, ce * dt, st.pos_w, st.quat_w, st.vel_w, st.omega_b,
                            st.target[:nd], st.payload_kg, st.armed, st.vel_int, st.thrust_sp)  # fmt: skip
            if bits & ROTORS:
                rotor_forces_par(st.P, dt, st.thrust_sp, st.omega_rotor, st.pos_w, st.quat_w, st.vel_w,
                                 st.omega_b, air, sim.ground_effect, st.thrust, st.xfrc)  # fmt: skip
            if bits & PHYSICS:
                mujoco.mj_step(sim.model.mj, gd)
            status = 0
            if bits & BATTERY and battery_step_par(
                st.B, dt, st.thrust, st.omega_rotor, st.quat_w, st.vel_w, air, st.armed, st.v_induced,
                st.energy_used_j, st.soc, st.power_watt, st.voltage_v, OCV_SOC,
            ):  # fmt: skip
                status |= CUT
            if (
                bits & GUARD
                and beh
                and not guard_ok(
                    gd.warning.number,
                    sim.guard.mj_total,
                    gd.qpos,
                    gd.qvel,
                    st.thrust,
                    st.soc,
                    st.power_watt,
                    st.target,
                )
            ):
                status |= GUARD_FAIL
            if status:
                return (s + 1) * 4 + status
        return m * 4

    def due(self, k: int) -> bool:
        """Whether any of the block's slots runs at step ``k``."""
        return any(k % e == 0 for e in self.every)

    def __call__(self) -> None:
        """Run the block for the current step (``sim.k``)."""
        self.run(self.sim.k, 1)

    def run(self, k: int, m: int) -> None:
        """Run the block for steps ``k … k + m − 1`` (time advances with them when it holds ``physics``);
        reports battery cut-offs and runs the guard's full check in between, as the separate stages do."""
        sim = self.sim
        bits, args, physics = self.bits, self.args, self.physics
        while m > 0:
            r = self._run_par(k, m) if self.par else drone_block(bits, k, m, *args)
            done = r >> 2
            if physics:
                sim.t = (k + done) * sim.dt
            if r & 3:
                sim.k = k + done - 1  # the step whose battery / guard asks for Python
                if r & CUT:
                    sim._report_cutoffs()
                if r & GUARD_FAIL:
                    sim.guard.check()  # raises NonFiniteStateError, or notes a harmless MuJoCo warning
            k += done
            m -= done
