"""Simulated network core: loss at the predicted distance, handover without flapping, determinism, apps."""

from __future__ import annotations

import numpy as np
import pytest

from skyemu.net.apps.missions import NetworkMissionLink
from skyemu.net.channel import PropagationConfig, Radio, path_loss_db
from skyemu.net.mac import expected_delivery
from skyemu.net.per import per_table, rates_mbit_s
from skyemu.net.simnet import NetParams, SimNetwork
from skyemu.net.transport import BROADCAST, GATEWAY

STATION = np.array([[0.0, 0.0, 10.0]])


def make_net(n=1, stations=STATION, seed=1, **params) -> SimNetwork:
    m = len(stations)
    names = [f"bs{j + 1}" for j in range(m)]
    return SimNetwork(
        [f"DRO{i + 1:03d}A" for i in range(n)], names, stations, Radio(n=n), Radio(n=m),
        PropagationConfig(), None, NetParams(**params), seed,
    )  # fmt: skip


def snr_at(d: float, h: float = 10.0) -> float:
    dist = float(np.hypot(d, h))
    return 14 + 5 + 5 - float(path_loss_db("logDistance", np.array(dist), 2.412e9, exp=3.0)) + 91


def test_drone_flying_away_loses_packets_where_the_model_predicts():
    """Measured PDR of 300-byte uplink datagrams vs the analytic prediction (PER at the chosen rate, 7
    attempts), and association lost where RSSI falls below threshold - hysteresis."""
    net = make_net(threshold_dbm=-90.0, hysteresis_db=3.0)
    got = []
    net.on_receive("bs1", lambda dg: got.append(dg))
    size = 236  # + 64 header bytes = 300 B on the air
    t = 0.0
    measured, predicted, lost_at = [], [], None
    for d in np.arange(50.0, 400.0, 2.0):
        net.update(t, np.array([[d, 0.0, 0.0]]))
        if lost_at is None and not net.connected[0]:
            lost_at = d
        before = len(got)
        for _ in range(40):
            net.send(0, GATEWAY, b"x" * size)
            t += 0.01
            net.advance(t)
        measured.append((len(got) - before) / 40)
        snr = snr_at(d)
        idx, rate, per = per_table("g", 320).lookup(np.array([snr]))
        rate = rate if idx[0] >= 0 else np.array([rates_mbit_s("g").min()])
        p = expected_delivery(per, 320, rate, "g", retry_limit=7).p_delivered[0]
        predicted.append(p if net.connected[0] else 0.0)
    measured, predicted = np.array(measured), np.array(predicted)
    # association is lost where 24 dBm - PL(d) < -93 dBm
    dists = np.arange(50.0, 400.0, 2.0)
    rssi = np.array([snr_at(d) - 91 for d in dists])
    assert lost_at == pytest.approx(dists[np.argmax(rssi < -93.0)], abs=2.01)
    # where (almost) every datagram must arrive, the losses are as rare as the model says (Poisson, ≤ 4 σ)
    sure = predicted > 0.999
    lost, expected = float(40 * (1 - measured[sure]).sum()), float(40 * (1 - predicted[sure]).sum())
    assert lost <= expected + 4 * np.sqrt(max(expected, 0.25)), (lost, expected)
    assert np.all(measured[predicted == 0.0] == 0.0)
    # binomial agreement everywhere (4 sigma, n = 40)
    sigma = np.sqrt(np.maximum(predicted * (1 - predicted), 0.01) / 40)
    assert np.all(np.abs(measured - predicted) <= 4 * sigma + 1e-9)
    assert measured[0] == 1.0 and measured[-1] == 0.0


def test_one_handover_between_two_stations_no_flapping():
    stations = np.array([[0.0, 0.0, 10.0], [300.0, 0.0, 10.0]])
    cfg = PropagationConfig(model="logNormalShadowing", sigma_db=1.0, decorrelation_m=30.0)
    net = SimNetwork(["D"], ["bs1", "bs2"], stations, Radio(n=1), Radio(n=2), cfg, None,
                     NetParams(hysteresis_db=3.0, min_dwell_s=1.0), 7)  # fmt: skip
    xs = np.arange(0.0, 300.1, 0.5)  # 10 m/s at 20 Hz
    for k, x in enumerate(xs):
        net.update(k * 0.05, np.array([[x, 0.0, 30.0]]))
    kinds = [e["event"] for e in net.events]
    assert kinds == ["attach", "handover"]
    ho = net.events[1]
    assert ho["station"] == "bs2" and ho["previous"] == "bs1"
    x_ho = xs[round(ho["at"] / 0.05)]
    assert 150.0 < x_ho < 200.0  # past the midpoint: bs2 must be 3 dB stronger
    assert net.handovers[0] == 1 and net.time_out_s[0] == 0.0


def run_traffic(seed: int) -> tuple[dict, list]:
    net = make_net(n=3, seed=seed)
    rng = np.random.default_rng(0)
    t = 0.0
    for k in range(200):
        pos = np.column_stack([np.linspace(20, 260, 3) + k, np.zeros(3), np.full(3, 20.0)])
        net.update(t, pos)
        for _ in range(3):
            src = int(rng.integers(0, 3))
            dst = [GATEWAY, (src + 1) % 3, "bs1", BROADCAST][int(rng.integers(0, 4))]
            net.send(src, dst, {"k": k, "src": src})
        net.send("bs1", int(rng.integers(0, 3)), "down")
        t += 0.05
        net.advance(t)
    return net.message_log(), net.events


def test_same_seed_same_log_other_seed_differs():
    a, ea = run_traffic(3)
    b, eb = run_traffic(3)
    c, _ = run_traffic(4)
    assert a == b and ea == eb
    assert len(a["msg"]) > 500
    assert a["recv_t"] != c["recv_t"]


def test_delivery_time_is_queueing_plus_airtime_and_routes():
    net = make_net(n=2, backoff="mean")
    got = []
    for node in ("bs1", "DRO001A", "DRO002A"):
        net.on_receive(node, lambda dg, node=node: got.append((node, dg)))
    net.update(0.0, np.array([[10.0, 0, 0], [20.0, 0, 0]]))
    for _ in range(3):  # three frames back to back: each one waits for the previous
        net.send(0, "bs1", b"a" * 1000)
    net.advance(1.0)
    times = [dg.recv_t for n, dg in got if n == "bs1"]
    assert len(times) == 3 and times[0] < times[1] < times[2]
    gaps = np.diff(times)
    assert gaps == pytest.approx([gaps[0]] * 2, rel=1e-9)  # same airtime each, served in order
    got.clear()
    net.send("bs1", 1, "down")
    net.send(0, 1, "adhoc")
    net.send(1, BROADCAST, "hello")
    net.advance(2.0)
    where = sorted((n, dg.payload) for n, dg in got)
    assert ("DRO002A", "down") in where and ("DRO002A", "adhoc") in where
    assert ("DRO001A", "hello") in where and ("bs1", "hello") in where


def test_missions_acked_retransmitted_and_none_out_of_coverage():
    net = make_net(n=2)
    centre = 2  # bs1
    link = NetworkMissionLink(net, centre, [0, 1], ack_timeout=0.5, max_attempts=4)
    got = {0: [], 1: []}
    statuses = []
    for i in (0, 1):
        link.on_receive(i, lambda m, i=i: got[i].append(m))
    link.on_status(lambda i, s: statuses.append((i, s)))
    pos = np.array([[30.0, 0, 20], [5000.0, 0, 20]])  # drone 1 far outside coverage
    t = 0.0
    net.update(t, pos)
    link.send(0, {"missionId": "m0"})
    link.send(1, {"missionId": "m1"})
    link.report(0, {"missionStatus": "InProgress"})
    for _ in range(100):
        t += 0.05
        net.update(t, pos)
        net.advance(t)
    assert got[0] == [{"missionId": "m0"}] and got[1] == []
    assert statuses == [(0, {"missionStatus": "InProgress"})]
    assert link.missions_undeliverable == 1 and link.missions_received == 1
    # late delivery: drone 1 comes back into coverage while the centre still retries
    link.max_attempts = 100
    link.send(1, {"missionId": "m2"})
    for k in range(60):
        t += 0.05
        if k == 30:
            pos = np.array([[30.0, 0, 20], [40.0, 0, 20]])
        net.update(t, pos)
        net.advance(t)
    assert got[1] == [{"missionId": "m2"}]
    assert link.latencies_s[-1] > 1.0
