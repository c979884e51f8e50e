"""Emulation benchmarks (root): bring-up / teardown of 100 nodes, RTT added by the medium over a direct
veth baseline, TCP goodput through the medium (iperf3, if installed), and ``max_realtime_drones``: the largest
fleet whose paced run (``EmuBackend``, every drone sending a 10 Hz status report to the base station through
the medium) keeps p99 tick lateness under one tick (``--drones 50,100,150``), with the ping p50/p99 from
a drone to the base station during the run and the medium process's CPU share. ``--only-flood``: airtime
fairness (a flooding drone vs another drone's ping). ``--baseline-python /work/wt/base/.venv/bin/python``
runs the fleet sizes with the old code and this one alternately (same script, same session).

Prints only a JSON list on stdout: objects with ``name``, ``n`` and the relevant keys among ``up_s``,
``down_s``, ``rtt_added_ms_p50``, ``rtt_added_ms_p99``, ``goodput_mbit_s``, ``max_realtime_drones`` (plus the
raw values used).
Everything is created under one run (names carry the run id) and removed at the end.

    sudo PYTHONPATH=src .venv/bin/python benchmarks/emulation.py [--nodes 100] [--pings 1000]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from skyemu.net.emu import Fleet, LinkTable, MacTiming, Medium, MediumConfig, NodeSpec, Run, exec_in_node
from skyemu.net.emu.nodes import Node
from skyemu.net.emu.nsexec import in_new_netns, remove_netns


def bench_bringup(run: Run, n: int, repeats: int) -> dict[str, Any]:
    """Median bring-up / teardown time of ``n`` nodes (2 base stations)."""
    ups, downs = [], []
    for r in range(repeats):
        specs = [NodeSpec(f"r{r}bs{i}", base_station=True) for i in range(2)]
        specs += [NodeSpec(f"r{r}uav{i}") for i in range(n - 2)]
        fleet = Fleet(run, specs)
        t0 = time.perf_counter()
        fleet.up()
        t1 = time.perf_counter()
        fleet.down()
        t2 = time.perf_counter()
        ups.append(t1 - t0)
        downs.append(t2 - t1)
        time.sleep(0.5)  # let the kernel finish destroying the namespaces before the next round
    return {
        "name": f"bringup_teardown_{n}_nodes",
        "n": n,
        "up_s": round(statistics.median(ups), 4),
        "down_s": round(statistics.median(downs), 4),
        "repeats": repeats,
    }


def veth_pair(run: Run) -> tuple[Node, Node]:
    """Two namespaces joined by a direct veth (no medium), addresses 10.99.0.1/2 — the RTT baseline."""
    from pyroute2 import IPRoute

    rid = run.run_id
    a, b = f"se-{rid}-vetha", f"se-{rid}-vethb"
    run.manifest.record(
        netns=[a, b],
        interfaces=[
            {"name": "veth0", "netns": a, "host_name": None},
            {"name": "veth0", "netns": b, "host_name": None},
        ],
    )
    in_new_netns([a, b], lambda _n: None)
    with IPRoute() as host:
        host.link("add", ifname="veth0", kind="veth", net_ns_fd=a, peer={"ifname": "veth0", "net_ns_fd": b})
    nodes = []
    for k, ns in enumerate((a, b)):
        with IPRoute(netns=ns, flags=0) as ipr:
            ipr.link("set", index=ipr.link_lookup(ifname="lo")[0], state="up")
            w = ipr.link_lookup(ifname="veth0")[0]
            ipr.addr("add", index=w, address=f"10.99.0.{k + 1}", prefixlen=24)
            ipr.link("set", index=w, state="up")
        nodes.append(Node(k, ns, ns, "02:00:00:00:00:00", f"10.99.0.{k + 1}", 24, ifname="veth0", run=run))
    return nodes[0], nodes[1]


def ping_rtts(src: Node, dst_ip: str, count: int, interval: float) -> list[float]:
    """Per-packet RTTs (ms) of ``count`` pings from ``src``."""
    exec_in_node(
        src,
        ["ping", "-n", "-c", "20", "-i", "0.01", dst_ip],  # warm ARP and caches
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    ).wait()
    p = exec_in_node(
        src,
        ["ping", "-n", "-c", str(count), "-i", str(interval), dst_ip],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    out = p.communicate()[0]
    return [float(line.split("time=")[1].split()[0]) for line in out.splitlines() if "time=" in line]


def pct(x: list[float], q: float) -> float:
    """Percentile ``q`` of ``x``."""
    return float(np.percentile(np.asarray(x), q))


def iperf3_goodput(server: Node, client: Node, seconds: float) -> float:
    """TCP goodput (Mbit/s, received) from ``client`` to ``server`` with iperf3."""
    srv = exec_in_node(server, ["iperf3", "-s", "-1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.3)
    cli = exec_in_node(
        client,
        ["iperf3", "-c", server.ip, "-t", str(seconds), "-J"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    out = cli.communicate()[0]
    srv.wait(timeout=10)
    return float(json.loads(out)["end"]["sum_received"]["bits_per_second"]) / 1e6


def flood_fairness(run: Run, rate: str, pings: int, interval: float, rt: bool = True) -> dict[str, Any]:
    """Airtime fairness: ping RTT from drone ``p`` to base station ``bs`` idle, then while drone ``f``
    floods ``bs`` with iperf3 UDP at ``rate`` (beyond the channel's capacity), over the 802.11g medium at
    54 Mbit/s with the scenario default queue bound (``queue_limit`` 1000 frames). Uses only API that the
    session's starting commit also has, so the same script measures both; ``rt=False`` turns off the
    medium's real-time priority where it exists (to separate scheduling from fairness)."""
    extra = {} if rt or "rt_priority" not in MediumConfig.__dataclass_fields__ else {"rt_priority": 0}
    fleet = Fleet(run, [NodeSpec("fbs", base_station=True), NodeSpec("ff"), NodeSpec("fp")]).up()
    mcfg = MediumConfig(timing=MacTiming(), queue_limit=1000, **extra)
    h = Medium(fleet.tap_fds, fleet.macs, LinkTable(3, rate_mbit_s=54.0), mcfg).start("process", run.manifest)
    srv = cli = None
    try:
        bs, fl, pi = fleet[0], fleet[1], fleet[2]
        idle = ping_rtts(pi, bs.ip, pings, interval)
        srv = exec_in_node(bs, ["iperf3", "-s", "-1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(0.3)
        secs = pings * interval + 4.0
        cli = exec_in_node(
            fl,
            ["iperf3", "-u", "-b", rate, "-l", "1400", "-t", f"{secs:.0f}", "-c", bs.ip, "-J"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        time.sleep(1.5)  # queues fill
        busy = ping_rtts(pi, bs.ip, pings, interval)
        out = cli.communicate(timeout=secs + 30)[0]
        srv.wait(timeout=10)
        try:
            gp = float(json.loads(out)["end"]["sum"]["bits_per_second"]) / 1e6
            lost = float(json.loads(out)["end"]["sum"]["lost_percent"])
        except (ValueError, KeyError):
            gp, lost = float("nan"), float("nan")
    finally:
        for p in (cli, srv):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
        h.stop()
        fleet.down()
    med_idle = statistics.median(idle) if idle else float("nan")
    med_busy = statistics.median(busy) if busy else float("nan")
    return {"name": "flood_fairness", "n": len(busy), "flood_rate": rate, "rt_priority": not extra,
            "idle_rtt_ms_p50": round(med_idle, 3), "flood_rtt_ms_p50": round(med_busy, 3),
            "flood_rtt_ms_p99": round(pct(busy, 99), 3) if busy else None,
            "ratio_p50": round(med_busy / med_idle, 2), "ping_loss": round(1 - len(busy) / pings, 3),
            "flood_sent_mbit_s": round(gp, 1), "flood_lost_pct": round(lost, 1)}  # fmt: skip


def realtime_fleet(n: int, seconds: float) -> dict[str, Any]:
    """Paced run of ``n`` drones (resting on pads, the channel recomputed at 20 Hz) each sending its status
    (a JSON report) to one base station 10 times a second over UDP through the medium."""
    from skyemu.net.emu.backend import EmuBackend
    from skyemu.scenario import from_dict
    from skyemu.sim import Simulation

    cols = 20
    pads = [{"name": f"p{i}", "kind": "hub", "pos": [-57 + 6 * (i % cols), -57 + 6 * (i // cols), 0]}
            for i in range(n)]  # fmt: skip
    drone = {
        "prefabName": "prefabDrone1CameraLidar", "group": "A", "type": "Drone",
        "playerFeatures": {"unladenWeight": 14, "approxMaxFlightTime": 20, "maxBatteryCapacity": 3000,
                           "batteryVoltage": 11.1, "maxAltitude": 80, "maxThrust": 294,
                           "maxSpeedManufacturer": 30, "maximumTiltAngle": 15, "propellerMaxRPM": 7000},
        "algorithmScripts": ["DronePIDControlled"],
    }  # fmt: skip
    scn, _ = from_dict({
        "name": f"rt{n}", "duration": seconds + 1, "players": [drone],
        "world": {"size": [400, 400], "origin": [-200, -200], "pads": pads,
                  "baseStations": [{"name": "bs1", "pos": [0, 0, 0], "mastHeight": 10}]},
        "spawn": [{"group": "A", "pads": [p["name"] for p in pads]}],
        "network": {"mode": "emu"},
    })  # fmt: skip
    sim = Simulation(scn, record=False, options={"network": "off"})
    b = EmuBackend(sim, scn.network)
    try:
        b.install_stages()
        tr = b.transport
        got = [0]
        tr.on_receive("bs1", lambda _dg: got.__setitem__(0, got[0] + 1), port=5005)
        for i in range(n):
            tr.call_every(0.1, lambda i=i: tr.send(i, "bs1", {
                "playerName": b.names[i], "t": round(tr.now(), 3),
                "positionOrientation": dict(zip(("longitude", "latitude", "altitude"),
                                                sim.state.pos_w[i].round(3).tolist(), strict=True)),
                "batteryLevel": round(float(sim.state.soc[i]) * 100, 2), "currentState": "idle",
            }, port=5005), first_in_s=0.5 + 1e-3 * i)  # fmt: skip
        sim.step(round(2.0 / sim.dt))  # warm-up: first reports, ARP of every drone, caches
        sim.pacer.lateness.clear()
        ping_cmd = ["ping", "-n", "-i", "0.02", "-w", f"{seconds:.0f}", b.fleet["bs1"].ip]
        pinger = exec_in_node(b.fleet[0], ping_cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                              text=True)  # fmt: skip
        c0 = b.counters()
        cpu0, w0 = _cpu_s(b.medium.pid), time.monotonic()
        sim.step(round(seconds / sim.dt))
        cpu1, w1 = _cpu_s(b.medium.pid), time.monotonic()
        c1 = b.counters()
        medium = {k: int(c1[k].sum() - c0[k].sum()) for k in c1}  # the medium's own counts in the window
        bs = b.names.index("bs1")
        rates = b.links.array("rate_mbit_s")[:n, bs]
        st = sim.pacer.stats()
        sent = tr.stats()["sent"]
        pinger.terminate()
        out = pinger.communicate(timeout=10)[0]
        rtts = [float(ln.split("time=")[1].split()[0]) for ln in out.splitlines() if "time=" in ln]
        tx = [int(ln.split()[0]) for ln in out.splitlines() if "packets transmitted" in ln]
        n_ping = max(1, tx[0] if tx else len(rtts))
    finally:
        b.close()
        sim.close()
    period_ms = sim.pacer.period * 1e3
    return {"n": n, "late_ms_p50": round(st["late_ms_p50"], 3), "late_ms_p99": round(st["late_ms_p99"], 3),
            "late_ms_max": round(st["late_ms_max"], 3), "missed": st["missed"], "ticks": st["ticks"],
            "tick_ms": period_ms, "reports_sent": sent, "reports_received": got[0],
            "ping_bs_ms_p50": round(pct(rtts, 50), 3) if rtts else None,
            "ping_bs_ms_p99": round(pct(rtts, 99), 3) if rtts else None,
            "ping_loss": round(1 - len(rtts) / n_ping, 3),
            "medium_cpu_share": round((cpu1 - cpu0) / (w1 - w0), 3), "medium": medium,
            "rate_to_bs_mbit_s": {"min": float(rates.min()), "p50": float(np.median(rates)),
                                  "max": float(rates.max())},
            "realtime": st["late_ms_p99"] < period_ms}  # fmt: skip


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far."""
    import os

    with open(f"/proc/{pid}/stat") as f:
        rest = f.read().rsplit(")", 1)[1].split()
    return (int(rest[11]) + int(rest[12])) / os.sysconf("SC_CLK_TCK")


def bench_realtime(sizes: list[int], seconds: float, all_sizes: bool = False) -> list[dict[str, Any]]:
    """``max_realtime_drones`` over ``sizes`` (ascending; stops at the first size that misses unless
    ``all_sizes``)."""
    rows = []
    best = 0
    for n in sizes:
        r = realtime_fleet(n, seconds)
        rows.append({"name": f"realtime_status_{n}_drones", **r})
        if not r["realtime"]:
            if all_sizes:
                continue
            break
        best = n
        time.sleep(0.5)
    rows.append({"name": "max_realtime_drones", "n": best, "max_realtime_drones": best,
                 "tested": [r["n"] for r in rows], "seconds": seconds})  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pings", type=int, default=1000)
    ap.add_argument("--interval", type=float, default=0.005)
    ap.add_argument("--iperf-seconds", type=float, default=5.0)
    ap.add_argument("--drones", default="50,100,120,140", help="fleet sizes for max_realtime_drones")
    ap.add_argument("--realtime-seconds", type=float, default=10.0)
    ap.add_argument("--only-realtime", action="store_true")
    ap.add_argument("--all-sizes", action="store_true", help="measure every size even after a miss")
    ap.add_argument("--baseline-python", help="interpreter of the old code: run both, alternating per size")
    ap.add_argument("--only-flood", action="store_true", help="only the airtime-fairness flood test")
    ap.add_argument("--flood-rate", default="200M", help="iperf3 -b of the flooding drone")
    ap.add_argument("--no-rt", action="store_true", help="flood test without the medium's RT priority")
    args = ap.parse_args()
    results: list[dict[str, Any]] = []
    if args.only_flood:
        with tempfile.TemporaryDirectory(prefix="skyemu-bench-") as tmp, Run.create(tmp) as run:
            results.append(flood_fairness(run, args.flood_rate, 200, 0.02, rt=not args.no_rt))
        json.dump(results, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return
    if args.baseline_python:  # before / after, alternating per fleet size, one JSON table
        for n in [int(x) for x in args.drones.split(",")]:
            for label, py in (("before", args.baseline_python), ("after", sys.executable)):
                r = subprocess.run(
                    [py, __file__, "--only-realtime", "--all-sizes", "--drones", str(n),
                     "--realtime-seconds", str(args.realtime_seconds)],
                    capture_output=True, text=True, cwd="/tmp",
                )  # fmt: skip
                try:
                    row = json.loads(r.stdout)[0]
                except (ValueError, IndexError):
                    row = {"name": f"realtime_status_{n}_drones", "error": r.stderr[-500:]}
                results.append({**row, "code": label})
                time.sleep(1.0)
        json.dump(results, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return
    if args.only_realtime:
        results += bench_realtime(
            [int(x) for x in args.drones.split(",")], args.realtime_seconds, all_sizes=args.all_sizes
        )
        json.dump(results, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return
    with tempfile.TemporaryDirectory(prefix="skyemu-bench-") as tmp, Run.create(tmp) as run:
        results.append(bench_bringup(run, args.nodes, args.repeats))
        have_ping = shutil.which("ping") is not None
        have_iperf = shutil.which("iperf3") is not None
        base_a, base_b = veth_pair(run)
        base = ping_rtts(base_a, base_b.ip, args.pings, args.interval) if have_ping else []
        base_gp = iperf3_goodput(base_b, base_a, args.iperf_seconds) if have_iperf else None
        fleet = Fleet(run, [NodeSpec("a"), NodeSpec("b")]).up()
        cases = [
            ("ideal", "process", MacTiming.ideal(), 1e6),
            ("ideal", "thread", MacTiming.ideal(), 1e6),
            ("80211_54mbit", "process", MacTiming(), 54.0),
        ]
        for label, mode, timing, rate in cases:
            links = LinkTable(2, rate_mbit_s=rate)
            h = Medium(fleet.tap_fds, fleet.macs, links, MediumConfig(timing=timing)).start(
                mode, run.manifest
            )
            try:
                if have_ping and base:
                    rtt = ping_rtts(fleet[0], fleet[1].ip, args.pings, args.interval)
                    results.append(
                        {
                            "name": f"rtt_{label}_{mode}",
                            "n": len(rtt),
                            "rtt_added_ms_p50": round(pct(rtt, 50) - pct(base, 50), 4),
                            "rtt_added_ms_p99": round(pct(rtt, 99) - pct(base, 99), 4),
                            "rtt_ms_p50": round(pct(rtt, 50), 4),
                            "rtt_ms_p99": round(pct(rtt, 99), 4),
                            "baseline_veth_rtt_ms_p50": round(pct(base, 50), 4),
                            "baseline_veth_rtt_ms_p99": round(pct(base, 99), 4),
                            "loss": round(1 - len(rtt) / args.pings, 4),
                        }
                    )
                if have_iperf:
                    gp = iperf3_goodput(fleet[1], fleet[0], args.iperf_seconds)
                    results.append(
                        {
                            "name": f"tcp_{label}_{mode}",
                            "n": 1,
                            "goodput_mbit_s": round(gp, 1),
                            "baseline_veth_goodput_mbit_s": round(base_gp or 0.0, 1),
                        }
                    )
            finally:
                h.stop()
        fleet.down()
        for nd in (base_a, base_b):
            remove_netns(nd.netns)
    results += bench_realtime([int(x) for x in args.drones.split(",")], args.realtime_seconds)
    if not have_ping:
        print("ping not installed: RTT benchmarks skipped", file=sys.stderr)
    if not have_iperf:
        print("iperf3 not installed: goodput benchmarks skipped", file=sys.stderr)
    json.dump(results, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
