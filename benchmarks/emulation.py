"""Emulation benchmarks (root): bring-up / teardown of 100 nodes, RTT added by the medium over a direct
veth baseline, TCP goodput through the medium (iperf3, if installed).

Prints only a JSON list on stdout: objects with ``name``, ``n`` and the relevant keys among ``up_s``,
``down_s``, ``rtt_added_ms_p50``, ``rtt_added_ms_p99``, ``goodput_mbit_s`` (plus the raw values used).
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nodes", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pings", type=int, default=1000)
    ap.add_argument("--interval", type=float, default=0.005)
    ap.add_argument("--iperf-seconds", type=float, default=5.0)
    args = ap.parse_args()
    results: list[dict[str, Any]] = []
    with Run.create(tempfile.mkdtemp(prefix="skyemu-bench-")) as run:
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
    if not have_ping:
        print("ping not installed: RTT benchmarks skipped", file=sys.stderr)
    if not have_iperf:
        print("iperf3 not installed: goodput benchmarks skipped", file=sys.stderr)
    json.dump(results, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
