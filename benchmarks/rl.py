"""Learning-environment throughput: env-steps/s of ``skyemu/Hover-v0`` with random actions.

Runs 1 single env (``gymnasium.make``) and native vector envs of 16, 256, 1024 and 4096 sub-envs
(``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``), single-threaded, and — side by
side, alternating with ours — the peers' single envs: gym-pybullet-drones' ``HoverAviary`` (the same task)
and PyFlyt's ``QuadX-Hover-v4``, run by the python of a separate virtual environment used only here
(``--peer-python``, default ``/work/wt/peer-venv/bin/python`` or ``$SKYEMU_PEER_PYTHON``; set up with
``python3 -m venv DIR && DIR/bin/pip install PyFlyt`` — gym-pybullet-drones is not on PyPI: install its
source with ``pip install --no-deps`` plus pybullet, gymnasium, scipy, transforms3d). Without that
interpreter the peer rows say ``"absent"``; a peer that is not installed in it is left out.
Each configuration is measured ``--repeat`` times (default 3) for about ``--seconds`` wall seconds;
the median is reported.

Prints a JSON list: ``name``, ``n``, ``env_steps_per_s`` (wall clock) and ``env_steps_per_cpu_s`` (per
CPU second of the process: what one core gives it undisturbed; the machine is shared), with every run,
then a summary row with the ratios of our envs to the peers' single envs (wall and CPU).

    python benchmarks/rl.py [--n 1,16,256,1024,4096] [--seconds 3] [--repeat 3] [--cpu 0]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np

import skyemu.envs  # noqa: F401

PEER_PYTHON = os.environ.get("SKYEMU_PEER_PYTHON", "/work/wt/peer-venv/bin/python")


def steps_per_s(step: Callable[[int], int], seconds: float, warmup: int) -> tuple[float, float]:
    """(env-steps per wall second, env-steps per CPU second of this process) of ``step(k) -> env-steps
    done`` called for about ``seconds`` wall s after ``warmup`` untimed calls (numba kernels, MuJoCo). The
    CPU-time rate is what one core gives when this process has it to itself (the machine is shared)."""
    for k in range(warmup):
        step(k)
    n = calls = 0
    t0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        n += step(calls)
        calls += 1
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0)


#: the peers' loop, run by the peer's interpreter with ``steps_per_s`` above: {setup} makes ``env`` (and its
#: actions); one call = 100 single-env steps with random actions, resets at the episode ends
PEER_LOOP = """
from __future__ import annotations
import json, sys, time
import numpy as np
{setup}
def step(k):
    for _ in range(100):
        _, _, te, tr, _ = env.step(act())
        if te or tr:
            env.reset()
    return 100
{steps_per_s}
print(json.dumps(steps_per_s(step, float(sys.argv[1]), 1)))
env.close()
"""

#: gym-pybullet-drones' HoverAviary with its defaults (RPM action, KIN observation)
HOVERAVIARY = """
from gym_pybullet_drones.envs.HoverAviary import HoverAviary
env = HoverAviary(gui=False, record=False)
env.reset(seed=0)
rng = np.random.default_rng(0)
act = lambda: rng.uniform(-1, 1, (1, 4)).astype(np.float32)
"""

#: PyFlyt's QuadX-Hover-v4 (PyPI ``PyFlyt``; its own hover task, 40 Hz agent)
PYFLYT = """
import gymnasium as gym, PyFlyt.gym_envs
env = gym.make("PyFlyt/QuadX-Hover-v4")
env.reset(seed=0)
env.action_space.seed(0)
act = env.action_space.sample
"""

PEERS = {
    "peer": ("gym-pybullet-drones HoverAviary single env (peer)", HOVERAVIARY),
    "pyflyt": ("PyFlyt QuadX-Hover-v4 single env (peer)", PYFLYT),
}


def ours(num: int, seconds: float) -> tuple[float, float]:
    """Env-steps/s of Hover-v0: the single env (``num`` = 1) or the native vector env of ``num`` sub-envs."""
    rng = np.random.default_rng(0)
    if num == 1:
        env = gym.make("skyemu/Hover-v0")
        env.reset(seed=0)
        acts = rng.uniform(-1, 1, (1000, 4)).astype(np.float32)

        def step(k: int) -> int:
            for j in range(100):
                _, _, te, tr, _ = env.step(acts[(100 * k + j) % 1000])
                if te or tr:
                    env.reset()
            return 100

        warmup = 1
    else:
        env = gym.make_vec("skyemu/Hover-v0", num_envs=num, vectorization_mode="vector_entry_point")
        env.reset(seed=0)
        vacts = rng.uniform(-1, 1, (16, num, 4)).astype(np.float32)

        def step(k: int) -> int:
            env.step(vacts[k % 16])
            return num

        warmup = 5
    try:
        return steps_per_s(step, seconds, warmup)
    finally:
        env.close()


def peer(seconds: float, python: str, setup: str) -> tuple[float, float] | None:
    """Env-steps/s of a peer's env made by ``setup``, run by ``python`` (None when absent or failing)."""
    if not Path(python).exists():
        return None
    import inspect

    code = PEER_LOOP.format(setup=setup, steps_per_s=inspect.getsource(steps_per_s))
    p = subprocess.run(
        [python, "-c", code, str(seconds)],
        capture_output=True,
        text=True,
        timeout=120 + 10 * seconds,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    if p.returncode != 0:
        sys.stderr.write(p.stderr[-2000:])
        return None
    wall, cpu = json.loads(p.stdout.strip().splitlines()[-1])
    return float(wall), float(cpu)


def row(name: str, n: int, vals: list[tuple[float, float]], **extra: object) -> dict:
    """A result row: the medians of the (wall, CPU-time) rates ``vals`` and every run."""
    return {
        "name": name,
        "n": n,
        "env_steps_per_s": round(statistics.median(v for v, _ in vals)),
        "env_steps_per_cpu_s": round(statistics.median(c for _, c in vals)),
        "runs": [round(v) for v, _ in vals],
        "runs_cpu": [round(c) for _, c in vals],
        **extra,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", default="1,16,256,1024,4096", help="vector sizes (1 = the single env)")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--peer-python", default=PEER_PYTHON)
    ap.add_argument("--cpu", type=int, default=None, help="pin ours and the peer to this CPU (one core)")
    args = ap.parse_args()
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})  # inherited by the peer's subprocess
    sizes = [int(x) for x in args.n.split(",")]
    runs: dict[str, list[tuple[float, float]]] = {}
    pair_ratios: list[float] = []  # ours(1024) / HoverAviary measured back to back (the load drifts a lot)
    for _ in range(args.repeat):  # alternate ours and the peers' within each repetition
        got = {k: peer(args.seconds, args.peer_python, setup) for k, (_, setup) in PEERS.items()}
        for k, v in got.items():
            if v is not None:
                runs.setdefault(k, []).append(v)
        for n in sizes:
            v = ours(n, args.seconds)
            runs.setdefault(str(n), []).append(v)
            if n == 1024 and (p := got["peer"]) is not None:
                pair_ratios.append(v[0] / p[0])
    out = [
        row("skyemu Hover-v0 single env" if n == 1 else "skyemu Hover-v0 native vector env", n, runs[str(n)])
        for n in sizes
    ]
    for k, (name, _) in PEERS.items():
        if k in runs:
            out.append(row(name, 1, runs[k], python=args.peer_python))
        else:
            absent = f"not measured with {args.peer_python} (no interpreter there, or the package is missing)"
            out.append({"name": name, "n": 1, "env_steps_per_s": None, "absent": absent})
    med = {k: statistics.median(w for w, _ in v) for k, v in runs.items()}
    med_cpu = {k: statistics.median(c for _, c in v) for k, v in runs.items()}
    summary: dict = {
        "name": "summary",
        "cpu_threads": 1,
        "pinned_cpu": args.cpu,
        "load_note": "machine shared with other jobs",
        "load_avg_1min": os.getloadavg()[0],
    }
    for k in PEERS:
        if k in med:
            for n in sizes:
                summary[f"ratio_{n}_to_{k}_single"] = round(med[str(n)] / med[k], 1)
                summary[f"ratio_{n}_to_{k}_single_cpu"] = round(med_cpu[str(n)] / med_cpu[k], 1)
    if pair_ratios:
        summary["ratio_1024_to_peer_back_to_back_median"] = round(statistics.median(pair_ratios), 1)
    out.append(summary)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
