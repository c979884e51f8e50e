"""Cost of the drone logistics behaviours in the city scenario (``scenarios/city.json``, 2000 drones).

Runs the city for ``--seconds`` simulated seconds (default 60) with the network off (``--network sim`` to keep
it), timing every stage of the tick with the thread's CPU time, and prints a JSON object: ``stages`` (CPU ms
per call of each stage, and its share of the tick's CPU time), ``cpu_s`` / ``wall_s`` of the run (setup
excluded), ``rtf`` (simulated / wall seconds), and the logistics outcome (missions generated / delivered /
completed, a digest of the mission timeline and of the final drone positions, so two checkouts can be
compared for equal results).

Usage: ``python benchmarks/logistics_behaviors.py [--seconds 60] [--network off|sim] [--root DIR]``
(``--root`` runs the ``skyemu`` of another checkout, e.g. a baseline worktree, with this script).
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(seconds: float, network: str, dump: Path | None = None) -> dict:
    """One run of the city: per-stage CPU time, wall / CPU time, RTF and the logistics outcome."""
    import numpy as np

    from skyemu import load
    from skyemu.sim import Simulation

    t0 = time.perf_counter()
    scn = load(ROOT / "scenarios" / "city.json")
    sim = Simulation(scn, record=False, duration=seconds, options={"network": network})
    setup = time.perf_counter() - t0
    steps = round(seconds / sim.dt)
    acc: collections.Counter[str] = collections.Counter()
    calls: collections.Counter[str] = collections.Counter()
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        k = sim.k
        for s in sim.stages:
            if k % s.every == 0:
                t1 = time.thread_time()
                s.fn()
                acc[s.name] += time.thread_time() - t1
                calls[s.name] += 1
        sim.k = k + 1
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    total = sum(acc.values())
    lg = next(e for e in sim.extensions if e.name == "logistics").summary()
    assert lg is not None
    timeline = [
        (m["missionId"], m["vehicle"], m["status"], m["t_assigned"], m["t_delivered"], m["t_completed"])
        for m in lg["missions"]
    ]
    pos = np.round(sim.state.pos_w[: sim.model.n_drones], 3)
    out = {
        "name": "city_logistics_behaviors",
        "network": network,
        "sim_s": seconds,
        "setup_s": round(setup, 2),
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "rtf": round(seconds / wall, 4),
        "stages": {
            n: {"cpu_ms_per_call": round(v / calls[n] * 1e3, 4), "share": round(v / total, 4)}
            for n, v in sorted(acc.items(), key=lambda kv: -kv[1])
        },
        "missions_generated": lg["missions_generated"],
        "missions_delivered": lg["missions_delivered"],
        "missions_completed": lg["missions_completed"],
        "timeline_sha": hashlib.sha256(json.dumps(timeline).encode()).hexdigest()[:16],
        "events": len(sim.events),
        "pos_sha": hashlib.sha256(pos.tobytes()).hexdigest()[:16],
    }
    if dump is not None:  # the raw outcome, to compare two checkouts within float noise
        np.savez(dump, pos=sim.state.pos_w[: sim.model.n_drones], timeline=np.array(timeline, dtype=object))
        Path(str(dump) + ".events.json").write_text(json.dumps(sim.events, default=str))
    sim.close()
    return out


def main() -> None:
    global ROOT
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated s")
    ap.add_argument("--network", choices=["off", "sim"], default="off")
    ap.add_argument("--root", type=Path, default=None, help="run another checkout's skyemu")
    ap.add_argument("--dump", type=Path, default=None, help="save positions, timeline and events here")
    a = ap.parse_args()
    if a.root is not None:
        ROOT = a.root.resolve()
        sys.path.insert(0, str(ROOT / "src"))
    print(json.dumps(run(a.seconds, a.network, a.dump), indent=1))


if __name__ == "__main__":
    main()
