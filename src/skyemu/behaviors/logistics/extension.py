"""The ``logistics`` run extension (when a drone runs a mission behaviour and ``logistics.enabled``).

The logistics centre — mission generator, queue, assignment policy, packages placed on pickup pads — talks to
the drones only through a mission link: the one of an extension implementing
:class:`~skyemu.ext.contracts.MissionLinkProvider` (the network), else the in-process
:class:`~skyemu.behaviors.logistics.link.InProcessLink`. It fills the ``logistics`` slot (10 Hz) and the
``missions_log`` slot (1 Hz: ``missions.csv``, the original MissionsLogs columns, one row per vehicle per
second), reports the ``logistics`` section of ``summary.json`` and implements
:class:`~skyemu.ext.contracts.MissionView` (mission status and package per vehicle, for the viewer).
Ground vehicles are not logistics: :mod:`skyemu.sim.ground` drives them.
"""

from __future__ import annotations

import csv
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from skyemu.behaviors.logistics.drone import DroneLogistics
from skyemu.behaviors.logistics.link import InProcessLink
from skyemu.behaviors.logistics.missions import MissionGenerator, clock, flight_preferences
from skyemu.behaviors.logistics.packages import PackagePool
from skyemu.ext.base import Extension, register_extension
from skyemu.ext.contracts import MissionLink, MissionLinkProvider
from skyemu.ext.errors import SetupError
from skyemu.frames import compass_deg, yaw_of
from skyemu.model.airframe import hover_mech_power
from skyemu.model.arrays import B_AVIONICS, B_EFFICIENCY, B_ENERGY, CEILING, MASS, MAX_SPEED
from skyemu.model.geodetic import frame_of
from skyemu.scenario.schema import Logistics

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

CENTRE_RATE = 10.0  #: Hz of the logistics centre stage
LOG_RATE = 1.0  #: Hz of missions.csv rows
CSV_COLUMNS = (
    "PlayerName",
    "CurrentTime",
    "Latitude",
    "Longitude",
    "Altitude",
    "Azimuth",
    "BatteryLevel",
    "CurrentState",
    "MissionId",
    "MissionStatus",
    "arrivalDateTime",
    "action",
    "priority",
    "packageWeight",
)


# ------------------------------------------------------------------------------------------ centre
class LogisticsExtension(Extension):
    """The logistics centre (see the module docstring). Public: :attr:`missions` (id -> record),
    :attr:`queue` (ids waiting), :attr:`pool` (packages), :attr:`link` (the mission link, from ``start``)."""

    name = "logistics"

    def __init__(self, sim: Simulation, cfg: Logistics, groups: list[DroneLogistics]) -> None:
        super().__init__(sim)
        self.cfg = cfg
        self.groups = groups
        m = sim.model
        pads = m.pads
        pick = cfg.pickupPads or [p for p, v in pads.items() if v.kind == "pickup"]
        cust = cfg.customerPads or [p for p, v in pads.items() if v.kind == "customer"]
        if not m.packages:
            raise SetupError("logistics needs package bodies; compile the world from this scenario")
        tops = {n: np.array(p.top_w) for n, p in pads.items()}
        self.gen = MissionGenerator(
            cfg, pick, cust, tops, np.random.default_rng(sim.rng("logistics").integers(2**63))
        )
        self.pool = PackagePool(sim)
        self.drones = [a.i for g in groups for a in g.agents]
        self.agents = {a.i: a for g in groups for a in g.agents}
        self.missions: dict[str, dict[str, Any]] = {}
        self.queue: list[str] = []
        self.assigned: dict[int, str | None] = {i: None for i in self.drones}
        self.status: dict[int, dict[str, Any]] = {}
        self.next_at = cfg.firstMissionAt
        self.fixed = sorted(cfg.missions, key=lambda f: f.at)
        self.queue_max = 0
        self.flying: list[int] = []  # drones airborne, sampled at 1 Hz
        self.link: MissionLink | None = None
        sim.fill("logistics", self._tick, CENTRE_RATE)
        sim.fill("missions_log", self._log, LOG_RATE)
        self._csv = None
        if sim.run_dir is not None:
            self._csv_file = open(sim.run_dir / "missions.csv", "w", newline="", encoding="utf-8")  # noqa: SIM115
            self._csv = csv.writer(self._csv_file)
            self._csv.writerow(CSV_COLUMNS)

    def start(self) -> None:
        provider = self.sim.extension(MissionLinkProvider)
        link: MissionLink = provider.mission_link() if provider is not None else InProcessLink()
        self.link = link
        link.on_status(self._on_status)
        for g in self.groups:
            g.bind(link, self.pool, self.cfg.statusInterval)

    # -------------------------------------------------------------------------------- MissionView
    def mission_status(self, i: int) -> str:
        """Status of vehicle ``i``'s current mission ("" when it has none or is no mission drone)."""
        a = self.agents.get(i)
        mis = a.current if a is not None else None
        return "" if mis is None else str(mis.get("missionStatus") or "")

    def package_of(self, i: int) -> str | None:
        """The package vehicle ``i`` carries: its body name and mission (None if it carries none)."""
        for slot in self.pool.slots:
            if slot.state == "carried" and slot.carrier == i:
                body = self.sim.model.mj.body(slot.info.body).name or f"package{slot.info.index}"
                return f"{body} ({slot.mission})" if slot.mission else body
        return None

    # -------------------------------------------------------------------------------- messages
    def _on_status(self, i: int, status: dict[str, Any]) -> None:
        self.status[i] = status
        mid = status.get("missionId")
        ms = status.get("missionStatus")
        rec = self.missions.get(mid) if mid else None
        if rec is None:
            return
        t = self.sim.t
        if ms == "Refused":
            rec["refused_by"].add(i)
            if self.assigned.get(i) == mid:
                self.assigned[i] = None
            rec["drone"] = None
            rec["t_assigned"] = None
            if self._nobody_can(rec):
                self._cancel(rec, status.get("reason", "refused by every drone"))
            else:
                rec["status"] = "Pending"
                self.queue.append(str(mid))
            return
        if ms == "InProgress" and rec["status"] == "Pending":
            rec["status"] = "InProgress"
            rec["t_started"] = t
        elif ms == "PackageDelivered" and rec["t_delivered"] is None:
            rec["status"] = "PackageDelivered"
            rec["t_delivered"] = t
            rec["delivered_kg"] = rec["mission"]["packageWeight"]
        elif ms == "Completed" and rec["t_completed"] is None:
            rec["status"] = "Completed"
            rec["t_completed"] = t
            if self.assigned.get(i) == mid:
                self.assigned[i] = None
        elif ms == "Canceled":
            self._cancel(rec, "canceled by the drone")
            if self.assigned.get(i) == mid:
                self.assigned[i] = None

    def _nobody_can(self, rec: dict[str, Any]) -> bool:
        names = self.sim.model.names
        allowed = [i for i in self.drones if rec["vehicle"] is None or names[i] == rec["vehicle"]]
        return all(i in rec["refused_by"] for i in allowed)

    def _cancel(self, rec: dict[str, Any], reason: str) -> None:
        rec["status"] = "Canceled"
        pkg = self.pool.by_mission(rec["mission"]["missionId"])
        if pkg is not None and pkg.state == "waiting":
            self.pool.park(pkg)
        self.sim.emit("mission_canceled", mission=rec["mission"]["missionId"], reason=reason)

    # -------------------------------------------------------------------------------- tick
    def _tick(self) -> None:
        if not self.cfg.enabled:
            return
        t = self.sim.t
        while self.fixed and self.fixed[0].at <= t:
            f = self.fixed.pop(0)
            msg = self.gen.make(t, f.pickup, f.customer, f.packageWeight, f.priority)
            if f.viaTruck:
                msg["viaTruck"] = f.viaTruck
            self._add(msg, f.vehicle)
        lim_ok = self.cfg.maxMissions is None or self.gen.n - len(self.cfg.missions) < self.cfg.maxMissions
        if lim_ok and t >= self.next_at and len(self.queue) < self.cfg.maxQueue:
            on_demand = self.gen.interval() == 0.0 if self.cfg.intervalDistribution == "fixed" else False
            if not on_demand or (not self.queue and self._free()):
                busy_p, busy_c = self._busy_pads()
                self._add(self.gen.new(t, busy_p, busy_c), None)
                self.next_at = t + self.gen.interval()
        self._assign(t)
        self.queue_max = max(self.queue_max, len(self.queue))
        self.pool.settle(t)

    def _add(self, msg: dict[str, Any], vehicle: str | None) -> None:
        mid = msg["missionId"]
        self.missions[mid] = {
            "mission": msg,
            "status": "Pending",
            "drone": None,
            "vehicle": vehicle,
            "refused_by": set(),
            "t_arrival": self.sim.t,
            "t_assigned": None,
            "t_started": None,
            "t_delivered": None,
            "t_completed": None,
            "delivered_kg": 0.0,
        }
        self.queue.append(mid)
        self.sim.emit(
            "mission_new",
            mission=mid,
            pickup=msg["pickupPad"],
            customer=msg["deliveryPad"],
            weight_kg=msg["packageWeight"],
            priority=msg["priority"],
        )

    def _busy_pads(self) -> tuple[set[str], set[str]]:
        p, c = set(), set()
        for rec in self.missions.values():
            if rec["status"] in ("Pending", "InProgress"):
                p.add(rec["mission"]["pickupPad"])
                c.add(rec["mission"]["deliveryPad"])
        return p, c

    def _free(self) -> list[int]:
        """Drones that reported at least once and have no mission."""
        return [i for i in self.drones if self.assigned[i] is None and i in self.status]

    def _assign(self, t: float) -> None:
        if not self.queue:
            return
        self.queue.sort(
            key=lambda mid: (self.missions[mid]["mission"]["priority"], self.missions[mid]["t_arrival"])
        )
        reserved = self._reserved_pads()
        for mid in list(self.queue):
            free = self._free()
            if not free:
                return
            rec = self.missions[mid]
            if {rec["mission"]["pickupPad"], rec["mission"]["deliveryPad"]} & reserved:
                continue  # a pad serves one drone at a time: wait until the other mission is done
            cand = [
                i
                for i in free
                if i not in rec["refused_by"]
                and (rec["vehicle"] is None or self.sim.model.names[i] == rec["vehicle"])
            ]
            i = self._choose(cand, rec)
            if i is None:
                continue
            self.queue.remove(mid)
            self._send(i, rec, t)
            reserved |= {rec["mission"]["pickupPad"], rec["mission"]["deliveryPad"]}

    def _reserved_pads(self) -> set[str]:
        """Pickup and customer pads of the missions a drone is flying."""
        out: set[str] = set()
        for rec in self.missions.values():
            if rec["drone"] is not None and rec["status"] not in ("Completed", "Canceled"):
                out |= {rec["mission"]["pickupPad"], rec["mission"]["deliveryPad"]}
        return out

    def _choose(self, cand: list[int], rec: dict[str, Any]) -> int | None:
        if not cand:
            return None
        policy = self.cfg.policy
        st = self.sim.state
        pick = np.array(self.sim.model.pads[rec["mission"]["pickupPad"]].top_w)
        if policy == "first-free":
            return cand[0]
        ci = np.asarray(cand, dtype=np.int64)
        d = np.hypot(st.pos_w[ci, 0] - pick[0], st.pos_w[ci, 1] - pick[1])  # (K,) m, horizontal
        if policy == "nearest":
            return cand[int(np.argmin(d))]  # the first of equals, as min() over cand
        dist = dict(zip(cand, d.tolist(), strict=True))
        # battery-aware: enough charge for the whole mission plus the reserve; then the most charge left
        left = {i: float(st.soc[i] * 100) - self._mission_pct(i, rec) for i in cand}
        ok = [i for i in cand if left[i] >= self.cfg.minBatteryPercent]
        return max(ok, key=lambda i: (left[i], -dist[i])) if ok else None

    def _mission_pct(self, i: int, rec: dict[str, Any]) -> float:
        """Estimated battery use (%) of drone ``i`` flying ``rec``: the route at cruise speed plus climbs at
        the hover power with the package, and the pad times."""
        st = self.sim.state
        m = self.sim.model
        msg = rec["mission"]
        home = st.pos_w[i]
        pick = np.array(m.pads[msg["pickupPad"]].top_w)
        cust = np.array(m.pads[msg["deliveryPad"]].top_w)
        alt = float(st.P[i, CEILING]) if math.isfinite(st.P[i, CEILING]) else max(pick[2], cust[2]) + 30
        horiz = sum(float(np.hypot(*(b - a)[0:2])) for a, b in ((home, pick), (pick, cust), (cust, home)))
        vert = 2 * ((alt - home[2]) + (alt - pick[2]) + (alt - cust[2]))
        v = min(self.cfg.maxVelocity, float(st.P[i, MAX_SPEED]))
        secs = horiz / v + vert / 3.0 + 3 * 12.0
        af = m.airframes[i]
        p = hover_mech_power(af, m.batteries[i], self.sim.g, st.P[i, MASS] + msg["packageWeight"])
        watts = p / st.B[i, B_EFFICIENCY] + st.B[i, B_AVIONICS]
        return 100.0 * watts * secs / st.B[i, B_ENERGY]

    def _send(self, i: int, rec: dict[str, Any], t: float) -> None:
        sim = self.sim
        msg = rec["mission"]
        agent = self.agents[i]
        alt = float(sim.state.P[i, CEILING])
        if not math.isfinite(alt):
            pads = sim.model.pads
            alt = (
                max(pads[msg["pickupPad"]].top_w[2], pads[msg["deliveryPad"]].top_w[2], agent.home[2]) + 30.0
            )
        msg["flightPreferences"] = flight_preferences(msg, agent.home, self.cfg.maxVelocity, alt)
        rec["drone"] = i
        rec["t_assigned"] = t
        self.assigned[i] = msg["missionId"]
        for pad in (msg["pickupPad"], msg["deliveryPad"]):  # the customer took earlier deliveries away
            self.pool.clear_pad(np.array(sim.model.pads[pad].top_w), sim.model.pads[pad].size)
        if self.pool.by_mission(msg["missionId"]) is None:
            top = np.array(sim.model.pads[msg["pickupPad"]].top_w)
            if self.pool.place(msg["missionId"], top, float(msg["packageWeight"]), t) is None:
                sim.emit("package_pool_empty", mission=msg["missionId"])
        sim.emit("mission_assigned", mission=msg["missionId"], vehicle=sim.model.names[i])
        self.link.send(i, msg)

    # -------------------------------------------------------------------------------- logs
    def _log(self) -> None:
        st = self.sim.state
        m = self.sim.model
        nd = m.n_drones
        airborne = 0
        for a in self.agents.values():
            if st.armed[a.i] and st.pos_w[a.i, 2] > a.home[2] + 0.5:
                airborne += 1
        self.flying.append(airborne)
        if self._csv is None:
            return
        now = clock(self.sim.t, "%H:%M:%S")
        pos = st.all_pos_w()
        lat, lon, _ = frame_of(self.sim.scenario).to_geodetic(pos)  # WGS84 degrees
        quat = st.all_quat_w()
        yaws = np.asarray(yaw_of(quat))
        for i, name in enumerate(m.names):
            bat = st.soc[i] * 100 if i < nd else st.car_soc[i - nd] * 100
            row = [
                name,
                now,
                f"{lat[i]:.7f}",
                f"{lon[i]:.7f}",
                f"{pos[i, 2]:.2f}",
                f"{compass_deg(float(yaws[i])):.2f}",
                f"{bat:.2f}",
                st.task_names[st.task[i]],
            ]
            a = self.agents.get(i)
            mis = a.current if a is not None else None
            if mis is None:
                row += ["NaN", "NaN", "NaN", "NaN", 0, 0]
            else:
                row += [
                    mis["missionId"],
                    mis["missionStatus"],
                    mis["arrivalDateTime"],
                    mis["action"],
                    mis["priority"],
                    f"{mis['packageWeight']:.2f}",
                ]
            self._csv.writerow(row)

    def close(self) -> None:
        if self._csv is not None:
            self._csv_file.close()
            self._csv = None

    # -------------------------------------------------------------------------------- summary
    def summary(self) -> dict[str, Any]:
        recs = list(self.missions.values())
        deliv = [r["t_delivered"] - r["t_arrival"] for r in recs if r["t_delivered"] is not None]
        compl = [r["t_completed"] - r["t_arrival"] for r in recs if r["t_completed"] is not None]
        wait = [r["t_assigned"] - r["t_arrival"] for r in recs if r["t_assigned"] is not None]
        kg = sum(r["delivered_kg"] for r in recs)
        st = self.sim.state
        wh = float(st.energy_used_j[self.drones].sum()) / 3600.0 if self.drones else 0.0
        durations: dict[str, list[float]] = {}
        last: dict[str, tuple[str, float]] = {}
        all_names = self.sim.model.names  # a property that builds the list: once
        names = {all_names[i] for i in self.drones}
        for e in self.sim.events:
            if e["event"] == "task" and e["vehicle"] in names:
                prev = last.get(e["vehicle"])
                if prev is not None:
                    durations.setdefault(prev[0], []).append(e["t"] - prev[1])
                last[e["vehicle"]] = (e["task"], e["t"])
        per_min = [round(float(np.mean(self.flying[k : k + 60])), 3) for k in range(0, len(self.flying), 60)]
        counts = {
            s: sum(r["status"] == s for r in recs)
            for s in ("Pending", "InProgress", "PackageDelivered", "Completed", "Canceled")
        }
        return {
            "missions_generated": len(recs),
            "missions_completed": counts["Completed"],
            "missions_delivered": len(deliv),
            "missions_canceled": counts["Canceled"],
            "missions_refused": sum(1 for e in self.sim.events if e["event"] == "mission_refused"),
            "status_counts": counts,
            "queue_length_end": len(self.queue),
            "queue_max": self.queue_max,
            "policy": self.cfg.policy,
            "delivery_time_s": _stats(deliv),
            "completion_time_s": _stats(compl),
            "wait_time_s": _stats(wait),
            "task_execution_time_s": {k: _stats(v) for k, v in sorted(durations.items())},
            "drones_flying_per_minute": per_min,
            "delivered_kg": round(kg, 3),
            "energy_wh": round(wh, 4),
            "energy_per_delivered_kg_wh": round(wh / kg, 4) if kg > 0 else None,
            "collisions": int(st.collisions[self.drones].sum()) if self.drones else 0,
            "missions": [
                {
                    "missionId": r["mission"]["missionId"],
                    "pickup": r["mission"]["pickupPad"],
                    "customer": r["mission"]["deliveryPad"],
                    "weight_kg": r["mission"]["packageWeight"],
                    "priority": r["mission"]["priority"],
                    "status": r["status"],
                    "vehicle": self.sim.model.names[r["drone"]] if r["drone"] is not None else None,
                    **{
                        k: (round(r[k], 3) if r[k] is not None else None)
                        for k in ("t_arrival", "t_assigned", "t_delivered", "t_completed")
                    },
                }
                for r in recs
            ],
        }


def _stats(x: list[float]) -> dict[str, Any]:
    if not x:
        return {"n": 0, "mean": None, "p95": None}
    a = np.asarray(x, float)
    return {
        "n": len(x),
        "mean": round(float(a.mean()), 3),
        "p95": round(float(np.percentile(a, 95)), 3),
        "max": round(float(a.max()), 3),
    }


@register_extension
def _logistics(sim: Simulation) -> Extension | None:
    groups = [b for b in sim.behaviors if isinstance(b, DroneLogistics) and len(b.idx)]
    if not groups:
        return None
    cfg = sim.scenario.logistics or Logistics()
    if not cfg.enabled:
        return None
    return LogisticsExtension(sim, cfg, groups)
