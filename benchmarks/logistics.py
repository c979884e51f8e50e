"""Third scenario run time: ``scenarios/third.json`` (two delivery drones, 18 + 18 pads, city), 300 simulated
s, headless, recording the run folder (telemetry, events, missions.csv, summary; no plots), with the
scenario's own network section (simulated mode) unless ``--network off|sim`` says otherwise.

Prints a JSON list with one object: ``name`` (``third_scenario``), ``n`` (vehicles), ``wall_s`` (median of
``--repeat`` runs, including the world compile), ``rtf`` (simulated / wall seconds), ``missions_completed``.
``network`` (mode), ``pdr``.
Usage: ``python benchmarks/logistics.py [--seconds 300] [--repeat 3] [--network off]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--network", choices=["off", "sim"], default=None)
    a = ap.parse_args()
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
