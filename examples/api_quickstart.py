"""Python API in a few lines: load a scenario, step it, read the state, move a target, run to the end.

Usage: ``.venv/bin/python examples/api_quickstart.py [OUT_DIR]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import skyemu

ROOT = Path(__file__).resolve().parents[1]


def main(out_dir: str = "runs/api-quickstart") -> dict:
    scn = skyemu.load(ROOT / "scenarios" / "first.json")
    with skyemu.Simulation(scn, out_dir=out_dir, duration=20.0) as sim:
        sim.step(250)  # one simulated second at 250 Hz
        print(f"t = {sim.t:.2f} s, DRO001A at", np.round(sim.state.pos_w[0], 2), "m (ENU)")
        summary = sim.run(until=20.0)
    v = summary["vehicles"]["DRO001A"]
    print(f"flew {v['distance_m']:.1f} m, battery {v['final_battery_pct']:.1f} %, task {v['final_task']}")
    return summary


if __name__ == "__main__":
    main(*sys.argv[1:])
