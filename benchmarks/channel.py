"""Benchmark of the channel link-table update (RSSI, SNR, PER, rate, line of sight) over a procedural city.

Prints to stdout only a JSON list, one object per configuration: ``name``, ``n`` (vehicles), ``m`` (peers:
base stations, or n for all pairs), ``los``, ``link_table_ms`` (median of ``runs`` timed updates after
warm-up) and ``min_ms``. Run: ``PYTHONPATH=src python benchmarks/channel.py``.

City: a 1 km square of 10 x 10 blocks (100 m pitch, 20 m streets), four buildings per block (400 boxes),
10-60 m tall, footprints 24-38 m, yaw within +-0.2 rad, from a seeded generator.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable

import numpy as np

from skyemu.net.channel import BuildingGrid, PropagationConfig, Radio, compute_links

SEED = 20240601
RUNS = 15
WARMUP = 3


def procedural_city(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """400 boxes: (center (B, 3), half_size (B, 3), yaw (B,)) on a 1 km square."""
    centers, halves, yaws = [], [], []
    block, street = 100.0, 20.0
    lot = (block - street) / 2
    for bx in range(10):
        for by in range(10):
            for i in range(2):
                for j in range(2):
                    cx = bx * block + street / 2 + (i + 0.5) * lot
                    cy = by * block + street / 2 + (j + 0.5) * lot
                    hz = rng.uniform(10.0, 60.0) / 2
                    centers.append((cx, cy, hz))
                    halves.append((*rng.uniform(12.0, 19.0, 2), hz))
                    yaws.append(rng.uniform(-0.2, 0.2))
    return np.array(centers), np.array(halves), np.array(yaws)


def drones(rng: np.random.Generator, grid: BuildingGrid, n: int) -> np.ndarray:
    """n positions over the city at 20-120 m, none inside a building."""
    out = np.empty((0, 3))
    while len(out) < n:
        p = np.column_stack([rng.uniform(0, 1000, n), rng.uniform(0, 1000, n), rng.uniform(20, 120, n)])
        out = np.concatenate([out, p[grid.building_at(p) < 0]])
    return out[:n]


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    """(median, min) wall time of fn in ms over RUNS runs after WARMUP runs."""
    for _ in range(WARMUP):
        fn()
    times = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), min(times)


def main() -> None:
    rng = np.random.default_rng(SEED)
    center, half, yaw = procedural_city(rng)
    t0 = time.perf_counter()
    grid = BuildingGrid(center, half, yaw, cell_size_m=1.0)
    build_ms = (time.perf_counter() - t0) * 1e3
    fleet = drones(rng, grid, 1000)
    # five base stations on 35 m masts at street intersections
    stations = np.array(
        [[200, 200, 35], [800, 200, 35], [500, 500, 35], [200, 800, 35], [800, 800, 35]], float
    )
    a2g = PropagationConfig(model="airToGround", environment="urban")
    v2v = PropagationConfig(model="logDistance", exp=2.5)
    r100, r1000, r5 = Radio(n=100), Radio(n=1000), Radio(n=5)
    configs = [
        ("all_pairs_los", 100, 100, True, lambda: compute_links(fleet[:100], None, r100, None, v2v, grid)),
        (
            "to_5_base_stations_los",
            1000,
            5,
            True,
            lambda: compute_links(fleet, stations, r1000, r5, a2g, grid),
        ),
        ("to_5_base_stations_no_los", 1000, 5, False, lambda: compute_links(fleet, stations, r1000, r5, a2g)),
        ("all_pairs_no_los", 1000, 1000, False, lambda: compute_links(fleet, None, r1000, None, v2v)),
    ]
    results = []
    for name, n, m, los, fn in configs:
        median_ms, min_ms = timed(fn)
        entry = {"name": name, "n": n, "m": m, "los": los, "link_table_ms": round(median_ms, 3)}
        entry.update({"min_ms": round(min_ms, 3), "runs": RUNS, "buildings": len(center), "cell_size_m": 1.0})
        if los:
            entry["grid_build_ms"] = round(build_ms, 3)
        results.append(entry)
    results.append(messages_benchmark(fleet, stations, grid))
    third = third_scenario()
    if third is not None:
        results.append(third)
    print(json.dumps(results, indent=2))


def messages_benchmark(fleet: np.ndarray, stations: np.ndarray, grid: BuildingGrid, n: int = 100) -> dict:
    """Simulated network throughput: 300-byte datagrams (uplink status, downlink, drone-to-drone) between 100
    drones and 5 stations over the city, link table refreshed at 20 Hz; median of 5 runs."""
    from skyemu.net.simnet import NetParams, SimNetwork
    from skyemu.net.transport import GATEWAY

    pos = fleet[:n]
    per_tick, ticks = 200, 50
    rates = []
    for run in range(5):
        net = SimNetwork(
            [f"D{i}" for i in range(n)], [f"bs{j}" for j in range(len(stations))], stations, Radio(n=n),
            Radio(n=len(stations)), PropagationConfig(model="airToGround"), grid, NetParams(), run,
        )  # fmt: skip
        rng = np.random.default_rng(run)
        src = rng.integers(0, n, (ticks, per_tick))
        t0 = time.perf_counter()
        t = 0.0
        for k in range(ticks):
            net.update(t, pos)
            for j, s in enumerate(src[k]):
                dst = GATEWAY if j % 3 else (n + int(s) % len(stations) if j % 2 else (int(s) + 1) % n)
                net.send(int(s), dst, b"x" * 236)
            t += 0.05
            net.advance(t)
        net.advance(t + 10)
        rates.append(ticks * per_tick / (time.perf_counter() - t0))
    return {
        "name": "simnet_messages",
        "n": n,
        "m": len(stations),
        "messages_per_s": round(statistics.median(rates)),
        "messages": ticks * per_tick,
        "includes_link_updates": True,
    }


def third_scenario(duration: float = 300.0, repeat: int = 3) -> dict | None:
    """The third scenario as ``skyemu run scenarios/third.json`` runs it: its own network section (simulated
    mode), recorded into a temporary run folder (telemetry, events, network files, missions.csv, summary; no
    plots), ``duration`` simulated seconds; ``wall_s`` is the median of ``repeat`` runs (world compile
    included) after a short warm-up, ``rtf`` = simulated / wall seconds."""
    import tempfile
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scenarios" / "third.json"
    if not path.exists():
        return None
    import skyemu
    from skyemu.sim import Simulation

    def once(seconds: float) -> tuple[float, dict]:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            sim = Simulation(skyemu.load(path), out_dir=Path(d) / "run", duration=seconds)
            summary = sim.run()
            return time.perf_counter() - t0, summary

    once(5.0)  # warm-up: numba caches, imports
    runs = [once(duration) for _ in range(repeat)]
    wall = statistics.median(r[0] for r in runs)
    s = runs[0][1]
    net = s.get("network", {})
    mis = net.get("missions", {})
    return {"name": "third_scenario_network", "n": s["n_vehicles"], "sim_s": duration, "repeat": repeat,
            "wall_s": round(wall, 3), "rtf": round(duration / wall, 2),
            "walls_s": [round(r[0], 3) for r in runs],
            "network_mode": net.get("mode"), "messages_sent": net.get("messages_sent"), "pdr": net.get("pdr"),
            "missions_sent": mis.get("missions_sent"), "missions_received": mis.get("missions_received"),
            "missions_completed": s["logistics"]["missions_completed"],
            "time_out_of_coverage_s": net.get("time_out_of_coverage_s")}  # fmt: skip


if __name__ == "__main__":
    main()
