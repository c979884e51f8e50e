"""Viewer cost: server CPU at a 20 Hz display rate, and the real-time factor with and without the viewer.

For each fleet size (the flight benchmark's city with n drones flying circles):

- ``rtf`` / ``rtf_no_viewer``: simulated / wall seconds as fast as possible (viewer speed "max") with the
  viewer attached and one headless Chromium client connected, and without any viewer.
- ``server_cpu_pct``: extra CPU of the skyemu process (% of one core) caused by the viewer while the run is
  paced at 1× real time with a client connected: process CPU with the viewer minus without, both paced.

Prints a JSON list of {"name", "n", "server_cpu_pct", "rtf", "rtf_no_viewer", "frames_per_s"}.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from flight import scenario
from skyemu.scenario import from_dict
from skyemu.sim import Simulation
from skyemu.viewer.server import CHROMIUM, free_port
from skyemu.viewer.server import HEADLESS_CHROMIUM_ARGS as ARGS


class Client:
    """One headless Chromium page on the viewer (or nothing when Chromium / Playwright are missing)."""

    def __init__(self) -> None:
        self.pw = self.browser = None
        if not os.path.exists(CHROMIUM):
            return
        try:
            from playwright.sync_api import sync_playwright
        except ImportError:
            return
        self.pw = sync_playwright().start()
        self.browser = self.pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)

    def open(self, url: str):
        if self.browser is None:
            return None
        page = self.browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(url)
        page.wait_for_selector("canvas", timeout=60_000)
        return page

    def close(self) -> None:
        if self.browser is not None:
            self.browser.close()
            self.pw.stop()


def run(n: int, sim_s: float, viewer: str | None, client: Client) -> dict[str, float]:
    """Run ``sim_s`` simulated seconds after a warm-up; wall time, process CPU time, frames drawn."""
    scn, _ = from_dict(scenario(n))
    opts = {"viewer": {"port": free_port(), "rate_hz": 20, "speed": viewer}} if viewer else {}
    sim = Simulation(scn, record=False, options=opts)
    ext = next((e for e in sim.extensions if e.name == "viewer"), None)
    page = client.open(ext.url) if ext is not None else None
    if viewer is None and _PACED[0]:
        from skyemu.sim.clock import Pacer

        sim.pacer = Pacer(1.0 / scn.physics.behaviorRate, 1.0)
    sim.step(round(1.0 / sim.dt))  # warm-up: JIT, first frames
    f0 = ext.frames if ext else 0
    w0, c0 = time.perf_counter(), time.process_time()
    steps = round(sim_s / sim.dt)
    sim.step(steps)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    frames = (ext.frames - f0) if ext else 0
    if page is not None:
        page.close()
    sim.close()
    return {"wall": wall, "cpu": cpu, "sim": steps * sim.dt, "frames": frames}


_PACED = [False]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", default="4,200")
    ap.add_argument("--seconds", type=float, default=8.0, help="simulated seconds per measurement")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    stdout, sys.stdout = sys.stdout, sys.stderr  # only the JSON goes to stdout
    client = Client()
    out = []
    try:
        for n in (int(x) for x in args.n.split(",")):
            rtf, rtf0, cpu, fps = [], [], [], []
            for _ in range(args.repeat):
                _PACED[0] = False
                fast = run(n, args.seconds, "max", client)
                base = run(n, args.seconds, None, client)
                rtf.append(fast["sim"] / fast["wall"])
                rtf0.append(base["sim"] / base["wall"])
                _PACED[0] = True
                paced_v = run(n, args.seconds, "1", client)
                paced_0 = run(n, args.seconds, None, client)
                cpu.append(100 * (paced_v["cpu"] / paced_v["wall"] - paced_0["cpu"] / paced_0["wall"]))
                fps.append(paced_v["frames"] / paced_v["wall"])
            out.append(
                {
                    "name": "viewer",
                    "n": n,
                    "server_cpu_pct": round(statistics.median(cpu), 1),
                    "rtf": round(statistics.median(rtf), 2),
                    "rtf_no_viewer": round(statistics.median(rtf0), 2),
                    "frames_per_s": round(statistics.median(fps), 1),
                    "client": client.browser is not None,
                }
            )
    finally:
        client.close()
        sys.stdout = stdout
    print(json.dumps(out))


if __name__ == "__main__":
    main()
