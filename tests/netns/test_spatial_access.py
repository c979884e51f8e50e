"""Spatial channel access through real programs (root): carrier sense per node, so two cells that cannot
hear each other each keep their whole channel, while hidden terminals (A and C both heard by B, not by each
other) collide at B as often as the medium's timing model predicts."""

from __future__ import annotations

import json
import shutil
import subprocess
import time

import numpy as np
import pytest
from tests.netns.conftest import needs_netns
from tests.netns.test_emu_backend import _predict_goodput, backends, place, scenario, static_arp  # noqa: F401

pytestmark = [needs_netns, pytest.mark.skipif(shutil.which("iperf3") is None, reason="iperf3 not installed")]

UDP_PAYLOAD = 1472  # bytes: one 1514-byte Ethernet frame per datagram


def _udp_flows(b, flows, seconds):
    """Run iperf3 UDP flows ``[(client, server, port, offered Mbit/s)]`` at the same time; returns each
    flow's ``(goodput Mbit/s at the receiver, datagrams sent, lost fraction)``."""
    servers = [
        b.fleet.exec(srv, ["iperf3", "-s", "-1", "-p", str(port)], stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL)
        for _, srv, port, _ in flows
    ]  # fmt: skip
    time.sleep(0.4)
    clients = [
        b.fleet.exec(cli, ["iperf3", "-c", b.fleet[srv].ip, "-p", str(port), "-u", "-b", f"{mbit}M", "-l",
                           str(UDP_PAYLOAD), "-t", str(seconds), "-J"],
                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        for cli, srv, port, mbit in flows
    ]  # fmt: skip
    out = []
    for c in clients:
        s = json.loads(c.communicate(timeout=seconds + 30)[0])["end"]["sum"]
        lost = s["lost_percent"] / 100
        out.append((s["bits_per_second"] * (1 - lost) / 1e6, int(s["packets"]), lost))
    for s in servers:
        s.wait(timeout=10)
    return out


def _cells(backends, name, bs_x, drones):  # noqa: F811
    """A backend with base stations at x = ``bs_x`` (ground, 2 m masts) and the two drones at ``drones``."""
    stations = tuple((f"bs{k + 1}", (x, 0.0, 0.0)) for k, x in enumerate(bs_x))
    _sim, b = backends(scenario(n_drones=2, stations=stations), name=name)
    static_arp(b)
    place(b, np.asarray(drones, float))
    return b


def test_two_separated_cells_keep_their_goodput_and_two_overlapping_cells_share_it(backends):  # noqa: F811
    """D1 → bs1 and D2 → bs2 at 180 m (12 Mbit/s), both saturating. Cells 580 m apart (no node hears the
    other cell): D2's goodput with D1 flooding is its goodput alone. The same flows with every node hearing
    every other (the cells 100 m apart): one channel, shared in equal airtime — each gets about half."""
    d1, d2, s1, s2 = 0, 1, 2, 3
    offered, secs = 20.0, 3
    res = {}
    for layout, bs_x, drones in (
        ("apart", (-190.0, 190.0), [[-370.0, 0.0, 2.0], [370.0, 0.0, 2.0]]),
        ("close", (-50.0, 50.0), [[-50.0, 180.0, 2.0], [50.0, 180.0, 2.0]]),
    ):
        b = _cells(backends, layout, bs_x, drones)
        cca, rate = b.links.array("cca"), b.links.array("rate_mbit_s")
        assert rate[d1, s1] == rate[d2, s2] == 12.0
        other = cca[[d1, s1]][:, [d2, s2]]  # does anyone of cell 1 sense anyone of cell 2?
        assert (not other.any()) if layout == "apart" else (cca[d1, d2] and cca[d2, d1])
        alone = _udp_flows(b, [("DRO002A", "bs2", 5301, offered)], secs)[0][0]
        per = float(b.links.array("per")[d2, s2])
        predicted = _predict_goodput(per, 12.0, b.timing.retry_limit, UDP_PAYLOAD - 8, UDP_PAYLOAD + 42)
        assert alone == pytest.approx(predicted, rel=0.12), (alone, predicted)  # the medium's timing model
        both = _udp_flows(b, [("DRO001A", "bs1", 5302, offered), ("DRO002A", "bs2", 5303, offered)], secs)
        res[layout] = (alone, both[0][0], both[1][0])
        b.close()
    alone, g1, g2 = res["apart"]
    assert alone > 5.0, res  # saturated: the channel, not the offered load, limits it
    assert g2 >= 0.85 * alone and g1 >= 0.85 * alone, res  # independent cells: no loss of goodput
    alone, g1, g2 = res["close"]
    assert g1 + g2 == pytest.approx(alone, rel=0.15), res  # one channel's worth in all ...
    assert g1 == pytest.approx(alone / 2, rel=0.25) and g2 == pytest.approx(alone / 2, rel=0.25), res


def _exchange_s(b, nbytes, rate, n=20000):
    """Mean channel time (s) of one successful unicast exchange (DIFS, backoff, DATA, SIFS, ACK) in the
    medium's timing model: the interval during which a hidden transmission overlaps it."""
    u = iter(np.random.default_rng(4).random(4 * n).tolist())
    air = [b.timing.unicast(nbytes, rate, 0.0, True, lambda: next(u))[2] for _ in range(n)]
    return float(np.mean(air)) * 1e-6


# a UDP sender with exponential gaps (Poisson departures) and a counting receiver, run inside the nodes
SENDER = """
import random, socket, sys, time
dst, port, rate, secs, seed = sys.argv[1], int(sys.argv[2]), *map(float, sys.argv[3:5]), int(sys.argv[5])
rng, s, n = random.Random(seed), socket.socket(socket.AF_INET, socket.SOCK_DGRAM), 0
t, end = time.monotonic(), time.monotonic() + secs
while t < end:
    t += rng.expovariate(rate)
    time.sleep(max(0.0, t - time.monotonic()))
    s.sendto(n.to_bytes(4, "big") + bytes(PAYLOAD - 4), (dst, port))
    n += 1
print(n)
""".replace("PAYLOAD", str(UDP_PAYLOAD))
RECEIVER = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("0.0.0.0", int(sys.argv[1])))
s.settimeout(float(sys.argv[2]))
got = set()
try:
    while True:
        got.add(int.from_bytes(s.recv(2048)[:4], "big"))
except TimeoutError:
    pass
print(len(got))
"""


def _poisson_flows(b, flows, seconds):
    """UDP flows ``[(sender, receiver, port, datagrams/s)]`` with Poisson departures, all at once; returns
    ``[(sent, received)]``."""
    import sys

    rx = [b.fleet.exec(dst, [sys.executable, "-c", RECEIVER, str(port), "1.5"], stdout=subprocess.PIPE,
                       text=True) for _, dst, port, _ in flows]  # fmt: skip
    time.sleep(0.5)
    tx = [b.fleet.exec(src, [sys.executable, "-c", SENDER, b.fleet[dst].ip, str(port), str(rate),
                             str(seconds), str(k)], stdout=subprocess.PIPE, text=True)
          for k, (src, dst, port, rate) in enumerate(flows)]  # fmt: skip
    sent = [int(p.communicate(timeout=seconds + 30)[0]) for p in tx]
    got = [int(p.communicate(timeout=30)[0]) for p in rx]
    return list(zip(sent, got, strict=True))


def test_hidden_terminals_collide_at_the_receiver_as_the_model_predicts(backends):  # noqa: F811
    """A and C 180 m either side of B (12 Mbit/s to B), 360 m apart (below each other's CCA threshold), send
    UDP to B at 100 and 73 datagrams/s (Poisson departures) without MAC retries. A frame of A is lost when
    one of C's starts within (T_A + T_C) of its start — the exchanges overlap and B gets each at 0 dB SINR:
    pure ALOHA, loss_A = 1 − (1 − PER)·exp(−λ_C (T_A + T_C)), and the same for C with A's rate, with T the
    model's mean exchange time. The loss the receiving program counts and the medium's collision counter
    both match. With C beside A (they sense each other) nothing collides."""
    frame = UDP_PAYLOAD + 42  # bytes on the air: 1472 + UDP 8 + IP 20 + Ethernet 14
    rates = (100.0, 73.0)
    res = {}
    for layout, drones in (
        ("hidden", [[-180.0, 0.0, 2.0], [180.0, 0.0, 2.0]]),
        ("sensing", [[-180.0, 0.0, 2.0], [-180.0, 20.0, 2.0]]),
    ):
        _sim, b = backends(scenario(n_drones=2, stations=(("bs1", (0.0, 0.0, 0.0)),),
                                    network={"mac": {"retryLimit": 1}}), name=layout)  # fmt: skip
        static_arp(b)
        place(b, np.asarray(drones, float))
        cca, rate, per = b.links.array("cca"), b.links.array("rate_mbit_s"), b.links.array("per")
        assert rate[0, 2] == rate[1, 2] == 12.0 and cca[0, 2] and cca[1, 2]  # B hears both
        assert cca[0, 1] == cca[1, 0] == (layout == "sensing")
        time.sleep(0.3)
        c0 = b.counters()
        out = _poisson_flows(b, [("DRO001A", "bs1", 5311, rates[0]), ("DRO002A", "bs1", 5312, rates[1])], 5.0)
        time.sleep(0.3)
        c1 = b.counters()
        tx, coll = (c1["tx"] - c0["tx"])[:, 2], (c1["collided"] - c0["collided"])[:, 2]
        t_x = _exchange_s(b, frame, 12.0)
        r = res[layout] = {"sent_received": out, "tx": tx[:2].tolist(), "collided": coll[:2].tolist()}
        lam = [sent / 5.0 for sent, _ in out]  # the departure rates the senders achieved
        for i in (0, 1):
            window = 1 - np.exp(-lam[1 - i] * 2 * t_x) if layout == "hidden" else 0.0
            expected = 1 - (1 - per[i, 2]) * (1 - window)
            sent, got = out[i]
            r[f"expected_{i}"] = (float(window), float(expected))
            assert tx[i] >= sent  # (plus the odd ARP / IPv6 frame)
            assert coll[i] / sent == pytest.approx(window, abs=0.03 + 0.15 * window), res  # medium counter
            assert 1 - got / sent == pytest.approx(expected, abs=0.03 + 0.15 * expected), res  # receiver
        b.close()
    assert min(res["hidden"]["collided"]) > 50 and res["sensing"]["collided"] == [0, 0], res
