"""The run loop: a fixed physics step and the tick declared in :mod:`skyemu.sim.tick`.

Each physics step runs the filled slots of :data:`~skyemu.sim.tick.TICK` whose period divides the step
counter, in this order (slot — rate — filled by)::

    telemetry       telemetryRate  core       telemetry rows at t = k·dt (with a run folder; last at close)
    contacts        behaviorRate   core       MuJoCo contacts -> in_contact, collision events
    behaviors       behaviorRate   core       behaviours move targets, change tasks
    goto            behaviorRate   vehicles   goals of sim.vehicles[name].goto (Python API)
    viewer_input    behaviorRate   viewer     keyboard / gizmo targets of manual vehicles
    logistics       10 Hz          logistics  the logistics centre: queue, assignment, packages
    arming          behaviorRate   core       the one writer of ``armed`` (battery cut-off also clears it)
    ledger          behaviorRate   core       distance flown, maximum speed
    wind            controlRate    core       wind and turbulence
    control         controlRate    core       cascaded controller -> rotor thrust set-points
    ground_control  controlRate    ground     car speed / steering controllers
    rotors          every step     core       motor lag, thrust, drag, wind -> xfrc_applied
    ground_vehicles every step     ground     kinematic bicycle model and car battery
    physics         every step     core       mj_step; t advances
    battery         every step     core       drone battery, cut-off events
    guard           behaviorRate   core       stop the run at the first NaN / inf or unstable MuJoCo step
    navigation      every step     navigation IMU, GNSS, barometer, magnetometer (each at its rate)
    sensors         every step     sensors    due LiDAR scans (each at its scan rate)
    mavlink         mavlink.rate   mavlink    PX4-compatible MAVLink endpoints
    network         every step     network    link state at tickRate, due datagrams
    missions_log    1 Hz           logistics  missions.csv rows
    pacing          behaviorRate   core       sleep to keep speed x real time (when paced)
    viewer          its rate       viewer     display frame (non-blocking)

Unfilled slots are left out: :attr:`Simulation.stage_names` of the first scenario is
``telemetry, contacts, behaviors, arming, ledger, wind, control, rotors, physics, battery, guard,
sensors, pacing`` when recording
(``tests/unit/test_tick.py`` pins the list of every shipped scenario). Extensions fill slots with
:meth:`Simulation.fill` and find each other with :meth:`Simulation.extension` (contracts in
:mod:`skyemu.ext.contracts`).

Adjacent slots that the core filled with its own functions run as one compiled call (:mod:`skyemu.sim.fused`:
same kernels, same order, bit-identical state; ``sim.fuse = False`` runs every stage as its own call).
"""

from __future__ import annotations

import concurrent.futures.thread  # noqa: F401  (pyarrow imports it on its first write: too late at exit)
import contextlib
import datetime as dt_
import math
import warnings
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import mujoco
import numpy as np

from skyemu import behaviors, provenance
from skyemu.control.multirotor import cascade, default_gains
from skyemu.dynamics.battery import OCV_SOC, battery_step
from skyemu.dynamics.rotors import rotor_forces
from skyemu.dynamics.wind import Wind
from skyemu.model.arrays import B_CUTOFF_SOC
from skyemu.model.world import WorldModel, compile_world
from skyemu.scenario.schema import Scenario
from skyemu.sim import fused
from skyemu.sim.clock import Pacer
from skyemu.sim.contacts import ContactMonitor
from skyemu.sim.durable import atomic_write_json
from skyemu.sim.extensions import Extension, factories
from skyemu.sim.fastbook import arm
from skyemu.sim.ground import GroundVehicles
from skyemu.sim.guard import FiniteGuard, run_status, validate_overrides
from skyemu.sim.ledger import Ledger
from skyemu.sim.recorder import Recorder
from skyemu.sim.seeds import seed_sequence
from skyemu.sim.signals import deferred
from skyemu.sim.state import WorldState
from skyemu.sim.tick import TICK, Slot, slot

T = TypeVar("T")

if TYPE_CHECKING:
    from skyemu.sim.vehicles import Vehicles

_NOOP_UPDATE = behaviors.Behavior.update  #: the base class's update (does nothing)
ARM_DISTANCE = 0.25  #: m; a grounded drone arms when its target is farther than this
REST_SPEED = 0.3  #: m/s; a grounded drone slower than this with a near target disarms


@dataclass
class Stage:
    """A named step of the tick, run every ``every`` physics steps (``slot``: its declaration, None for a
    stage added with the deprecated :meth:`Simulation.add_stage`)."""

    name: str
    every: int
    fn: Callable[[], None]
    slot: Slot | None = None


class Simulation:
    """A run of a scenario.

    Args:
        scenario: a scenario (:func:`skyemu.load`); a file path, a dict or an unresolved
            :class:`Scenario` (e.g. from ``Scenario.model_validate``) is resolved and checked here.
        out_dir: run folder; default ``<outputs.dir>/<name>-<UTC timestamp>``; unused without ``record``.
            It must be new or empty (as for the CLI) unless ``overwrite`` (an old run folder is emptied).
        record: write the run folder (telemetry, events, summary).
        realtime: pace to the wall clock (``speed`` × real time).
        seed, duration: override the scenario's.
        options: run options for extensions (e.g. ``{"network": "sim", "viewer": {"port": 8080}}``), from the
            CLI; an extension reads what concerns it from :attr:`options`.

    Use :meth:`step` / :meth:`run`, read :attr:`state` (arrays), :attr:`vehicles` (by name) and
    :attr:`events`, then :meth:`close` (or use the simulation as a context manager). ``run(until=…)`` may be
    called repeatedly: each call continues from where the last stopped and keeps recording; reaching the
    scenario's duration (or :meth:`close`) finalises the folder. Interrupting :meth:`run` (Ctrl-C)
    finalises the folder too. A simulation left open is closed at interpreter exit.
    """

    def __init__(
        self,
        scenario: Scenario | str | Path | dict[str, Any],
        *,
        out_dir: str | Path | None = None,
        record: bool = True,
        realtime: bool = False,
        speed: float = 1.0,
        seed: int | None = None,
        duration: float | None = None,
        model: WorldModel | None = None,
        options: dict[str, Any] | None = None,
        overwrite: bool = False,
    ) -> None:
        validate_overrides(seed, duration)
        if not (isinstance(scenario, Scenario) and scenario.world is not None and scenario.spawn is not None):
            from skyemu.scenario.source import as_scenario

            scenario = as_scenario(scenario)
        self.overwrite = overwrite
        updates: dict[str, Any] = {}
        if seed is not None:
            updates["seed"] = seed
        if duration is not None:
            updates["duration"] = duration
        self.scenario = scenario.model_copy(update=updates) if updates else scenario
        scn = self.scenario
        self.options: dict[str, Any] = dict(options or {})
        self.provenance = provenance.begin(self.options)  # start time; command, overrides from options
        self.model = model if model is not None else compile_world(scn)
        self.state = WorldState(self.model)
        ph = scn.physics
        self.dt = ph.timestep
        self.g = ph.gravity
        self.t = 0.0
        self.k = 0
        self.duration = scn.duration
        self.gains = default_gains()
        self.events: list[dict[str, Any]] = []
        nd = self.model.n_drones
        w = ph.wind
        self.wind = Wind(nd, w.velocity, w.turbulence.intensity, w.turbulence.timeScale, self.rng("wind"))
        self.ground_effect = ph.groundEffect
        self._cut_reported = np.zeros(nd, dtype=np.bool_)
        self.ledger = Ledger(self.state)
        self.contacts = ContactMonitor(self.state, self.emit)
        self.closed = False
        self.interrupted = False
        self.failure: str | None = None  #: why the run stopped early (an error), None if it did not
        self._plan: dict[int, tuple] | None = None  # the tick plan (see _plan_entry); None: rebuild
        #: run adjacent core slots as one compiled call (:mod:`skyemu.sim.fused`; identical results). False:
        #: every stage runs as its own Python call (the reference the tests compare against)
        self.fuse = True
        self.pacer = Pacer(1.0 / ph.behaviorRate, speed) if realtime else None
        self.recorder: Recorder | None = None
        self.extensions: list[Extension] = []
        self.stages: list[Stage] = []
        self._filled: dict[str, Stage] = {}
        self._added: list[tuple[str | None, Stage]] = []  # (after, stage) of add_stage
        self._atexit: weakref.finalize | None = None
        self._vehicles: Any = None
        try:
            self._setup(scn, out_dir, record)
        except BaseException:
            self._abort_setup()
            raise
        self.emit("run_start", scenario=scn.name, seed=scn.seed, vehicles=self.model.names)

    # ----------------------------------------------------------------------------------------- set-up
    def _setup(self, scn: Scenario, out_dir: str | Path | None, record: bool) -> None:
        """Run folder, behaviours, stages and extensions (undone by :meth:`_abort_setup` on failure)."""
        ph = scn.physics
        if record:
            self.run_dir = Path(out_dir) if out_dir else _default_dir(scn)
            self.recorder = Recorder(
                self.run_dir,
                self.state,
                scn.model_dump(mode="json"),
                ph.telemetryRate,
                scn.outputs.flushInterval,
                overwrite=self.overwrite,
            )
        else:
            self.run_dir = None
        self.control_every = self.every(ph.controlRate)
        self.behavior_every = self.every(ph.behaviorRate)
        self.telemetry_every = self.every(ph.telemetryRate)
        self.behaviors = self._make_behaviors()
        self.fill("contacts", self._stage_contacts)
        self.fill("behaviors", self._stage_behaviors)
        self.fill("arming", self._stage_arming)
        self.fill("ledger", self.ledger.track)
        self.fill("wind", self._stage_wind)
        self.fill("control", self._stage_control)
        self.fill("rotors", self._stage_rotors)
        self.fill("physics", self._stage_physics)
        self.fill("battery", self._stage_battery)
        self.guard = FiniteGuard(self)  # no NaN / inf past this point (skyemu.sim.guard)
        self.fill("guard", self.guard.check)
        if self.recorder is not None:
            self.fill("telemetry", self._stage_telemetry)  # first: rows hold the state at t = k·dt
        self.fill("pacing", self._stage_pacing)
        if self.model.n > self.model.n_drones:
            self.extensions.append(GroundVehicles(self))
        for factory in factories():
            ext = factory(self)
            if ext is not None:
                self.extensions.append(ext)
        for b in self.behaviors:
            b.start()
        for ext in self.extensions:
            ext.start()

    def _abort_setup(self) -> None:
        """Undo a failed set-up: close the extensions made so far, remove the run folder this run made."""
        for ext in reversed(self.extensions):
            with contextlib.suppress(Exception):
                ext.close()
        if self.recorder is not None:
            self.recorder.abort()

    @property
    def pacer(self) -> Pacer | None:
        """The wall-clock pacer (None: the run goes as fast as it can); settable (the viewer does)."""
        return self._pacer

    @pacer.setter
    def pacer(self, value: Pacer | None) -> None:
        self._pacer = value
        self._plan = None  # the pacing stage starts or stops doing something

    @property
    def fuse(self) -> bool:
        """Whether adjacent core slots run as one compiled call (:mod:`skyemu.sim.fused`)."""
        return self._fuse

    @fuse.setter
    def fuse(self, value: bool) -> None:
        self._fuse = bool(value)
        self._plan = None

    def every(self, rate_hz: float) -> int:
        """Period in physics steps of a stage running at ``rate_hz`` (at least 1)."""
        return max(1, round(1.0 / (rate_hz * self.dt)))

    _every = every  # the name extensions used before

    def rng(self, stream: str) -> np.random.Generator:
        """A new generator on the named random stream of this run (:mod:`skyemu.sim.seeds`)."""
        return np.random.default_rng(self.seed_sequence(stream))

    def seed_sequence(self, stream: str) -> np.random.SeedSequence:
        """The seed sequence of the named random stream of this run (:mod:`skyemu.sim.seeds`)."""
        return seed_sequence(self.scenario.seed, stream)

    def _make_behaviors(self) -> list[behaviors.Behavior]:
        """One behaviour object per (player, behaviour class): a class registered under several of the
        names a player lists (the original's split scripts) is created once."""
        out: list[behaviors.Behavior] = []
        vehicle_player = np.array([v.player for v in self.model.vehicles])
        for pi, player in enumerate(self.scenario.players):
            idx = np.nonzero(vehicle_player == pi)[0]
            if idx.size == 0:
                continue
            made: set[type] = set()
            for name in player.algorithmScripts:
                cls = behaviors.get(name)
                if cls is not None and cls not in made:
                    made.add(cls)
                    out.append(cls(self, idx, player, name))
        return out

    # ------------------------------------------------------------------------------------ extensions
    def extension(self, kind: type[T]) -> T | None:
        """The first extension of this run that is a ``kind`` (a class or a ``runtime_checkable``
        contract of :mod:`skyemu.ext.contracts`), None if there is none."""
        for ext in self.extensions:
            if isinstance(ext, kind):
                return ext
        return None

    def ensure_paced(self, speed: float = 1.0) -> Pacer:
        """Pace the run to the wall clock (``speed`` × real time) unless it already is; the pacer."""
        if self.pacer is None:
            self.pacer = Pacer(1.0 / self.scenario.physics.behaviorRate, speed)
        return self.pacer

    # ------------------------------------------------------------------------------------ the tick
    def fill(
        self, name: str, fn: Callable[[], None], rate_hz: float | None = None, *, replace: bool = False
    ) -> Stage:
        """Fill tick slot ``name`` (:data:`~skyemu.sim.tick.TICK`) with ``fn()``. Slots of rate ``own`` run
        at ``rate_hz`` (default: every step); the others at their declared rate (``rate_hz`` must be None).
        A slot takes one function; ValueError for an unknown or already filled slot, unless ``replace``:
        then ``fn`` takes the slot over (same name, place and rate; the previous function no longer runs),
        e.g. the learning envs' low-level action modes fill the core's ``control`` slot with their own
        rate-loop kernels."""
        s = slot(name)
        if name in self._filled and not replace:
            raise ValueError(f"tick slot {name!r} is already filled (pass replace=True to take it over)")
        if s.rate == "own":
            every = 1 if rate_hz is None else self.every(rate_hz)
        elif rate_hz is not None:
            raise ValueError(f"tick slot {name!r} runs at the {s.rate} rate; do not pass rate_hz")
        else:
            every = {
                "step": 1,
                "control": self.control_every,
                "behavior": self.behavior_every,
                "telemetry": self.telemetry_every,
            }[s.rate]
        stage = Stage(name, every, fn, s)
        self._filled[name] = stage
        self._rebuild()
        return stage

    def add_stage(
        self, name: str, fn: Callable[[], None], rate_hz: float | None = None, after: str | None = None
    ) -> Stage:
        """Deprecated: fill a slot of :data:`~skyemu.sim.tick.TICK` with :meth:`fill` instead.

        Adds a stage running ``fn()`` at ``rate_hz`` (default every step) after the stage ``after``
        (default: at the end); ValueError naming the stages when ``after`` is none of them."""
        warnings.warn(
            "Simulation.add_stage is deprecated: fill a tick slot with Simulation.fill (skyemu.sim.tick)",
            DeprecationWarning,
            stacklevel=2,
        )
        if after is not None and after not in self.stage_names:
            raise ValueError(
                f"add_stage({name!r}, after={after!r}): there is no stage {after!r}; "
                f"the stages are: {', '.join(self.stage_names)}"
            )
        stage = Stage(name, 1 if rate_hz is None else self.every(rate_hz), fn)
        self._added.append((after, stage))
        self._rebuild()
        return stage

    def _rebuild(self) -> None:
        stages = [self._filled[s.name] for s in TICK if s.name in self._filled]
        for after, stage in self._added:
            if after is None:
                stages.append(stage)
            else:
                pos = next(i for i, s in enumerate(stages) if s.name == after)
                stages.insert(pos + 1, stage)
        self.stages = stages
        self._plan = None

    @property
    def stage_names(self) -> list[str]:
        """Names of the stages of the tick, in execution order."""
        return [s.name for s in self.stages]

    # ---------------------------------------------------------------------------------------- stages
    def _stage_contacts(self) -> None:
        self.contacts.update(self.t)

    def _stage_behaviors(self) -> None:
        dtb = self.behavior_every * self.dt
        manual = self.state.manual
        anyone = np.count_nonzero(manual) > 0  # behaviours do not write ``manual``: once per call (and
        # count_nonzero costs a quarter of .any() on a small array)
        t = self.t
        for b in self.behaviors:
            if not (anyone and b.moves_target):
                if type(b).update is not _NOOP_UPDATE:  # e.g. DronePIDControlled: nothing to do per tick
                    b.update(t, dtb)
                continue
            own = manual[b.idx]
            if own.all():
                continue
            rows = b.idx[own]
            kept = self.state.target[rows].copy()  # a person drives these targets: keep them
            b.update(self.t, dtb)
            self.state.target[rows] = kept

    def _stage_arming(self) -> None:
        """Arm controlled drones whose target is away or that fly; disarm those resting near their target."""
        st = self.state
        nd = self.model.n_drones
        if nd == 0:
            return
        arm(
            st.target,
            st.pos_w,
            st.vel_w,
            self.contacts.in_contact,
            st.soc,
            st.B,
            B_CUTOFF_SOC,
            self._cut_reported,
            st.controlled,
            ARM_DISTANCE,
            REST_SPEED,
            st.armed,
        )

    _arming = _stage_arming

    def _stage_wind(self) -> None:
        self.wind.step(self.control_every * self.dt)

    def _stage_pacing(self) -> None:
        if self.pacer is not None:
            self.pacer.pace(self.t)

    def _stage_control(self) -> None:
        st = self.state
        nd = self.model.n_drones
        dtc = self.control_every * self.dt
        cascade(
            st.P,
            self.gains,
            self.g,
            dtc,
            st.pos_w,
            st.quat_w,
            st.vel_w,
            st.omega_b,
            st.target[:nd],
            st.payload_kg,
            st.armed,
            st.vel_int,
            st.thrust_sp,
        )

    def _stage_rotors(self) -> None:
        st = self.state
        rotor_forces(
            st.P,
            self.dt,
            st.thrust_sp,
            st.omega_rotor,
            st.pos_w,
            st.quat_w,
            st.vel_w,
            st.omega_b,
            self.wind.air_w,
            self.ground_effect,
            st.thrust,
            st.xfrc,
        )

    def _stage_physics(self) -> None:
        mujoco.mj_step(self.model.mj, self.state.data)
        self.t = (self.k + 1) * self.dt

    def _stage_battery(self) -> None:
        st = self.state
        cut = battery_step(
            st.B,
            self.dt,
            st.thrust,
            st.omega_rotor,
            st.quat_w,
            st.vel_w,
            self.wind.air_w,
            st.armed,
            st.v_induced,
            st.energy_used_j,
            st.soc,
            st.power_watt,
            st.voltage_v,
            OCV_SOC,
        )
        if cut:
            self._report_cutoffs()

    def _report_cutoffs(self) -> None:
        """Events for the drones whose battery reached its cut-off since the last report."""
        st = self.state
        newly = (st.soc <= st.B[:, B_CUTOFF_SOC]) & ~self._cut_reported
        self._cut_reported |= newly
        for i in np.nonzero(newly)[0]:
            self.emit(
                "battery_cutoff",
                vehicle=self.model.names[i],
                soc_pct=float(st.soc[i] * 100),
                pos=[round(float(x), 3) for x in st.pos_w[i]],
            )

    def _stage_telemetry(self) -> None:
        assert self.recorder is not None
        self.guard.check()
        extra: dict[str, np.ndarray] = {}
        for ext in self.extensions:
            extra.update(ext.telemetry_columns())
        self.recorder.telemetry(self.t, extra)

    # -------------------------------------------------------------------------------------- stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps (stages before ``physics`` see time t, those after see t + dt).

        Each step runs the due stages in the tick's order; adjacent core slots run as one compiled call, for
        several steps at once when nothing else is due in between (:mod:`skyemu.sim.fused`)."""
        while n > 0:
            k = self.k
            pre, block, m, post = self._plan_entry(k)
            for f in pre:
                f()
            if block is not None:
                if m > n:  # a shorter run of the chunk: its last step has no stage after the block
                    m, post = n, ()
                block.run(k, m)
                if post:
                    self.k = k + m - 1
                    for f in post:
                        f()
            self.k = k + m
            n -= m

    # ------------------------------------------------------------------------------------ tick plan
    def _plan_entry(
        self, k: int
    ) -> tuple[tuple[Callable[[], None], ...], Any, int, tuple[Callable[[], None], ...]]:
        """What step ``k`` runs: ``(pre, block, m, post)`` — the due stages before the fused block, the block
        (run for steps k … k + m − 1; None: ``pre`` is the whole step and m = 1) and the due stages after it
        in step k + m − 1. Entries are cached by phase (k modulo the least common multiple of the periods)."""
        plan = self._plan
        if plan is None:
            plan = self._make_plan()
        period = self._plan_period
        if period:
            e = plan.get(k % period)
            if e is None:
                e = plan[k % period] = self._make_entry(k)
            return e
        return self._make_entry(k)

    def _make_plan(self) -> dict[int, tuple]:
        """Group the stages into Python stages and fused blocks (:class:`skyemu.sim.fused.Block`)."""
        fusable = self._fusable() if self._fuse else {}
        items: list[Any] = []
        run: list[tuple[int, Stage]] = []

        def flush() -> None:
            if run:
                items.append(fused.Block(self, sum(b for b, _ in run), [st for _, st in run]))
                run.clear()

        for s in self.stages:
            if self._noop(s):
                continue
            core = fusable.get(s.name)
            if core is not None and s.fn == core[1]:
                run.append((core[0], s))
            else:
                flush()
                items.append(s)
        flush()
        periods = [e for it in items for e in (it.every if isinstance(it, fused.Block) else [it.every])]
        period = math.lcm(*periods) if periods else 1
        self._plan_items = items
        self._plan_period = period if period <= 100_000 else 0
        self._plan = {}
        return self._plan

    def _fusable(self) -> dict[str, tuple[int, Callable[[], None]]]:
        """Slots that a fused block may run: name -> (bit, the core's function that fills it). A slot whose
        kernel was swapped for another function (a test's monkeypatch of this module's ``battery_step``,
        say) is not: its Python stage calls what is there."""
        from skyemu.sim import ledger as ledger_module

        same = fused.same_kernels
        out: dict[str, tuple[int, Callable[[], None]]] = {}

        def core(slot_name: str, bit: int, method: str, kernels: bool) -> None:
            fn = getattr(type(self), method)
            if kernels and fn is _CORE_STAGES.get(method):  # not overridden or patched
                out[slot_name] = (bit, getattr(self, method))

        core("arming", fused.ARMING, "_stage_arming", same(arm=arm))
        core("control", fused.CONTROL, "_stage_control", same(cascade=cascade))
        core("rotors", fused.ROTORS, "_stage_rotors", same(rotor_forces=rotor_forces))
        core("battery", fused.BATTERY, "_stage_battery", same(battery_step=battery_step))
        small = self.model.n_drones <= fused.FUSE_PHYSICS_MAX
        core("physics", fused.PHYSICS, "_stage_physics", small and same(mj_step=mujoco.mj_step))
        if self.model.n == self.model.n_drones:  # the ledger and guard of cars stay in Python
            if same(track=ledger_module.track) and type(self.ledger).track is _LEDGER_TRACK:
                out["ledger"] = (fused.LEDGER, self.ledger.track)
            if type(self.guard).check is _GUARD_CHECK:
                out["guard"] = (fused.GUARD, self.guard.check)
        return out

    def _noop(self, s: Stage) -> bool:
        """Stages that do nothing in this run: the wind without turbulence, pacing without a pacer."""
        if s.fn == self._stage_wind:
            return self.wind.sigma <= 0
        if s.fn == self._stage_pacing:
            return self._pacer is None
        return False

    def _make_entry(self, k: int) -> tuple:
        """The plan entry of step ``k`` (see :meth:`_plan_entry`)."""

        def split(j: int) -> tuple[list[Any], Any, list[Any]]:
            due = [
                it
                for it in self._plan_items
                if (it.due(j) if isinstance(it, fused.Block) else j % it.every == 0)
            ]
            blocks = [it for it in due if isinstance(it, fused.Block)]
            if len(blocks) != 1 or not blocks[0].physics:
                return due, None, []
            b = blocks[0]
            at = due.index(b)
            return due[:at], b, due[at + 1 :]

        def fns(items: list[Any]) -> tuple[Callable[[], None], ...]:
            return tuple(it if isinstance(it, fused.Block) else it.fn for it in items)

        pre, block, post = split(k)
        if block is None:
            return fns(pre), None, 1, ()
        m = 1
        while not post and m < fused.MAX_CHUNK:
            pre_j, block_j, post_j = split(k + m)
            if pre_j or block_j is not block:
                break
            m += 1
            post = post_j
        return fns(pre), block, m, fns(post)

    def run(
        self, until: float | None = None, progress: Callable[[float], None] | None = None
    ) -> dict[str, Any]:
        """Run to simulated time ``until`` s (default: the scenario duration) and return the summary so far.

        Callable repeatedly: each call continues from the current time and keeps recording. The run is
        closed (folder finalised, ``summary.json`` written) when it reaches the duration, on an exception or
        Ctrl-C, or by :meth:`close`. ``progress(t)`` is called about 10 times per simulated second.

        Raises ValueError when ``until`` is before the current time or past the duration, RuntimeError
        when the simulation is already closed.
        """
        if self.closed:
            raise RuntimeError(
                f"this simulation was closed at t = {self.t:g} s; make a new Simulation to run again"
            )
        end = self.duration if until is None else float(until)
        if not end >= self.t - 1e-9:
            raise ValueError(f"until = {until} s is before the current time {self.t:g} s")
        if end > self.duration + 1e-9:
            raise ValueError(
                f"until = {until} s is past the scenario's duration {self.duration:g} s; "
                "pass duration= to Simulation to run longer"
            )
        n_total = round(end / self.dt) - self.k
        if self._atexit is None:
            self._atexit = weakref.finalize(self, _close_quietly, weakref.ref(self))
        chunk = max(1, round(0.1 / self.dt))
        try:
            done = 0
            while done < n_total:
                m = min(chunk, n_total - done)
                self.step(m)
                done += m
                if progress is not None:
                    progress(self.t)
        except KeyboardInterrupt:
            self.interrupted = True
            self.emit("interrupted", reason="KeyboardInterrupt")
            self.close()
            raise
        except BaseException as e:
            self.interrupted = True
            self.failure = f"{type(e).__name__}: {e}"
            self.emit("interrupted", reason=type(e).__name__, message=str(e))
            self.close()
            raise
        if self.k >= round(self.duration / self.dt):
            return self.close()
        return self.summary()

    # ------------------------------------------------------------------------------------ bookkeeping
    def emit(self, kind: str, t: float | None = None, **fields: Any) -> None:
        """Record an event at simulation time ``t`` (default: now) in memory and in ``events.jsonl``."""
        t = self.t if t is None else float(t)
        rec = {"t": round(t, 6), "event": kind, **fields}
        self.events.append(rec)
        if self.recorder is not None and not self.recorder.closed:
            self.recorder.event(t, kind, **fields)

    def set_task(self, i: int, name: str) -> None:
        """Change vehicle ``i``'s task label (telemetry ``task`` column); books time and energy; an event."""
        st = self.state
        code = st.task_code(name)
        if st.task[i] == code:
            return
        old = st.task_names[st.task[i]]
        self.ledger.close_task(i, self.t)
        st.task[i] = code
        self.emit("task", vehicle=self.model.names[i], task=name, previous=old)

    def set_tasks(self, idx: np.ndarray, name: str) -> None:
        """:meth:`set_task` for several vehicles."""
        for i in idx:
            self.set_task(int(i), name)

    def summary(self) -> dict[str, Any]:
        """Metrics of the run so far (what ``summary.json`` holds)."""
        from skyemu.analysis.metrics import run_summary

        return run_summary(self)

    def close(self) -> dict[str, Any]:
        """Finish the run: book open tasks, close extensions, write the summary, close files (idempotent).

        SIGINT / SIGTERM wait until the folder is final (:func:`skyemu.sim.signals.deferred`); an error on the
        way still finalises the run folder (status ``failed``) before it is raised.
        """
        if self.closed:
            return self._summary
        with deferred():
            self.closed = True
            self._summary = {"scenario": self.scenario.name, "t_end_s": round(self.t, 6), "vehicles": {}}
            try:
                self._close()
            except BaseException as e:
                if self.failure is None:
                    self.failure = f"{type(e).__name__}: {e}"
                self._summary.update(run_status(self))
                raise
            finally:
                if self.recorder is not None and not self.recorder.closed:
                    self.recorder.close(self._summary)
        return self._summary

    def _close(self) -> None:
        tel = self._filled.get("telemetry")
        last = tel is not None and self.k % tel.every == 0 and self.k > 0
        if last and self.failure is None:  # the last grid point (t = end); not a state that failed
            self._stage_telemetry()
        self.ledger.finish(self.t)
        errors: list[BaseException] = []
        for ext in self.extensions:
            try:
                ext.close()
            except Exception as e:  # keep finalising the others and the run folder
                errors.append(e)
                self.emit("extension_error", extension=ext.name, message=f"{type(e).__name__}: {e}")
                if self.failure is None:
                    self.failure = f"{ext.name} failed: {type(e).__name__}: {e}"
        self.emit("run_end", t_end=self.t, interrupted=self.interrupted)
        summary = self.summary()
        for ext in self.extensions:
            section = ext.summary()
            if section is not None:
                summary[ext.name] = section
        summary.update(run_status(self))
        summary["provenance"] = provenance.finish(
            self.provenance, self.scenario, self.t, self.run_dir, write_json=atomic_write_json
        )
        self._summary = summary
        if self.recorder is not None:
            self.recorder.close(self._summary)
        if errors:
            raise errors[0]

    @property
    def vehicles(self) -> Vehicles:
        """Named accessors over the batched state: ``sim.vehicles["DRO001A"].goto((0, 0, 10), speed=3)``
        (:mod:`skyemu.sim.vehicles`, where the (N, 10) target layout is documented)."""
        if self._vehicles is None:
            from skyemu.sim.vehicles import Vehicles

            self._vehicles = Vehicles(self)
        return self._vehicles

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: the core's stage functions as defined here (a fused block stands only for these, not for a replacement)
_CORE_STAGES = {
    name: Simulation.__dict__[name]
    for name in ("_stage_arming", "_stage_control", "_stage_rotors", "_stage_battery", "_stage_physics")
}
_LEDGER_TRACK = Ledger.track
_GUARD_CHECK = FiniteGuard.check


def _close_quietly(ref: weakref.ref) -> None:
    """At interpreter exit: finalise a run folder the user left open (``run(until=…)`` without close)."""
    sim = ref()
    if sim is not None and not sim.closed:
        with contextlib.suppress(Exception):
            sim.close()


def _default_dir(scn: Scenario) -> Path:
    stamp = dt_.datetime.now(dt_.UTC).strftime("%Y%m%dT%H%M%S.%fZ")
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in scn.name)
    return Path(scn.outputs.dir) / f"{safe}-{stamp}"
