"""Third scenario run time: ``scenarios/third.json`` (two delivery drones, 18 + 18 pads, city), 300 simulated
s, headless, recording the run folder (telemetry, events, missions.csv, summary; no plots), with the
scenario's own network section (simulated mode) unless ``--network off|sim`` says otherwise.

Prints a JSON list with one object: ``name`` (``third_scenario``), ``n`` (vehicles), ``wall_s`` (median of
``--repeat`` runs, including the world compile), ``rtf`` (simulated / wall seconds), ``missions_completed``.
``network`` (mode), ``pdr``.

``--planner``: instead, the 3-D grid A* (:class:`skyemu.behaviors.logistics.planner.GridPlanner`) in the
third scenario's city: for each start/goal pair (2 m above two pads, below the drones' 100 m ceiling) and
each grid resolution, the median plan time (ms) over ``--repeat`` plans after one warm-up, the route's
legs and length. ``--compare-with DIR`` times the planner module of another checkout (e.g. the session's
baseline) on the same compiled world in the same process, and adds the ratio.
``--city``: instead, ``scenarios/city.json`` (3 × 3 km city, 2000 delivery drones, 10 base stations),
``--seconds`` simulated seconds (default 600) once with the simulated network and once without (``--network``:
only that one): one object per mode with ``wall_s`` (run only), ``setup_s`` (load + compile + start), ``rtf``,
``cpu_s`` (the run's CPU time in this process: steadier than wall time on a shared machine), ``rtf_cpu``,
``missions_generated``, ``missions_completed`` (deliveries), ``pdr``.
Usage: ``python benchmarks/logistics.py [--seconds 300] [--repeat 3] [--network off]``,
``python benchmarks/logistics.py --city [--seconds 600] [--network sim]``,
``python benchmarks/logistics.py --planner [--repeat 5] [--compare-with /work/wt/base]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from skyemu import load
from skyemu.sim import Simulation

ROOT = Path(__file__).resolve().parents[1]


def measure(seconds: float, network: str | None = None) -> tuple[float, dict]:
    """(wall seconds, summary) of one recorded run."""
    scn = load(ROOT / "scenarios" / "third.json")
    opts = {"network": network} if network else {}
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        sim = Simulation(scn, out_dir=Path(d) / "run", duration=seconds, options=opts)
        summary = sim.run()
        wall = time.perf_counter() - t0
    return wall, summary


def bench_city(seconds: float, modes: tuple[str, ...] = ("sim", "off")) -> list[dict]:
    """The city scenario, with and without the simulated network: setup and run wall time, the run's CPU
    time (this process), RTF (wall and CPU), deliveries."""
    rows = []
    for network in modes:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            scn = load(ROOT / "scenarios" / "city.json")
            sim = Simulation(scn, out_dir=Path(d) / "run", duration=seconds, options={"network": network})
            t1, c1 = time.perf_counter(), time.process_time()
            s = sim.run()
            t2, c2 = time.perf_counter(), time.process_time()
        lg = s["logistics"]
        rows.append(
            {
                "name": "city_scenario",
                "n": s["n_vehicles"],
                "network": network,
                "setup_s": round(t1 - t0, 2),
                "wall_s": round(t2 - t1, 2),
                "sim_s": seconds,
                "rtf": round(seconds / (t2 - t1), 4),
                "cpu_s": round(c2 - c1, 2),
                "rtf_cpu": round(seconds / (c2 - c1), 4),
                "missions_generated": lg["missions_generated"],
                "missions_completed": lg["missions_completed"],
                "pdr": s.get("network", {}).get("pdr"),
            }
        )
    return rows


PAIRS = (("hubA", "customer01"), ("hubA", "pickup16"), ("pickup16", "customer18"), ("pickup16", "customer01"))
CEILING = 100.0  # m, the third scenario's maxAltitude


def _planner_module(root: Path | None):
    if root is None:
        from skyemu.behaviors.logistics import planner

        return planner
    path = root / "src" / "skyemu" / "behaviors" / "logistics" / "planner.py"
    spec = importlib.util.spec_from_file_location(f"planner_{abs(hash(str(root)))}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def bench_planner(repeat: int, compare: Path | None) -> list[dict]:
    """Median A* plan times (ms) in the third scenario's world, per pair and resolution."""
    from skyemu.model.world import compile_world

    model = compile_world(load(ROOT / "scenarios" / "third.json"))
    mods = {"this": _planner_module(None)}
    if compare is not None:
        mods["compare"] = _planner_module(compare)
    rows = []
    for res in (4.0, 2.0):
        planners = {k: m.GridPlanner(model, res=res, res_z=res, clearance=3.0, z_top=CEILING + res)
                    for k, m in mods.items()}  # fmt: skip
        for a, b in PAIRS:
            up = np.array([0.0, 0.0, 2.0])
            p, q = np.array(model.pads[a].top_w) + up, np.array(model.pads[b].top_w) + up
            row: dict = {"name": "astar_plan", "world": "third", "res_m": res, "from": a, "to": b}
            for k, gp in planners.items():
                route = gp.plan(p, q, ceiling=CEILING)  # warm-up (numba cache load / compile)
                n = repeat if k == "this" or res == 4.0 else 1  # the slow baseline at 2 m: once
                times = []
                for _ in range(n):
                    t0 = time.perf_counter()
                    route = gp.plan(p, q, ceiling=CEILING)
                    times.append(time.perf_counter() - t0)
                row[f"{k}_ms"] = round(1e3 * statistics.median(times), 3)
                row[f"{k}_legs"] = len(route) - 1
                row[f"{k}_length_m"] = round(
                    sum(float(np.linalg.norm(y - x)) for x, y in itertools.pairwise(route)), 1
                )
            if "compare_ms" in row:
                row["speedup"] = round(row["compare_ms"] / row["this_ms"], 1)
            rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=None, help="simulated s (default 300; --city: 600)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--network", choices=["off", "sim"], default=None)
    ap.add_argument("--planner", action="store_true", help="time the A* planner instead of a run")
    ap.add_argument("--city", action="store_true", help="run scenarios/city.json with and without network")
    ap.add_argument(
        "--compare-with", type=Path, default=None, help="another checkout's planner, side by side"
    )
    a = ap.parse_args()
    if a.planner:
        print(json.dumps(bench_planner(a.repeat, a.compare_with), indent=1))
        return
    if a.city:
        modes = (a.network,) if a.network else ("sim", "off")
        print(json.dumps(bench_city(a.seconds or 600.0, modes), indent=1))
        return
    a.seconds = a.seconds or 300.0
    measure(5.0, a.network)  # warm-up: numba caches, imports
    runs = [measure(a.seconds, a.network) for _ in range(a.repeat)]
    wall = statistics.median(r[0] for r in runs)
    s = runs[0][1]
    out = [
        {
            "name": "third_scenario",
            "n": s["n_vehicles"],
            "wall_s": round(wall, 3),
            "rtf": round(a.seconds / wall, 2),
            "sim_s": a.seconds,
            "repeat": a.repeat,
            "missions_completed": s["logistics"]["missions_completed"],
            "network": s.get("network", {}).get("mode", "off"),
            "pdr": s.get("network", {}).get("pdr"),
        }
    ]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
