"""Real traffic between node namespaces through the medium (root; ping from iputils)."""

from __future__ import annotations

import shutil
import subprocess
import time

import numpy as np
import pytest

from conftest import Emu, needs_netns, needs_ping, ping
from skyemu.net.emu import NodeSpec

pytestmark = [needs_netns, needs_ping]


def _rx_packets(netns: str) -> int:
    from pyroute2 import IPRoute

    with IPRoute(netns=netns, flags=0) as ipr:
        link = ipr.get_links(ifname="wlan0")[0]
        return int(link.get("stats64")["rx_packets"])


@pytest.mark.parametrize("mode", ["process", "thread"])
def test_ping_through_ideal_medium(emu: Emu, mode: str) -> None:
    from skyemu.net.emu import LinkTable, MacTiming, MediumConfig

    f = emu.fleet(["a", "b"])
    h = emu.medium(f, LinkTable.ideal(2), MediumConfig(timing=MacTiming.ideal()), mode=mode)
    r = ping(f, 0, f[1].ip, 20)
    assert r["loss"] == 0, r["out"]
    assert np.median(r["rtts_ms"]) < 5
    h.stop()
    c = h.counters
    assert c["rx"][0, 1] >= 20 and c["rx"][1, 0] >= 20 and c["lost"].sum() == 0


def test_per_one_blocks_ping(emu: Emu) -> None:
    from skyemu.net.emu import LinkTable

    f = emu.fleet(["a", "b"], static_arp=True)
    per = np.ones((2, 2))
    h = emu.medium(f, LinkTable(2, per=per))
    r = ping(f, 0, f[1].ip, 5, 0.05)
    assert r["received"] == 0
    h.stop()
    assert (
        h.counters["lost"][0, 1] == 5 and h.counters["attempts"][0, 1] == 5 * 7
    )  # retryLimit = 7 attempts each


def test_unreachable_blocks_and_update_restores(emu: Emu) -> None:
    from skyemu.net.emu import LinkTable

    f = emu.fleet(["a", "b"], static_arp=True)
    lt = LinkTable(2, reachable=False)
    emu.medium(f, lt)
    assert ping(f, 0, f[1].ip, 3, 0.05)["received"] == 0
    lt.update(reachable=True)  # pushed at run time, picked up by the running medium
    assert ping(f, 0, f[1].ip, 5, 0.05)["loss"] == 0


def test_broadcast_reaches_only_nodes_with_cca(emu: Emu) -> None:
    from skyemu.net.emu import LinkTable

    f = emu.fleet(["a", "b", "c", "d"])
    cca = np.zeros((4, 4), bool)
    cca[0, 1] = cca[0, 2] = True  # c and b hear a; d does not
    emu.medium(f, LinkTable(4, cca=cca))
    before = [_rx_packets(n.netns) for n in f.nodes]
    p = f.exec(
        0,
        ["ping", "-b", "-n", "-c", "5", "-i", "0.05", "-W", "1", "10.0.255.255"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    p.wait(timeout=20)
    time.sleep(0.1)
    got = [_rx_packets(n.netns) - b for n, b in zip(f.nodes, before, strict=True)]
    assert got[1] >= 5 and got[2] >= 5 and got[3] == 0, got


def test_ping_loss_follows_per_at_three_distances(emu: Emu) -> None:
    from skyemu.net.emu import LinkTable, MacTiming, MediumConfig

    # A base station and three drones at 20, 80 and 140 m; PER per attempt from the caller's channel model
    # (here a fixed table), no retries so ping loss = 1 - (1 - PER)^2 (request and reply).
    per_at = {20.0: 0.0, 80.0: 0.2, 140.0: 0.5}
    f = emu.fleet(["bs", "d20", "d80", "d140"], static_arp=True)
    per = np.zeros((4, 4))
    for k, p in enumerate(per_at.values(), start=1):
        per[0, k] = per[k, 0] = p
    emu.medium(
        f, LinkTable(4, per=per, rate_mbit_s=54.0), MediumConfig(timing=MacTiming(retry_limit=1), seed=7)
    )
    n = 400
    procs = [
        f.exec(
            0,
            ["ping", "-n", "-q", "-c", str(n), "-i", "0.005", "-W", "1", f[k].ip],
            stdout=subprocess.PIPE,
            text=True,
        )
        for k in (1, 2, 3)
    ]
    for (_d, p), proc in zip(per_at.items(), procs, strict=True):
        out = proc.communicate(timeout=60)[0]
        received = int(out.split(" received")[0].rsplit(",", 1)[1])
        loss = 1 - received / n
        expected = 1 - (1 - p) ** 2
        assert abs(loss - expected) < 0.08, (p, loss, expected)


def test_retries_hide_moderate_per(emu: Emu) -> None:
    from skyemu.net.emu import LinkTable

    f = emu.fleet(["a", "b"], static_arp=True)
    emu.medium(f, LinkTable(2, per=0.5))  # 7 retries: loss per direction 0.5^8
    r = ping(f, 0, f[1].ip, 200, 0.005)
    assert r["loss"] < 0.05


def test_pcap_of_delivered_frames_is_readable(emu: Emu, tmp_path: object) -> None:
    from skyemu.net.emu import LinkTable, MediumConfig
    from skyemu.net.pcap import LINKTYPE_IEEE802_11_RADIOTAP, read_pcap

    path = f"{tmp_path}/medium.pcap"
    f = emu.fleet(["a", "b"])
    h = emu.medium(f, LinkTable(2), MediumConfig(pcap_path=path))
    t0 = time.time()
    assert ping(f, 0, f[1].ip, 5, 0.05)["loss"] == 0
    h.stop()
    linktype, recs = read_pcap(path)
    assert linktype == LINKTYPE_IEEE802_11_RADIOTAP
    # radiotap (16 bytes) + 802.11 data header (24) + LLC/SNAP (6) + EtherType, then the IP packet
    body = [fr[16 + 24 + 6 :] for _, fr in recs]
    icmp = [x for x in body if x[:2] == b"\x08\x00" and x[2 + 9] == 1]
    assert len(icmp) == 10  # 5 requests + 5 replies
    assert any(x[:2] == b"\x08\x06" for x in body)  # ARP
    assert all(t0 - 1 < t < time.time() + 1 for t, _ in recs)
    if shutil.which("tcpdump"):
        out = subprocess.run(["tcpdump", "-n", "-r", path], capture_output=True, text=True, check=True).stdout
        assert out.count("ICMP echo request") == 5 and out.count("ICMP echo reply") == 5


@pytest.mark.skipif(shutil.which("iperf3") is None, reason="iperf3 not installed")
def test_flooding_drone_does_not_delay_another(emu: Emu) -> None:
    """Airtime fairness: while drone ``ff`` floods the base station with iperf3 UDP (60 Mbit/s offered,
    twice what the 54 Mbit/s channel carries), drone ``fp``'s ping median to the base station stays within
    3× its idle median, measured in the same test just before and just after the flood (before the airtime
    scheduler: ~1000×, 0.8 s). The idle reference pools both idle phases so a change of host load during
    the test does not decide the outcome."""
    from skyemu.net.emu import LinkTable, MacTiming, MediumConfig

    f = emu.fleet([NodeSpec("fbs", base_station=True), NodeSpec("ff"), NodeSpec("fp")])
    h = emu.medium(f, LinkTable(3, rate_mbit_s=54.0), MediumConfig(timing=MacTiming(), queue_limit=1000))
    bs = f[0]
    ping(f, 2, bs.ip, 20)  # ARP, caches
    idle = ping(f, 2, bs.ip, 100, 0.02)["rtts_ms"]
    srv = f.exec(0, ["iperf3", "-s", "-1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.3)
    cli = f.exec(
        1,
        ["iperf3", "-u", "-b", "60M", "-l", "1400", "-t", "5", "-c", bs.ip],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.0)  # the flooder's queue is full
        busy = ping(f, 2, bs.ip, 100, 0.02, "-w", "10")
        assert cli.poll() is None, "the flood ended before the measurement"
    finally:
        cli.wait(timeout=30)
        srv.wait(timeout=10)
    idle += ping(f, 2, bs.ip, 100, 0.02)["rtts_ms"]
    h.stop()
    c = h.counters
    assert c["dropped_queue"][1, 0] > 500  # the flooder really saturated its queue
    assert c["dropped_queue"][2, 0] == 0
    assert len(idle) >= 198 and busy["loss"] <= 0.02, busy["out"]
    med_idle, med_busy = np.median(idle), np.median(busy["rtts_ms"])
    assert med_busy <= 3 * med_idle, (med_idle, med_busy)
