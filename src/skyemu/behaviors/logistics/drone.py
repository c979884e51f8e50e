"""The drone side of logistics: mission database, 15-step ``PickAndDelivery`` state machine, target motion.

The original split this into ``DroneInternalLogistics`` (mission database and the 15 steps),
``DroneCurrentState`` (state → motion mode and tolerance) and ``DroneRouthPlanning`` (trapezoidal target
motion). Here one behaviour does all three; it is registered under each of those names (and
``DroneInternalLogistics2``, ``DronePathPlanning``), and listing several of them on one group creates it once.

Steps of a mission (v = ``flightPreferences.maxVelocity``, cp1…cp9 the checkpoints at cruise altitude):

==  ======================  =======================  ======  =============================  =========
#   state                   target                   speed   motion mode                    tolerance
==  ======================  =======================  ======  =============================  =========
1   TakeOff                 cp1                      v/2     RouthToTarget                  0.5 m
2   MoveToCheckPoint        cp2                      v       RouthToTargetThroughCheckPoint 5 m
3   MoveToPickupPackage     cp3                      v       RouthToTarget                  0.5 m
4   Land                    pickup pad + 1 m         v       RouthToTargetLand              0.5 m
5   PickUpPackage           pickup pad               0.3     RouthToTargetPickDeliver       0.1 m
6   TakeOff                 cp4                      v/2
7   MoveToCheckPoint        cp5                      v
8   MoveToDelivery          cp6                      v
9   Land                    customer pad + 1 m       v
10  DeliverPackage          customer pad             0.3
11  TakeOff                 cp7                      v/2
12  MoveToCheckPoint        cp8                      v
13  ReturnToHub             cp9                      v
14  Land                    start position           v
15  StandBy                 start position           0
==  ======================  =======================  ======  =============================  =========

At the pads: 2 s after arrival the package is attached (weld) / released, at 4 s the next step starts. Target
speeds are also capped by what the drone can fly (``maxSpeedManufacturer`` horizontally, climb/descent rates
vertically), so the target never runs away from the drone (the original's could). With ``route: "astar"``
the ``MoveToCheckPoint`` legs are replaced by the A* waypoints around buildings (each a ``MoveToCheckPoint``
step). A mission with ``viaTruck`` adds ``MoveToTruck``, ``LandOnTruck``, ``RideTruck`` after the pick-up:
the drone lands on the moving truck's roof pad (welded on touchdown, motors off), rides until the truck
stops, then takes off and delivers.

**Coverage loss (fourth scenario, original §6.4).** When the run has a network (an extension implementing
:class:`~skyemu.ext.contracts.CoverageProvider`), a ``viaTruck`` mission is flown directly and the truck is
the emergency landing site: if the drone's coverage ``online`` flag goes false (for ``coverageGrace`` s) on a
cruise leg between the pick-up and the delivery (``MoveToCheckPoint`` / ``MoveToDelivery``), it keeps its last
direction while braking at ``brakeDecel`` (task ``EmergencyBrake``, event ``emergency_brake``); once slower
than 0.1 m/s it replaces the rest of the leg by the truck's roof pad — above the pad at its current altitude,
then the pad (event ``emergency_truck_landing``) — lands on the truck (moving or waiting), rides it until it
stops, takes off and delivers. Once per mission. ``truckLanding: "always"`` keeps the planned ride even with a
network; without a network the planned ride is flown.
"""

from __future__ import annotations

import heapq
import math
import weakref
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from skyemu.behaviors.base import Behavior
from skyemu.behaviors.logistics.mover import ScalarMover
from skyemu.behaviors.logistics.planner import GridPlanner, PlanningError
from skyemu.behaviors.logistics.steps import Step, expand_mission
from skyemu.behaviors.logistics.truck import TruckRides
from skyemu.behaviors.primitives import Limits, Move, TargetMover
from skyemu.behaviors.registry import register
from skyemu.ext.contracts import CoverageProvider
from skyemu.frames import yaw_of
from skyemu.model.arrays import CEILING, MASS, MAX_CLIMB, MAX_DESCENT, MAX_SPEED, MAX_THRUST
from skyemu.net.apps.messages import drone_info

if TYPE_CHECKING:
    from skyemu.behaviors.logistics.packages import PackagePool, PackageSlot

#: state -> (motion mode, permissible drone position error m), original §6.1 item 8
STATE_MODE = {
    "TakeOff": ("RouthToTarget", 0.5),
    "MoveToCheckPoint": ("RouthToTargetThroughCheckPoint", 5.0),
    "MoveToPickupPackage": ("RouthToTarget", 0.5),
    "MoveToDelivery": ("RouthToTarget", 0.5),
    "Land": ("RouthToTargetLand", 0.5),
    "PickUpPackage": ("RouthToTargetPickDeliver", 0.1),
    "DeliverPackage": ("RouthToTargetPickDeliver", 0.1),
    "ReturnToHub": ("RouthToTarget", 0.5),
    "MoveToTruck": ("RouthToTarget", 1.0),
    "StandBy": ("RouthToTarget", 0.5),
}
ATTACH_AFTER, ADVANCE_AFTER = 2.0, 4.0  #: s after arriving on the pad
DB_WAIT_TICKS = 5  #: the original handles a new mission after > 5 fixed updates


class DroneMissionParams(BaseModel):
    """``behaviorParams.DroneInternalLogistics`` (or any of its names)."""

    model_config = ConfigDict(extra="forbid")

    route: Literal["checkpoint", "astar"] = "checkpoint"  # original checkpoint route, or 3-D grid A*
    gridResolution: float = Field(4.0, gt=0.5, le=50)  # m, A* cell size
    clearance: float = Field(3.0, ge=0, le=50)  # m, A* distance kept from obstacles
    thrustMargin: float = Field(0.75, gt=0.1, le=0.95)  # refuse if (m + package)·g > this × maxThrust
    attachRadius: float = Field(0.3, gt=0, le=2)  # m, package within this of the drone's grab point
    #: with a network, a viaTruck mission lands on the truck only when coverage is lost ("always": planned)
    truckLanding: Literal["onCoverageLoss", "always"] = "onCoverageLoss"
    coverageGrace: float = Field(1.0, ge=0, le=60)  # s offline on a cruise leg before the reaction
    brakeDecel: float = Field(2.0, gt=0, le=10)  # m/s², the original's 2 x acc


@dataclass
class Agent:
    """One drone's mission database and state machine."""

    i: int
    home: np.ndarray  #: rest position at start (body origin), m
    rest_z: float  #: body origin above the surface it rests on, m
    missions: dict[str, dict[str, Any]] = field(default_factory=dict)
    current: dict[str, Any] | None = None
    steps: list[Step] = field(default_factory=list)
    k: int = -1
    mover: TargetMover = field(default_factory=ScalarMover)
    t_arrived: float | None = None
    acted: bool = False
    package: PackageSlot | None = None
    #: behaviour ticks since the last mission message or mission end; counted only while a received mission
    #: waits to start (an idle agent with no mission is not ticked: nothing reads it before it is reset)
    ticks_since_rx: int = 0
    next_status: float = 0.0
    ride_car: int = -1
    ride_still: float = 0.0
    ride_moved: float = 0.0
    rescue_car: int = -1  #: truck of the current mission for an emergency landing (-1 none / used)
    offline_since: float | None = None  #: time the coverage flag went false (None: online)
    brake_dir: np.ndarray | None = None  #: unit direction while braking (None: not braking)
    brake_v: float = 0.0  #: target speed while braking, m/s
    brake_stop_t: float | None = None  #: time the braking target stopped


@register(
    "DroneInternalLogistics",
    "DroneInternalLogistics2",
    "DroneRouthPlanning",
    "DroneCurrentState",
    "DronePathPlanning",
    description="logistics mission database + 15-step PickAndDelivery state machine + target motion",
    params=DroneMissionParams,
)
class DroneLogistics(TruckRides, Behavior):
    """Mission drones of one group (see the module docstring). Listing several of the original names on one
    group creates one machine; parameters may be given under any of the names."""

    def __init__(self, sim, idx, player, script=None) -> None:  # type: ignore[no-untyped-def]
        # the simulation makes one behaviour per (player, class), however many of the names a group lists;
        # the parameters may sit under any of the names the group lists
        names = [n for n in player.algorithmScripts if n in _NAMES]
        given = next((n for n in names if n in player.behaviorParams), script)
        super().__init__(sim, idx, player, given)
        self.idx = self.idx[self.idx < sim.model.n_drones]
        m = sim.model
        self.p: DroneMissionParams = self.params or DroneMissionParams.model_validate({})
        self.agents: list[Agent] = [
            Agent(
                i=int(i),
                home=m.spawn_pos_w[i].copy(),
                rest_z=m.airframes[i].half_size[2],
                mover=ScalarMover(Limits.of(m.airframes[i], sim.g)),  # references within the airframe
            )
            for i in self.idx
        ]
        self.names: list[str] = list(m.names)  #: vehicle names (``WorldModel.names`` builds a new list)
        #: positions in :attr:`agents` of the agents that have work: a mission or one waiting to start
        self._busy: set[int] = set()
        self._slot = {a.i: k for k, a in enumerate(self.agents)}
        #: (time of the next status report, position in :attr:`agents`), a heap with stale entries left in
        self._due: list[tuple[float, int]] = []
        self.link: Any = None
        self.pool: PackagePool | None = None
        self.planner: GridPlanner | None = None
        self.coverage: Any = None  #: the network's CoverageMonitor (None: no network)
        self.status_interval = 5.0

    # ------------------------------------------------------------------------------------ wiring
    def start(self) -> None:
        for a in self.agents:
            self.sim.set_task(a.i, "StandBy")

    def bind(self, link: Any, pool: PackagePool, status_interval: float) -> None:
        """Connect to the mission link and the package pool (called by the logistics extension)."""
        self.link, self.pool, self.status_interval = link, pool, status_interval
        provider = self.sim.extension(CoverageProvider)
        self.coverage = provider.coverage_monitor() if provider is not None else None
        if self.coverage is not None:
            by_index = {a.i: a for a in self.agents}
            self.coverage.on_change(lambda i, online, t: self._coverage_changed(by_index.get(i), online, t))
            for a in self.agents:
                a.offline_since = None if self.coverage.online[a.i] else self.sim.t
        for a in self.agents:
            link.on_receive(a.i, lambda msg, a=a: self._receive(a, msg))
            self._report(a)

    # ------------------------------------------------------------------------------------ messages
    def _receive(self, a: Agent, mission: dict[str, Any]) -> None:
        mid = mission["missionId"]
        mission["missionStatus"] = "Pending"
        sim = self.sim
        st = sim.state
        w = float(mission.get("packageWeight", 0.0))
        mass = st.P[a.i, MASS] + w
        reason = None
        if mass * sim.g > self.p.thrustMargin * st.P[a.i, MAX_THRUST]:
            reason = (
                f"needs {mass * sim.g:.0f} N to hover with a {w:g} kg package; "
                f"{self.p.thrustMargin:g} × maxThrust = {self.p.thrustMargin * st.P[a.i, MAX_THRUST]:.0f} N"
            )
        elif a.current is not None or any(m["missionStatus"] == "Pending" for m in a.missions.values()):
            reason = "busy with another mission"
        if reason is not None:
            sim.emit("mission_refused", vehicle=self.names[a.i], mission=mid, reason=reason)
            self._report(a, mission={**mission, "missionStatus": "Refused"}, extra={"reason": reason})
            return
        a.missions[mid] = mission
        a.ticks_since_rx = 0
        self._busy.add(self._slot[a.i])
        sim.emit("mission_received", vehicle=self.names[a.i], mission=mid)
        self._report(a, mission=mission)

    def _report(self, a: Agent, mission: dict[str, Any] | None = None, extra: dict | None = None) -> None:
        if self.link is None:
            return
        st = self.sim.state
        mis = mission if mission is not None else a.current
        status = drone_info(
            self.names[a.i],
            self.sim.t,
            st.pos_w[a.i],
            float(yaw_of(st.quat_w[a.i])),
            float(st.soc[a.i] * 100),
            st.task_names[st.task[a.i]],
            mis["missionId"] if mis else None,
            mis["missionStatus"] if mis else None,
        )
        if extra:
            status.update(extra)
        a.next_status = self.sim.t + self.status_interval
        heapq.heappush(self._due, (a.next_status, self._slot[a.i]))
        self.link.report(a.i, status)

    def _coverage_changed(self, a: Agent | None, online: bool, t: float) -> None:
        if a is not None:
            a.offline_since = None if online else (a.offline_since if a.offline_since is not None else t)

    # ------------------------------------------------------------------------------------ tick
    def update(self, t: float, dt: float) -> None:
        """One tick of every agent that has something to do, in index order (as a loop over all would):
        those with a mission (current or waiting to start) and those whose status report is due. An idle
        agent with no mission only counts ticks since its last message, which nothing reads before the next
        message resets it (:meth:`_receive`), so it is skipped."""
        agents = self.agents
        due = self._due
        work = self._busy
        if due and due[0][0] <= t:
            work = set(work)
            while due and due[0][0] <= t:
                at, k = heapq.heappop(due)
                if agents[k].next_status == at:  # else stale: the agent reported since
                    work.add(k)
        if not work:
            return
        link = self.link
        busy = self._busy
        for k in sorted(work):
            a = agents[k]
            if a.current is None:
                a.ticks_since_rx += 1
                if a.ticks_since_rx > DB_WAIT_TICKS:
                    self._start_next(a, t)
            if a.current is not None:
                self._advance(a, t, dt)
            if link is not None and t >= a.next_status:
                self._report(a)
            if a.current is None and k in busy and not _has_pending(a):
                busy.discard(k)

    def _start_next(self, a: Agent, t: float) -> None:
        pending = [m for m in a.missions.values() if m["missionStatus"] == "Pending"]
        if not pending:
            return
        mission = min(pending, key=lambda m: m["priority"])  # 0 first, as the original
        try:
            steps = self._expand(a, mission)
        except PlanningError as e:
            mission["missionStatus"] = "Canceled"
            self.sim.emit(
                "mission_refused",
                vehicle=self.names[a.i],
                mission=mission["missionId"],
                reason=str(e),
            )
            self._report(a, mission={**mission, "missionStatus": "Refused"}, extra={"reason": str(e)})
            return
        mission["missionStatus"] = "InProgress"
        a.current, a.steps, a.k = mission, steps, -1
        a.brake_dir = None
        a.package = self.pool.by_mission(mission["missionId"]) if self.pool is not None else None
        self.sim.emit(
            "mission_start",
            vehicle=self.names[a.i],
            mission=mission["missionId"],
            steps=[s.state for s in steps],
        )
        self._report(a)
        self._next_step(a, t)

    # ------------------------------------------------------------------------------------ expansion
    def _expand(self, a: Agent, m: dict[str, Any]) -> list[Step]:
        """The mission's steps (:func:`~skyemu.behaviors.logistics.steps.expand_mission`); decides whether the
        truck of a ``viaTruck`` mission is a planned ride or the emergency landing site."""
        names = self.sim.model.names
        truck = m.get("viaTruck")
        a.rescue_car = -1
        ride = False
        if truck and self.coverage is not None and self.p.truckLanding == "onCoverageLoss":
            a.rescue_car = names.index(truck)  # the emergency landing site
        elif truck:
            ride = True
        plan = (lambda frm, to: self._plan(a, frm, to)) if self.p.route == "astar" else None
        steps = expand_mission(m, a.home, a.rest_z, plan, ride)
        if ride:
            a.ride_car = names.index(truck)
        return steps

    def _plan(self, a: Agent, frm: np.ndarray, to: np.ndarray) -> list[np.ndarray]:
        if self.planner is None:
            top = max(float(self.sim.state.P[self.idx, CEILING].max()), float(frm[2]), float(to[2]))
            top = top if math.isfinite(top) else max(frm[2], to[2]) + 20.0
            self.planner = _planner(self.sim, self.p.gridResolution, self.p.clearance, top)
        ceiling = float(self.sim.state.P[a.i, CEILING])
        return self.planner.plan(frm, to, ceiling if math.isfinite(ceiling) else math.inf)

    # ------------------------------------------------------------------------------------ running
    def _next_step(self, a: Agent, t: float) -> None:
        sim = self.sim
        a.k += 1
        a.t_arrived, a.acted = None, False
        if a.k >= len(a.steps):
            return
        s = a.steps[a.k]
        prev = a.steps[a.k - 1] if a.k > 0 else None
        if prev is not None and prev.state == "DeliverPackage":
            self._set_status(a, "PackageDelivered", t)
        sim.set_task(a.i, s.state)
        if s.state == "StandBy":
            self._set_status(a, "Completed", t)
            a.current, a.steps, a.k = None, [], -1
            a.ticks_since_rx = 0
            return
        if s.action == "truck_takeoff":
            self._leave_truck(a)
            s.goal = np.array([*sim.state.pos_w[a.i][0:2], a.steps[a.k - 4].goal[2]])
        mode, tol = STATE_MODE.get(s.state, ("RouthToTarget", 0.5))
        a.mover.set(Move(s.goal.copy(), self._cap(a, s.goal, s.vmax), mode, tol, s.yaw))

    def _cap(self, a: Agent, goal: np.ndarray, vmax: float) -> float:
        """``vmax`` limited so the target moves no faster than the drone can follow in that direction."""
        st = self.sim.state
        d = goal - st.target[a.i, 0:3]
        n = float(np.linalg.norm(d))
        if n < 1e-6 or vmax <= 0:
            return max(vmax, 0.1)
        h, z = math.hypot(d[0], d[1]) / n, d[2] / n
        cap = vmax
        if h > 1e-6:
            cap = min(cap, st.P[a.i, MAX_SPEED] / h)
        if z > 1e-6:
            cap = min(cap, st.P[a.i, MAX_CLIMB] / z)
        elif z < -1e-6:
            cap = min(cap, st.P[a.i, MAX_DESCENT] / -z)
        return max(cap, 0.1)

    def _set_status(self, a: Agent, status: str, t: float) -> None:
        assert a.current is not None
        a.current["missionStatus"] = status
        self.sim.emit(
            "mission_status", vehicle=self.names[a.i], mission=a.current["missionId"], status=status
        )
        self._report(a)

    def _advance(self, a: Agent, t: float, dt: float) -> None:
        sim = self.sim
        st = sim.state
        s = a.steps[a.k]
        row = st.target[a.i]
        pos = st.pos_w[a.i]
        if a.brake_dir is not None:
            self._brake(a, t, dt, row)
            return
        if (
            s.watch
            and a.rescue_car >= 0
            and a.offline_since is not None
            and t - a.offline_since >= self.p.coverageGrace - 1e-9
        ):
            self._start_brake(a, t, row)
            return
        if s.action in ("truck", "truck_land", "ride"):
            if self._truck_step(a, s, t, dt, row, pos):
                self._next_step(a, t)
            return
        reached = a.mover.step(dt, row, pos)
        if s.action in ("pickup", "deliver"):
            if not reached and a.t_arrived is None:
                return
            if a.t_arrived is None:
                a.t_arrived = t
            el = t - a.t_arrived
            if el >= ATTACH_AFTER and not a.acted:
                a.acted = True
                if s.action == "pickup":
                    self._attach(a, t)
                elif a.package is not None and a.package.carrier == a.i:
                    self.pool.release(a.package, t)  # type: ignore[union-attr]
                    sim.emit(
                        "package_released",
                        vehicle=self.names[a.i],
                        mission=a.current["missionId"],  # pyright: ignore[reportOptionalSubscript]
                        pos=[round(float(x), 3) for x in self.pool.position(a.package)],
                    )  # type: ignore[index,union-attr]
            if el >= ADVANCE_AFTER:
                self._next_step(a, t)
            return
        if reached:
            self._next_step(a, t)

    def _attach(self, a: Agent, t: float) -> None:
        sim = self.sim
        pkg = a.package
        mid = a.current["missionId"] if a.current else None
        if pkg is None or self.pool is None:
            sim.emit("pickup_failed", vehicle=self.names[a.i], mission=mid, reason="no package")
            return
        grab = sim.state.pos_w[a.i] - [0, 0, a.rest_z]  # bottom of the drone
        ppos = self.pool.position(pkg) - [0, 0, pkg.info.size / 2]  # bottom of the package
        err = float(np.linalg.norm((grab - ppos)[0:2]))
        if err > self.p.attachRadius or abs(grab[2] - ppos[2]) > 0.3:
            sim.emit(
                "pickup_failed",
                vehicle=self.names[a.i],
                mission=mid,
                reason=f"package {err:.2f} m away (attachRadius {self.p.attachRadius:g} m)",
            )
            return
        self.pool.attach(pkg, a.i, t)
        sim.emit(
            "package_attached",
            vehicle=self.names[a.i],
            mission=mid,
            mass_kg=round(float(sim.model.mj.body_mass[pkg.info.body]), 3),
        )


def _has_pending(a: Agent) -> bool:
    """Whether agent ``a`` holds a received mission not yet started."""
    return any(m["missionStatus"] == "Pending" for m in a.missions.values())


_NAMES = (
    "DroneInternalLogistics",
    "DroneInternalLogistics2",
    "DroneRouthPlanning",
    "DroneCurrentState",
    "DronePathPlanning",
)
#: id(compiled world) -> (weak reference to it, {(resolution, clearance, height): grid})
_PLANNERS: dict[int, tuple[weakref.ref[Any], dict[tuple[float, float, float], GridPlanner]]] = {}


def _planner(sim: Any, res: float, clearance: float, top: float) -> GridPlanner:
    """One grid per (compiled world, resolution, clearance, height), shared by the groups of a run."""
    entry = _PLANNERS.get(id(sim.model))
    if entry is None or entry[0]() is not sim.model:
        for k in [k for k, (ref, _) in _PLANNERS.items() if ref() is None]:
            del _PLANNERS[k]
        entry = _PLANNERS[id(sim.model)] = (weakref.ref(sim.model), {})
    cache = entry[1]
    key = (res, clearance, round(top, 1))
    if key not in cache:
        cache[key] = GridPlanner(sim.model, res=res, res_z=res, clearance=clearance, z_top=top + res)
    return cache[key]
