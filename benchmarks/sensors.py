"""Sensor throughput: the batched ray cast and a 100-drone LiDAR run over the procedural city.

Prints a JSON list (medians of ``--repeat`` runs, default 3). Rates and ``rtf`` are per CPU second of this
process (``time.process_time``: one core's worth, robust to other load on the machine); ``*_wall`` are the
same per wall-clock second:

* ``raycast_formation`` — ``rays_per_s`` of :class:`skyemu.sensors.raycast.RayCaster` for the LiDAR
  configuration of the run below: N drones × 360 horizontal rays, 50 m range, all in one call, one core;
* ``raycast_streets`` — the same with the N sensors at 20 m among the buildings (more hits, shorter rays);
* ``mj_multiRay_formation`` — MuJoCo's ``mj_multiRay`` (one call per drone) on the same rays, for reference;
* ``lidar_city_250hz`` — ``rtf`` (simulated / wall seconds) of N drones flying circles over the 5 × 5-block
  city (``benchmarks/flight.py``) each with a 360 × 1 LiDAR at 10 scans/s, 250 Hz physics and control.

Usage: ``python benchmarks/sensors.py [--n 100] [--seconds 10] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from flight import scenario as flight_scenario
from skyemu.scenario import from_dict
from skyemu.sensors.extension import sensors_of
from skyemu.sim import Simulation

RAYS = 360
RANGE = 50.0
SCAN_HZ = 10.0


def lidar_scenario(n: int) -> dict:
    """The flight benchmark's city and circles, every drone with a 360 × 1 LiDAR at 10 scans/s."""
    d = flight_scenario(n)
    d["name"] = f"bench-lidar-{n}"
    p = d["players"][0]
    p["prefabName"] = "prefabDrone1Lidar"
    p["lidarFeatures"] = {
        "lidarRange": RANGE,
        "numRaysHorizontal": RAYS,
        "numRaysVertical": 1,
        "pointsPerSecond": RAYS * SCAN_HZ,
        "logRate": 0,
    }
    return d


def _cast_args(sim: Simulation, origins: np.ndarray):
    lid = sensors_of(sim).lidar
    n = len(origins)
    return (
        origins,
        np.tile(np.eye(3), (n, 1, 1)),
        lid.pattern,
        np.zeros(n, dtype=np.int64),
        np.full(n, RAYS),
        np.full(n, RANGE),
        lid.body[:n],
    )


def rays_per_s(sim: Simulation, origins: np.ndarray, repeat: int) -> float:
    caster = sensors_of(sim).caster
    args = _cast_args(sim, origins)
    out = caster.cast_bundles(*args)
    k = max(3, round(2e6 / (len(origins) * RAYS)))  # about 2·10⁶ rays per timing
    rates, walls = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(k):
            caster.cast_bundles(*args, out=out)
        rates.append(k * len(origins) * RAYS / (time.process_time() - c0))
        walls.append(k * len(origins) * RAYS / (time.perf_counter() - t0))
    return statistics.median(rates), statistics.median(walls)


def multiray_per_s(sim: Simulation, origins: np.ndarray, repeat: int) -> float:
    m, d = sim.model.mj, sim.state.data
    lid = sensors_of(sim).lidar
    vec = np.ascontiguousarray(lid.pattern[:RAYS]).ravel()
    gid = np.zeros(RAYS, dtype=np.int32)
    dist = np.zeros(RAYS)
    rates, walls = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        for s in range(len(origins)):
            mujoco.mj_multiRay(m, d, origins[s], vec, None, 1, int(lid.body[s]), gid, dist, None, RAYS, RANGE)
        rates.append(len(origins) * RAYS / (time.process_time() - c0))
        walls.append(len(origins) * RAYS / (time.perf_counter() - t0))
    return statistics.median(rates), statistics.median(walls)


def street_origins(sim: Simulation, n: int, seed: int = 0) -> np.ndarray:
    """``n`` points at 20 m height in the city, outside every building."""
    rng = np.random.default_rng(seed)
    bs = sim.model.buildings
    out = []
    while len(out) < n:
        p = rng.uniform([10, 10], [440, 440])
        inside = any(
            abs(p[0] - b.center[0]) < b.size[0] / 2 + 1 and abs(p[1] - b.center[1]) < b.size[1] / 2 + 1
            for b in bs
        )
        if not inside:
            out.append([p[0], p[1], 20.0])
    return np.array(out)


def rtf(n: int, seconds: float) -> tuple[float, float, float]:
    """(real-time factor per CPU second, per wall second, cast rays/s inside the run) after a 1 s warm-up."""
    scn, _ = from_dict(lidar_scenario(n))
    sim = Simulation(scn, record=False)
    sim.step(int(1.0 / sim.dt))
    lid = sensors_of(sim).lidar
    r0, w0 = lid.rays_timed, lid.cast_wall_s
    steps = round(seconds / sim.dt)
    t0, c0 = time.perf_counter(), time.process_time()
    sim.step(steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    inner = (lid.rays_timed - r0) / (lid.cast_wall_s - w0)
    sim.close()
    return steps * sim.dt / cpu, steps * sim.dt / wall, inner


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per RTF run")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    n = a.n
    scn, _ = from_dict(lidar_scenario(n))
    sim = Simulation(scn, record=False)
    sim.step(int(2.0 / sim.dt))  # drones climbing into their circles
    b = sensors_of(sim).lidar.body
    formation = sim.state.data.xpos[b].copy()
    streets = street_origins(sim, n)
    out = []
    for name, fn, origins in (
        ("raycast_formation", rays_per_s, formation),
        ("raycast_streets", rays_per_s, streets),
        ("mj_multiRay_formation", multiray_per_s, formation),
    ):
        cpu, wall = fn(sim, origins, a.repeat)
        out.append({"name": name, "n": n * RAYS, "rays_per_s": round(cpu), "rays_per_s_wall": round(wall)})
    sim.close()
    runs = [rtf(n, a.seconds) for _ in range(a.repeat)]
    out.append(
        {
            "name": "lidar_city_250hz",
            "n": n,
            "rtf": round(statistics.median(r[0] for r in runs), 2),
            "rtf_wall": round(statistics.median(r[1] for r in runs), 2),
            "rays_per_s_wall": round(statistics.median(r[2] for r in runs)),
            "sim_s": a.seconds,
            "scan_hz": SCAN_HZ,
            "rays_per_scan": RAYS,
            "repeat": a.repeat,
        }
    )
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
