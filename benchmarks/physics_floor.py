"""MuJoCo's own cost per free body: ``mj_step`` alone on a synthetic fleet over a synthetic city.

What the flight benchmark's physics stage cannot go below, and which MuJoCo-side levers move it. The fleet
is ``n`` free bodies shaped as the engine's drones (a collision box and four rotor-disc cylinders: five
geoms, :func:`skyemu.model.world._add_drone`) flying at 60 m over 800 building boxes, sleeping on (as
:func:`~skyemu.model.world.compile_world` sets it), no gravity, each body with its own constant velocity so
none sleeps and none touches another. Variants (``--variants``, comma-separated):

* ``base``: as above, pads jittered ±2 m on a 6 m lattice;
* ``grid``: the same lattice without jitter and every body with the same velocity (lockstep);
* ``one_geom``: the box only (what the four rotor geoms cost);
* ``flags``: springs, dampers, actuation, sensors and control clamping disabled (none exist here);
* ``threadpool``: ``mju_threadpool(d, 2)`` (does ``mj_step`` use MuJoCo's thread pool?);
* ``two_shards``: two models of ``n/2`` bodies each, stepped by two Python threads at once (does
  ``mj_step`` release the GIL; the CPU time is summed over both threads).

Prints a JSON list, one object per variant: ``cpu_us_per_drone_step`` (this process's CPU time over all
threads), ``us_per_drone_step`` (wall), ``main_thread_cpu_us_per_drone_step`` and ``mujoco`` (version).
Usage: ``python benchmarks/physics_floor.py [--n 2000] [--steps 200] [--variants base,one_geom]``.
"""

from __future__ import annotations

import argparse
import json
import threading
import time

import mujoco
import numpy as np

VARIANTS = ("base", "grid", "one_geom", "flags", "threadpool", "two_shards")
_DSBL = (
    mujoco.mjtDisableBit.mjDSBL_SPRING
    | mujoco.mjtDisableBit.mjDSBL_DAMPER
    | mujoco.mjtDisableBit.mjDSBL_ACTUATION
    | mujoco.mjtDisableBit.mjDSBL_SENSOR
    | mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL
)


def build(
    n: int, seed: int, jitter: float, geoms: int, lockstep: bool
) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A model and data of ``n`` drone-shaped free bodies (``geoms`` = 5 or 1 per body) over 800 boxes."""
    spec = mujoco.MjSpec()
    spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    wb = spec.worldbody
    wb.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[500, 500, 0.1])
    city = np.random.default_rng(1)
    for _ in range(800):
        x, y = city.uniform(0, 500, 2)
        wb.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[5, 5, 10], pos=[x, y, 10])
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    for i in range(n):
        dx, dy = rng.uniform(-jitter, jitter, 2)
        b = wb.add_body(pos=[120 + 6 * (i % side) + dx, 120 + 6 * (i // side) + dy + 1000 * seed, 60])
        b.add_freejoint()
        b.mass, b.inertia, b.explicitinertial = 1.0, [0.1, 0.1, 0.1], True
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.16, 0.16, 0.06], mass=0)
        for rx, ry in [(0.33, 0.33), (-0.33, 0.33), (0.33, -0.33), (-0.33, -0.33)][: geoms - 1]:
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.31, 0.012, 0], pos=[rx, ry, 0.03], mass=0)
    nb = n + 1
    spec.memory = int(16e6 + 16000 * nb + 4.5 * nb * nb)  # as skyemu.model.world._size_memory
    m = spec.compile()
    d = mujoco.MjData(m)
    for i in range(n):
        d.qvel[6 * i : 6 * i + 3] = [1.0, 0.5, 0.0] if lockstep else [np.cos(i), np.sin(i), 0.0]
    return m, d


def run(variant: str, n: int, steps: int) -> dict[str, object]:
    """Step one variant ``steps`` times after 20 warm-up steps; CPU and wall µs per body-step."""
    kw = {"jitter": 2.0, "geoms": 5, "lockstep": False}
    if variant == "grid":
        kw.update(jitter=0.0, lockstep=True)
    if variant == "one_geom":
        kw.update(geoms=1)
    shards = [build(n // 2, s, **kw) for s in (0, 1)] if variant == "two_shards" else [build(n, 0, **kw)]
    for m, d in shards:
        if variant == "flags":
            m.opt.disableflags |= int(_DSBL)
        if variant == "threadpool":
            mujoco.mju_threadpool(d, 2)
        for _ in range(20):
            mujoco.mj_step(m, d)

    def go(md: tuple[mujoco.MjModel, mujoco.MjData]) -> None:
        for _ in range(steps):
            mujoco.mj_step(*md)

    c0, w0, t0 = time.process_time(), time.perf_counter(), time.thread_time()
    if len(shards) == 1:
        go(shards[0])
    else:
        threads = [threading.Thread(target=go, args=(md,)) for md in shards]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    cpu, wall, main = time.process_time() - c0, time.perf_counter() - w0, time.thread_time() - t0
    per = 1e6 / (steps * n)
    return {
        "name": "physics_floor",
        "variant": variant,
        "n": n,
        "mujoco": mujoco.__version__,
        "cpu_us_per_drone_step": round(cpu * per, 3),
        "us_per_drone_step": round(wall * per, 3),
        "main_thread_cpu_us_per_drone_step": round(main * per, 3),
        "ncon": int(sum(d.ncon for _, d in shards)),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000, help="bodies")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated, out of {VARIANTS}")
    a = ap.parse_args()
    print(json.dumps([run(v, a.n, a.steps) for v in a.variants.split(",")], indent=1))


if __name__ == "__main__":
    main()
