"""The tick, declared in one place: named slots in execution order, with rates and read/write contracts.

A physics step runs every *filled* slot whose period divides the step counter, in the order of :data:`TICK`.
The core (:class:`~skyemu.sim.simulation.Simulation`) fills the slots marked ``core``; extensions fill the
others with :meth:`Simulation.fill(slot, fn, rate_hz) <skyemu.sim.simulation.Simulation.fill>`. An unfilled
slot costs nothing and does not appear in :attr:`Simulation.stage_names`.

Rates: ``step`` = every physics step; ``control`` / ``behavior`` / ``telemetry`` = the scenario's
``physics.controlRate`` / ``behaviorRate`` / ``telemetryRate``; ``own`` = the rate the filling extension
passes (e.g. the logistics centre at 10 Hz, the viewer at its frame rate). Slots before ``physics`` see the
time ``t`` of the step, those after it see ``t + dt``.

Ordering rules the list encodes: telemetry first (a row holds the state at t = k·dt, on the same time grid as
the network ticks; the last row, at the end time, is written when the run closes); contacts before behaviours
(behaviours see this step's touchdowns); targets (behaviours, viewer input, logistics) before arming, arming
before control; the wind before the rotors that feel it; every force before ``physics``; battery, the
non-finite guard (before anything reads the new state), sensors, network and the viewer after it (they
report the state the step produced); pacing last among the run-loop stages but before the viewer so that a
paused view does not distort lateness statistics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Rate = Literal["step", "control", "behavior", "telemetry", "own"]


@dataclass(frozen=True)
class Slot:
    """One named place in the tick.

    Attributes:
        name: the stage name (what :attr:`Simulation.stage_names` lists).
        rate: how often it runs (see the module docstring).
        reads / writes: the one-line contract: what the stage may read and what it may write.
        filled_by: who fills it (``core`` or the extension's name), for the docs and error messages.
    """

    name: str
    rate: Rate
    reads: str
    writes: str
    filled_by: str


#: The tick, in execution order.
TICK: tuple[Slot, ...] = (
    Slot("telemetry", "telemetry", "state arrays, extension telemetry columns", "telemetry.parquet rows",
         "core (with a run folder)"),
    Slot("contacts", "behavior", "MjData contacts, vel_w", "in_contact, collisions, events", "core"),
    Slot("behaviors", "behavior", "state arrays, sensors, mission link", "target (N, 10), tasks, controlled",
         "core"),
    Slot("goto", "behavior", "goals set with sim.vehicles[name].goto(...)",
         "target rows of those vehicles (a carrot moving at the asked speed)", "vehicles (Python API)"),
    Slot("viewer_input", "behavior", "key / gizmo queue", "target rows of manual vehicles, manual (N,)",
         "viewer"),
    Slot("logistics", "own", "mission statuses, pos_w, soc", "mission queue, packages, missions sent",
         "logistics"),
    Slot("arming", "behavior", "target, pos_w, vel_w, in_contact, soc, controlled", "armed (D,)", "core"),
    Slot("ledger", "behavior", "positions, velocities (all vehicles)", "distance, maximum speed", "core"),
    Slot("wind", "control", "wind model and its random stream", "wind air velocity (D, 3)", "core"),
    Slot("control", "control", "pos_w, quat_w, vel_w, omega_b, target[:D], armed, payload_kg",
         "thrust_sp (D, 4), vel_int (D, 3)", "core"),
    Slot("ground_control", "control", "target[D:], car pose, car_controlled", "car accel / steer commands",
         "ground_vehicles"),
    Slot("rotors", "step", "thrust_sp, drone state, wind", "omega_rotor, thrust (D, 4), xfrc (D, 6)", "core"),
    Slot("ground_vehicles", "step", "car accel / steer commands",
         "car pose (mocap), car_speed, car_vel_w, car battery, cut-off events", "ground_vehicles"),
    Slot("physics", "step", "xfrc_applied, mocap poses", "MjData (mj_step), t", "core"),
    Slot("battery", "step", "thrust, omega_rotor, quat_w, vel_w, wind, armed",
         "v_induced, energy_used_j, soc, power_watt, voltage_v, cut-offs", "core"),
    Slot("guard", "behavior", "state arrays, MuJoCo warnings",
         "nothing (raises NonFiniteStateError at the first NaN / inf)", "core"),
    Slot("navigation", "step", "pos_w, vel_w, quat_w, omega_b, qacc at each sensor's rate",
         "IMU / GNSS / barometer / magnetometer readings, imu.parquet and gnss.parquet rows", "navigation"),
    Slot("sensors", "step", "MjData geometry (ray casts) at each LiDAR's scan rate",
         "scans, nearest obstacle per vehicle", "sensors"),
    Slot("mavlink", "own", "state arrays, navigation readings, received MAVLink commands",
         "MAVLink messages sent, target rows of the vehicles it flies", "mavlink"),
    Slot("network", "step", "all_pos_w at network.tickRate; due datagrams every step",
         "link state, association, delivered messages, network events", "network"),
    Slot("missions_log", "own", "state arrays, current missions", "missions.csv rows, airborne count",
         "logistics"),
    Slot("pacing", "behavior", "wall clock, t", "nothing (sleeps to keep speed × real time)", "core"),
    Slot("viewer", "own", "state arrays, viewer contracts of extensions", "a display frame (own thread)",
         "viewer"),
)  # fmt: skip

SLOTS: dict[str, Slot] = {s.name: s for s in TICK}


def slot(name: str) -> Slot:
    """The slot called ``name``; ValueError naming the valid slots otherwise."""
    try:
        return SLOTS[name]
    except KeyError:
        raise ValueError(f"no tick slot {name!r}; the slots are: {', '.join(SLOTS)}") from None


def table() -> str:
    """The tick as a Markdown table (docs and ``docs/architecture.md`` are checked against it)."""
    rows = ["| # | slot | rate | reads | writes | filled by |", "|---|---|---|---|---|---|"]
    for k, s in enumerate(TICK, 1):
        rows.append(f"| {k} | `{s.name}` | {s.rate} | {s.reads} | {s.writes} | {s.filled_by} |")
    return "\n".join(rows)
