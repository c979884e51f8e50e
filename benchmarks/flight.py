"""Flight throughput: N drones flying circles over the procedural city, 250 Hz physics and control.

Prints a JSON list, one object per N and layout: ``name``, ``n``, ``layout``, ``drone_steps_per_s``,
``us_per_drone_step`` (wall; ``cpu_us_per_drone_step``: this process's CPU time, steadier on a shared
machine), ``rtf`` (simulated seconds per wall second), plus ``wall_s``, ``sim_s`` and ``compile_s``
(median world compile: the first compile of a large fleet is slow — MuJoCo's model building is quadratic,
≈ 250 s at N = 10 000 — later ones load the compiled-world cache, :mod:`skyemu.model.cache`). Each
configuration is run ``--repeat`` times (default 3) and the median is reported. ``--profile`` adds
``profile``: CPU µs per tick of every stage, and wall µs per step of MuJoCo's own timers (``mj_*``), in one
extra run. ``--layout`` picks the start pads (:func:`scenario`: ``grid``, the default, or ``jitter``).
Usage: ``python benchmarks/flight.py [--n 1,100,1000,10000] [--layout grid,jitter] [--seconds S]
[--profile]`` (N = 10 000 flies 0.5 simulated s per run by default).
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import random
import statistics
import time

import mujoco

from skyemu.scenario import from_dict
from skyemu.sim import Simulation

SPACING = 6.0  #: m between start pads (drones keep it: all circles are the same, in lockstep)
PAD_ALTITUDE = 50.0  #: m; helipads on masts above the 40 m roofs
JITTER = 2.0  #: m, ``jitter`` layout: each pad moved by up to ± this in x and y (pads stay ≥ 2 m apart)
LAYOUTS = ("grid", "jitter")


def scenario(n: int, layout: str = "grid") -> dict:
    """A procedural 5 × 5-block city and ``n`` drones on raised pads, each flying a 15 m circle.

    ``layout`` places the pads: ``grid`` on a square lattice of :data:`SPACING` m (the drones fly identical
    circles in lockstep, so each keeps its lattice offset: a worst case for MuJoCo's sweep-and-prune broad
    phase, which projects every body on one axis and finds a whole lattice column (≈ √n drones) overlapping
    each drone there); ``jitter`` on the same lattice with each pad moved by a uniform ±:data:`JITTER` m in
    x and y (seeded by ``n``), as a city's pads are: no two drones share a projection.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"layout {layout!r}: expected one of {LAYOUTS}")
    side = math.ceil(math.sqrt(n))
    rng = random.Random(n)
    jit = JITTER if layout == "jitter" else 0.0
    pads = [
        {
            "name": f"p{k}",
            "kind": "hub",
            "pos": [
                120 + SPACING * (k % side) + rng.uniform(-jit, jit),
                120 + SPACING * (k // side) + rng.uniform(-jit, jit),
                PAD_ALTITUDE,
            ],
        }
        for k in range(n)
    ]
    return {
        "name": f"bench-flight-{n}" + ("" if layout == "grid" else f"-{layout}"),
        "duration": 3600,
        "players": [
            {
                "prefabName": "prefabDrone1CameraLidar",
                "group": "A",
                "playerFeatures": {
                    "unladenWeight": 14,
                    "maxThrust": 294,
                    "maxSpeedManufacturer": 30,
                    "maximumTiltAngle": 15,
                },
                "algorithmScripts": ["DronePIDControlled", "CircleTarget"],
                "behaviorParams": {"CircleTarget": {"radius": 15, "speed": 6, "altitude": 10}},
            }
        ],
        "world": {
            "size": [500, 500],
            "city": {"seed": 7, "blocksX": 5, "blocksY": 5, "maxHeight": 40},
            "pads": pads,
        },
        "spawn": [{"group": "A", "pads": [p["name"] for p in pads]}],
    }


def measure(n: int, sim_seconds: float, layout: str = "grid") -> tuple[float, float, float, float]:
    """(wall s, simulated s, compile s, CPU s of this process) of a run after a 1 s warm-up (JIT, climb)."""
    scn, _ = from_dict(scenario(n, layout))
    t0 = time.perf_counter()
    sim = Simulation(scn, record=False)
    compile_s = time.perf_counter() - t0
    sim.step(int(1.0 / sim.dt))
    steps = round(sim_seconds / sim.dt)
    t0, c0 = time.perf_counter(), time.process_time()
    sim.step(steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim.close()
    return wall, steps * sim.dt, compile_s, cpu


#: MuJoCo timers reported by --profile (µs per physics step)
MJ_TIMERS = {
    "mj_step": mujoco.mjtTimer.mjTIMER_STEP,
    "mj_kinematics": mujoco.mjtTimer.mjTIMER_POS_KINEMATICS,
    "mj_collision": mujoco.mjtTimer.mjTIMER_POS_COLLISION,
    "mj_broadphase": mujoco.mjtTimer.mjTIMER_COL_BROAD,
    "mj_narrowphase": mujoco.mjtTimer.mjTIMER_COL_NARROW,
    "mj_velocity": mujoco.mjtTimer.mjTIMER_VELOCITY,
    "mj_constraint": mujoco.mjtTimer.mjTIMER_CONSTRAINT,
    "mj_advance": mujoco.mjtTimer.mjTIMER_ADVANCE,
}


def profile(n: int, sim_seconds: float, layout: str = "grid") -> dict[str, float]:
    """CPU µs per tick of every stage (timed one by one) and MuJoCo's timers (wall), after a 1 s warm-up."""
    scn, _ = from_dict(scenario(n, layout))
    sim = Simulation(scn, record=False)
    sim.step(int(1.0 / sim.dt))
    d = sim.state.data
    for t in d.timer:
        t.duration, t.number = 0.0, 0
    steps = round(sim_seconds / sim.dt)
    acc: collections.Counter[str] = collections.Counter()
    for _ in range(steps):
        k = sim.k
        for s in sim.stages:
            if k % s.every == 0:
                t0 = time.thread_time()  # CPU time of this thread: steadier than wall time under load
                s.fn()
                acc[s.name] += time.thread_time() - t0
        sim.k = k + 1
    out = {name: round(v / steps * 1e6, 2) for name, v in acc.items()}
    out.update({name: round(d.timer[int(t)].duration / steps * 1e6, 2) for name, t in MJ_TIMERS.items()})
    sim.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", default="1,10,100,1000", help="comma-separated fleet sizes, e.g. 1,100,10000")
    ap.add_argument("--seconds", type=float, default=None, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="add µs per tick per stage")
    ap.add_argument("--layout", default="grid", help=f"comma-separated pad layouts out of {LAYOUTS}")
    a = ap.parse_args()
    out = []
    for n, layout in ((int(x), lay) for x in a.n.split(",") for lay in a.layout.split(",")):
        secs = a.seconds or (20.0 if n <= 10 else 10.0 if n <= 100 else 2.0 if n <= 1000 else 0.5)
        runs = [measure(n, secs, layout) for _ in range(a.repeat)]
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[3] for r in runs)
        sim_s = runs[0][1]
        row = {
            "name": "flight_circles_city_250hz",
            "n": n,
            "layout": layout,
            "drone_steps_per_s": round(n * sim_s / 0.004 / wall),
            "us_per_drone_step": round(wall / (n * sim_s / 0.004) * 1e6, 3),
            "cpu_us_per_drone_step": round(cpu / (n * sim_s / 0.004) * 1e6, 3),
            "rtf": round(sim_s / wall, 2),
            "wall_s": round(wall, 3),
            "sim_s": sim_s,
            "compile_s": round(statistics.median(r[2] for r in runs), 2),
            "repeat": a.repeat,
        }
        if a.profile:
            row["profile"] = profile(n, secs, layout)
        out.append(row)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
