"""Spatial channel access in the simulated network (:mod:`skyemu.net.access`): separated cells reuse the
airtime, hidden terminals collide at the receiver as the rule predicts, a node nobody senses burdens
nobody, and the rule is the emulated medium's (same sensing matrix, same capture decision, same loss)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from skyemu.net import access
from skyemu.net.channel import PropagationConfig, Radio
from skyemu.net.emu.backend import EmuBackend
from skyemu.net.emu.links import LinkTable
from skyemu.net.emu.mac import MacTiming
from skyemu.net.emu.medium import Medium, MediumConfig
from skyemu.net.linkstate import LinkState
from skyemu.net.mac import attempt_times_s, contention
from skyemu.net.per import per_table
from skyemu.net.simnet import NetParams, SimNetwork
from skyemu.net.transport import GATEWAY

FAR = np.array([[1e5, 1e5, 10.0]])  # a base station nobody hears (vehicle-only layouts)
HEADER = 64


def make_net(veh: np.ndarray, stations: np.ndarray = FAR, seed: int = 1, radio: dict | None = None,
             **params: Any) -> SimNetwork:  # fmt: skip
    n, m = len(veh), len(stations)
    return SimNetwork(
        [f"v{i}" for i in range(n)], [f"bs{j + 1}" for j in range(m)], stations,
        Radio(n=n, **(radio or {})), Radio(n=m), PropagationConfig(), None, NetParams(**params), seed,
    )  # fmt: skip


def drive(net: SimNetwork, pos: np.ndarray, sends: Sequence[tuple[float, int, Any]], until: float,
          nbytes: int = 1000, tick: float = 0.05) -> dict[str, list]:  # fmt: skip
    """Send ``nbytes`` on the air (payload + header) at each (t, src, dst); network ticks every ``tick`` s
    with fixed positions; returns the message log."""
    t_tick = 0.0
    net.update(0.0, pos)
    for t, s, d in sorted(sends, key=lambda x: x[0]):
        while t_tick + tick <= t:
            t_tick += tick
            net.update(t_tick, pos)
        net.advance(t)
        net.send(s, d, b"", size_bytes=nbytes - HEADER)
    while t_tick + tick <= until:
        t_tick += tick
        net.update(t_tick, pos)
    net.advance(until)
    return net.message_log()


def periodic(src: int, dst: Any, period: float, until: float, rng: np.random.Generator,
             start: float = 0.1) -> list[tuple[float, int, Any]]:  # fmt: skip
    """One send every ``period`` s from ``start`` to ``until`` (s), each jittered by U(0, period)."""
    k = np.arange(start, until, period)
    return [(float(t), src, dst) for t in k + rng.uniform(0, period, k.size)]


def per_src(log: dict[str, list], name: str, after: float = 0.5) -> tuple[int, int, float]:
    """(sent, delivered, median delay s) of the unicast messages of ``name`` sent after ``after`` s."""
    cols = zip(log["src"], log["recv_t"], log["sent_t"], log["broadcast"], strict=True)
    rows = [(r, s) for src, r, s, b in cols if src == name and not b and s >= after]
    ok = [r - s for r, s in rows if not math.isnan(r)]
    return len(rows), len(ok), float(np.median(ok)) if ok else math.nan


def test_channel_share_is_max_min_fair() -> None:
    """Light neighbours keep their duty, a saturated neighbourhood shares equally, nobody gets less than
    the equal share and the shares of a saturated neighbourhood add up to the channel."""
    assert access.channel_share([]) == 1.0
    assert access.channel_share([0.1, 0.1]) == pytest.approx(0.8)  # 1 - busy
    assert access.channel_share([1.0]) == pytest.approx(0.5)  # a saturated neighbour: half each
    assert access.channel_share([0.9, 0.05]) == pytest.approx(0.475)  # the light one keeps its 5 %
    assert access.channel_share([0.3] * 3) == pytest.approx(0.25)  # four contenders: a quarter each
    assert access.channel_share([0.002] * 1000) == pytest.approx(1 / 1001)


def test_mutually_hidden_neighbours_overlap_instead_of_adding_up() -> None:
    """Neighbours that sense each other take turns (their duties add), neighbours hidden from each other
    transmit independently (busy ``1 - Π(1 - d)``): a station hearing a thousand mutually hidden drones
    at 0.2 % each is idle 13.5 % of the time, not 0 %, and keeps that share."""
    assert access.busy_fraction([0.5, 0.5]) == pytest.approx(1.0)
    assert access.busy_fraction([0.5, 0.5], hidden=1.0) == pytest.approx(0.75)
    assert access.busy_fraction([0.5, 0.5], hidden=0.5) == pytest.approx(0.875)
    assert access.channel_share([1.0, 1.0], hidden=1.0) == pytest.approx((3 - math.sqrt(5)) / 2)  # L = (1-L)²
    assert access.channel_share([0.002] * 1000, hidden=1.0) == pytest.approx(0.998**1000)
    assert access.channel_share([0.3] * 3, hidden=0.0) == pytest.approx(0.25)  # hidden = 0: unchanged
    mutual = np.ones((4, 4), dtype=bool)
    assert access.hidden_fraction([0.1] * 4, mutual) == 0.0
    assert access.hidden_fraction([0.1] * 4, ~mutual) == 1.0
    mutual[0, 1:] = mutual[1:, 0] = False  # node 0 hidden from the other three: 6 of 12 ordered pairs
    assert access.hidden_fraction([0.1] * 4, mutual) == pytest.approx(0.5)


def _star(n: int, tau_s: float) -> access.AirtimeModel:
    """Node 0 (a station, CCA -90 dBm) hears n drones at -60 dBm; the drones (CCA -70 dBm) hear each other
    at -80 dBm: mutually hidden."""
    k = n + 1
    rssi = np.full((k, k), -80.0)  # [rx, tx]
    rssi[0, :] = rssi[:, 0] = -60.0
    cca = np.full(k, -70.0)
    cca[0] = -90.0
    return access.AirtimeModel(cca, np.full(k, -95.0), np.zeros(k, dtype=np.int64),
                               lambda tx, floor: rssi[:, tx], tau_s=tau_s)  # fmt: skip


def test_a_burst_of_reports_does_not_starve_the_next_tick() -> None:
    """A thousand drones report at once (0.3 ms each, one 0.2 s tick, once every 5 s): the duty the next
    tick sees is their average load (moving average over ``tau_s``), so the station keeps most of the
    channel; the last tick's burst alone (``tau_s = 0``) summed over them would leave it 1/1001."""
    shares = {}
    for tau in (access.DUTY_TIME_CONSTANT_S, 0.0):
        acc = _star(1000, tau)
        for period in range(3):  # reports at 0, 5, 10 s; the share is read right after the last burst
            t0 = 5.0 * period
            for v in range(1, 1001):
                acc.offer(v, 3e-4, 1)
            for j in range(25):
                acc.tick(t0 + 0.2 * (j + 1))
                if period == 2 and j == 0:
                    shares[tau] = acc.share(0)
                    d = acc.duty[1:]
                    assert acc.busy[0] == pytest.approx(d.sum())
                    assert acc.share(0) == pytest.approx(access.channel_share(d, hidden=1.0))
        fast = 1.0 if tau == 0 else -math.expm1(-0.2 / tau)  # the burst tick's weight in the average
        assert acc.duty[1] == pytest.approx(fast * 1.5e-3 * math.exp(-4.8 / tau) if tau else 0.0, rel=0.02)
        assert shares[tau] == pytest.approx((1 - fast * 1.5e-3) ** 1000, rel=0.02)  # hidden: they overlap
    assert shares[access.DUTY_TIME_CONSTANT_S] > 0.7
    assert shares[0.0] < 0.25
    assert access.channel_share(np.full(1000, 1.5e-3)) == pytest.approx(1 / 1001)  # summed: starved


def test_waiting_for_a_share_occupies_nobody_else_s_channel() -> None:
    """An exchange stretched by a small channel share (1 ms of airtime over 1 s) is on the air only for its
    last millisecond: a neighbour that senses it defers only then, to the end of the attempt on the air."""
    acc = _star(2, access.DUTY_TIME_CONSTANT_S)
    acc.tick(0.0)
    acc.tick(0.2)  # the station (0) senses drone 1
    acc.transmit(1, 0.2, 1.2, attempts=2, air_s=1e-3)
    assert acc.defer_until(0, 0.5) == 0.5  # drone 1 is still waiting for its share
    assert acc.defer_until(0, 1.1992) == pytest.approx(1.1995)  # its first attempt on the air
    assert acc.defer_until(0, 1.1997) == pytest.approx(1.2)
    assert acc.defer_until(2, 1.1997) == 1.1997  # drone 2 does not sense drone 1
    acc.release(1)
    assert acc.defer_until(0, 1.1997) == 1.1997


# ---------------------------------------------------------------------------------- separated cells
COUNT_FROM, COUNT_TO = 2.0, 3.5  #: counted sends (s): after the 1 s duty average has seen the load


def _two_cells(gap_m: float, cell2_active: bool = True) -> dict[str, tuple[int, int, float]]:
    """Cells of bs1 (at 0) and bs2 (at gap_m), each with two vehicles 5 m from their station sending
    1000-byte uplinks every 1 ms (a third of the channel each); the sends from ``COUNT_FROM`` count."""
    stations = np.array([[0.0, 0.0, 10.0], [gap_m, 0.0, 10.0]])
    pos = np.array([[-5.0, 0, 10], [5.0, 0, 10], [gap_m - 5, 0, 10], [gap_m + 5, 0, 10]])
    net = make_net(pos, stations, queue_limit=50)
    rng = np.random.default_rng(7)
    sends = [
        e for v in (0, 1, 2, 3) if v < 2 or cell2_active for e in periodic(v, GATEWAY, 1e-3, COUNT_TO, rng)
    ]
    log = drive(net, pos, sends, COUNT_TO + 0.5)
    return {f"v{i}": per_src(log, f"v{i}", after=COUNT_FROM) for i in range(4)}


def test_two_separated_cells_have_independent_throughput_and_delay() -> None:
    apart = _two_cells(5000.0)
    alone = _two_cells(5000.0, cell2_active=False)
    together = _two_cells(30.0)  # the same load, but everybody senses everybody: one saturated channel
    for v in ("v0", "v1"):
        sent, ok, delay = apart[v]
        assert ok == sent > 1400  # each cell carries its whole load
        assert ok == alone[v][1]
        assert delay == pytest.approx(alone[v][2], rel=0.1)  # the other cell changes nothing
    for v in ("v2", "v3"):
        assert apart[v][1] == apart[v][0]
    cap = sum(together[v][1] for v in together)
    offered = sum(together[v][0] for v in together)
    assert cap < 0.85 * offered  # one channel cannot carry 4 x 1/3 of its airtime: queues fill, drops
    one = attempt_times_s("g", 1000, 54.0, False)[0] + contention("g", 7)[0][0] / 2 * contention("g", 7)[1]
    assert cap / (COUNT_TO - COUNT_FROM) == pytest.approx(1.0 / one, rel=0.1)  # ... about one channel of it
    assert min(together[v][2] for v in together) > 5 * max(apart[v][2] for v in apart)


# ---------------------------------------------------------------------------------- hidden terminals
def _hidden_layout(cca_ac_dbm: float, a_x: float, c_x: float) -> tuple[np.ndarray, dict]:
    """A (0) at ``a_x``, B (1) at 0, C (2) at ``c_x`` (m); 20 dBm radios; A and C have CCA ``cca_ac_dbm``,
    B -90 dBm."""
    pos = np.array([[a_x, 0, 10], [0.0, 0, 10], [c_x, 0, 10]])
    radio = {"tx_power_dbm": 20.0, "cca_dbm": np.array([cca_ac_dbm, -90.0, cca_ac_dbm])}
    return pos, radio


def _expected_loss(net: SimNetwork, tx: int, rx: int, hidden: int, rate_hz: float, nbytes: int) -> float:
    """Loss of tx's single-attempt frames to rx from the rule: PER and a Poisson hidden stream of
    ``rate_hz`` frames from ``hidden`` over the vulnerable window (its mean attempt + tx's frame)."""
    snr, _ = net.links.air(tx, np.array([rx]))
    length = 64 * math.ceil(nbytes / 64)
    _, rate, per = per_table("g", length).lookup(snr)
    ok_t = attempt_times_s("g", length, float(rate[0]), False)[0]
    snr_h, _ = net.links.air(hidden, np.array([rx]))
    _, rate_h, per_h = per_table("g", length).lookup(snr_h)
    ok_h, fail_h = attempt_times_s("g", length, float(rate_h[0]), False)
    cw, slot = contention("g", 1)
    busy_h = cw[0] / 2 * slot + (1 - per_h[0]) * ok_h + per_h[0] * fail_h
    m = rate_hz * (busy_h + ok_t)
    return 1.0 - (1.0 - float(per[0])) * math.exp(-m)


def test_hidden_terminal_collision_loss_matches_the_rule() -> None:
    """A and C cannot sense each other (CCA -70 dBm; 120 m apart: -72 dBm), B hears both. Equal power at B
    (both 60 m away): every overlap destroys both copies, loss = 1 - exp(-λ (T_C + T_A)) for both; A 10 m
    and C 150 m from B (35 dB weaker, still above B's CCA; A-C -76 dBm): B captures A's frames, only C's
    are lost; with A and C sensing each other (CCA -90) nobody collides."""
    rate, n = 200.0, 0
    for a_x, c_x, cca, lossy in ((-60.0, 60.0, -70.0, "both"), (-10.0, 150.0, -70.0, "C"),
                                 (-60.0, 60.0, -90.0, "none")):  # fmt: skip
        pos, radio = _hidden_layout(cca, a_x, c_x)
        net = make_net(pos, radio=radio, retry_limit=1)
        rng = np.random.default_rng(11)
        sends = periodic(0, 1, 1 / rate, 12.0, rng) + periodic(2, 1, 1 / rate, 12.0, rng)
        log = drive(net, pos, sends, 12.5)
        sa, oa, _ = per_src(log, "v0")
        sc, oc, _ = per_src(log, "v2")
        n += sa + sc
        loss_a, loss_c = 1 - oa / sa, 1 - oc / sc
        exp_a = _expected_loss(net, 0, 1, 2, rate, 1000)
        exp_c = _expected_loss(net, 2, 1, 0, rate, 1000)
        if lossy == "both":
            assert exp_a > 0.08  # 200 Hz x (attempt + frame time)
            assert loss_a == pytest.approx(exp_a, abs=0.02) and loss_c == pytest.approx(exp_c, abs=0.02)
        elif lossy == "C":
            assert loss_a < 0.01 and loss_c == pytest.approx(exp_c, abs=0.02)
            r = net.links.rssi_from(np.array([0, 2]))  # [rx, tx]: B hears both, A and C not each other
            assert (r[1] >= -90).all() and r[2, 0] < -70 and r[0, 1] < -70
        else:
            assert loss_a < 0.01 and loss_c < 0.01
    assert n > 8000


# ---------------------------------------------------------------------------------- a node in the void
def _cell_delay(o_pos: list[float] | None) -> tuple[float, SimNetwork]:
    """v0, 10 m from bs1, sends 1000-byte uplinks every 2 ms; o (v1), if placed, floods 1000-byte frames
    to v2, 6 km away (unreachable: every frame uses all 7 attempts at the lowest rate)."""
    stations = np.array([[0.0, 0.0, 10.0]])
    o = o_pos if o_pos is not None else [-9000.0, 0.0, 10.0]
    pos = np.array([[10.0, 0, 10], o, [6000.0, 3000.0, 10.0]])
    net = make_net(pos, stations, queue_limit=50)
    rng = np.random.default_rng(5)
    sends = periodic(0, GATEWAY, 2e-3, 2.0, rng)
    if o_pos is not None:
        sends += periodic(1, 2, 2e-3, 2.0, rng)
    log = drive(net, pos, sends, 2.02)  # the last tick closes while the traffic runs
    sent, ok, delay = per_src(log, "v0")
    assert sent > 500 and ok > 0.95 * sent  # (the last ones may still be on the air)
    return delay, net


def test_an_out_of_range_node_retrying_burdens_only_its_neighbourhood() -> None:
    quiet, net = _cell_delay(None)
    assert net.message_log()["lost_reason"].count("") == 950  # v0: everything delivered
    far, net = _cell_delay([3000.0, 0.0, 10.0])  # nobody senses it
    assert sum(r == "" for r, s in zip(net.message_log()["lost_reason"], net.message_log()["src"],
                                       strict=True) if s == "v0") == 950  # fmt: skip
    # it keeps its own channel busy, retrying into the void (the 1 s average from an idle start, 1.9 s):
    assert net.access.duty[1] == pytest.approx(-math.expm1(-1.9 / access.DUTY_TIME_CONSTANT_S), abs=0.05)
    acc = net.access
    assert acc.busy[0] == 0.0 and acc.busy[3] == pytest.approx(acc.duty[0])  # v0, bs1 do not sense it
    assert far == pytest.approx(quiet, rel=0.05)
    near, net = _cell_delay([10.0, 30.0, 10.0])  # the same node 30 m from v0: v0 defers to it
    assert net.access.busy[0] == pytest.approx(net.access.duty[1])  # v0 senses its whole duty
    assert near > 1.5 * quiet


# ---------------------------------------------------------------------------------- parity with emu
def _link_state(pos: np.ndarray, radio: dict) -> LinkState:
    ls = LinkState(["a", "b", "c"], ["bs"], FAR, Radio(n=3, **radio), Radio(n=1), PropagationConfig())
    ls.update(0.0, pos)
    return ls


def test_carrier_sense_matrix_is_the_emulated_backends() -> None:
    """The medium's ``cca`` table, as the emulated backend builds it from the shared link state, is
    :func:`access.sense_matrix` of the same RSSI; :meth:`LinkState.rssi_from` gives the same columns."""
    rng = np.random.default_rng(2)
    pos = np.c_[rng.uniform(-120, 120, (3, 2)), np.full(3, 10.0)]
    ls = _link_state(pos, {"cca_dbm": np.array([-90.0, -75.0, -82.0])})
    got: dict = {}
    stub = SimpleNamespace(state=ls, radio=ls.radio_all, push=lambda *a, **k: got.update(cca=a[3]))
    EmuBackend.push_state(stub)  # type: ignore[arg-type]
    rssi_rx_tx, _, _ = ls.all_pairs()
    ours = access.sense_matrix(rssi_rx_tx.T, ls.radio_all.cca_dbm)
    assert np.array_equal(ours, got["cca"] & ~np.eye(4, dtype=bool))
    assert 0 < ours.sum() < 12  # some pairs sense each other, some do not
    cols = ls.rssi_from(np.arange(4))
    assert np.allclose(np.nan_to_num(cols, neginf=-999), np.nan_to_num(rssi_rx_tx, neginf=-999))


def test_rssi_from_traces_buildings_exactly_above_the_floor() -> None:
    """With buildings, :meth:`LinkState.rssi_from` traces only pairs whose open-field power reaches the
    floor: every value at or above it equals the full all-pairs channel; those below stay below it."""
    from skyemu.net.los import BuildingGrid

    rng = np.random.default_rng(4)
    k = 40
    pos = np.c_[rng.uniform(-200, 200, (k, 2)), rng.uniform(2, 30, k)]
    centres = np.array([[0.0, 0.0, 20.0], [80.0, -60.0, 15.0], [-90.0, 70.0, 25.0]])
    grid = BuildingGrid(centres, np.array([[30.0, 20.0, 20.0], [15, 25, 15], [20, 20, 25]]), np.zeros(3))
    ls = LinkState([f"v{i}" for i in range(k)], ["bs"], np.array([[0.0, 0.0, 60.0]]), Radio(n=k), Radio(n=1),
                   PropagationConfig(), grid)  # fmt: skip
    ls.update(0.0, pos)
    full, _, _ = ls.all_pairs()
    tx = np.array([0, 5, 17, 39, 40])
    got = ls.rssi_from(tx, -90.0)
    ref = full[:, tx]
    hi = ref >= -90.0
    assert hi.sum() > 20 and (~hi).sum() > 20
    assert np.allclose(got[hi], ref[hi])
    assert (got[~hi] < -90.0).all()  # untraced pairs: the open-field bound, still below the floor
    assert np.allclose(np.nan_to_num(ls.rssi_from(tx), neginf=-999), np.nan_to_num(ref, neginf=-999))
    assert (got[~hi] > ref[~hi] + 5).any()  # some of them are shadowed by the buildings


MACS = [bytes([2, 0x53, 0x45, 0, 0, i]) for i in range(3)]


def _frame(dst: int, src: int, size: int = 1000) -> bytes:
    return MACS[dst] + MACS[src] + b"\x08\x00" + bytes(size - 14)


@pytest.mark.parametrize("c_at_b", [-50.0, -58.0, -61.0, -70.0, -85.0, -95.0])
def test_capture_decision_is_the_emulated_mediums(c_at_b: float) -> None:
    """A (-50 dBm at B) and a hidden C overlap at B; the medium's decision on A's copy equals
    :func:`access.copy_survives` (the same noise floor, capture threshold and B's carrier sense)."""
    cca = np.zeros((3, 3), dtype=bool)
    cca[0, 1] = cca[1, 0] = True
    cca[2, 1] = c_at_b >= -90.0  # B senses C only above its CCA threshold
    cca[1, 2] = True
    rssi = np.full((3, 3), -50.0)
    rssi[2, 1] = c_at_b
    cfg = MediumConfig(timing=MacTiming(backoff="none", retry_limit=1), capture_db=10.0, noise_dbm=-95.0)
    lt = LinkTable(3, rate_mbit_s=54.0)
    lt.update(cca=cca, rssi_dbm=rssi)
    m = Medium([-1] * 3, MACS, lt, cfg)
    m.on_frame(0, _frame(1, 0), now=0.0)
    m.on_frame(2, _frame(1, 2), now=50e-6)  # C starts while A is on the air
    received = {src for _, dst, f in m.pop_due(1.0) for src in (MACS.index(f[6:12]),) if dst == 1}
    expect = bool(access.copy_survives(-50.0, c_at_b, -95.0, 10.0, bool(cca[2, 1])))
    assert (0 in received) == expect
    assert (2 in received) == bool(access.copy_survives(c_at_b, -50.0, -95.0, 10.0, True))


def test_the_medium_tests_capture_against_the_receivers_own_noise_floor() -> None:
    """Per-node noise floors (as the backend passes them from the radios): with A at -60 dBm and a hidden C
    far below A at B, A's copy survives when B's noise is -95 dBm (SINR 35 dB) and is lost when B is deaf
    (-65 dBm noise: SINR < 10 dB), as :func:`access.copy_survives` says for each floor."""
    out = []
    for noise_b in (-95.0, -65.0):
        cca = np.zeros((3, 3), dtype=bool)
        cca[0, 1] = cca[1, 0] = cca[2, 1] = cca[1, 2] = True
        rssi = np.full((3, 3), -60.0)
        rssi[2, 1] = -80.0
        noise = [-95.0, noise_b, -95.0]
        cfg = MediumConfig(timing=MacTiming(backoff="none", retry_limit=1), capture_db=10.0, noise_dbm=noise)
        lt = LinkTable(3, rate_mbit_s=54.0)
        lt.update(cca=cca, rssi_dbm=rssi)
        m = Medium([-1] * 3, MACS, lt, cfg)
        m.on_frame(0, _frame(1, 0), now=0.0)
        m.on_frame(2, _frame(1, 2), now=50e-6)
        received = {src for _, dst, f in m.pop_due(1.0) for src in (MACS.index(f[6:12]),) if dst == 1}
        assert (0 in received) == bool(access.copy_survives(-60.0, -80.0, noise_b, 10.0, True))
        out.append(0 in received)
    assert out == [True, False]


def test_hidden_terminal_loss_agrees_with_the_emulated_medium() -> None:
    """The same geometry (through the shared link state and sensing rule) and offered load — A sends to B
    every 10 frame times, C at random times (Poisson, same rate), single attempts, no backoff — loses the
    same fraction of A's frames in the medium (frame by frame) and in the simulated network (per tick)."""
    pos = np.array([[-30.0, 0, 10], [0.0, 0, 10], [30.0, 0, 10]])
    radio = {"tx_power_dbm": 20.0, "cca_dbm": np.array([-62.0, -90.0, -62.0])}
    ls = _link_state(pos, radio)
    rssi_rx_tx, _, _ = ls.all_pairs()
    sense = access.sense_matrix(rssi_rx_tx.T, ls.radio_all.cca_dbm)
    assert sense[0, 1] and sense[2, 1] and not sense[0, 2] and not sense[2, 0]  # hidden from each other
    timing = MacTiming(backoff="none", retry_limit=1)
    period = 10 * timing.attempt_us(1000, 54.0)[0] * 1e-6
    n = 4000
    lt = LinkTable(3, rate_mbit_s=54.0)
    lt.update(cca=sense[:3, :3], rssi_dbm=rssi_rx_tx.T[:3, :3])
    m = Medium([-1] * 3, MACS, lt, MediumConfig(timing=timing, queue_limit=1000, noise_dbm=-91.0))
    t_c = np.sort(np.random.default_rng(1).uniform(0, n * period, n))
    for t, s in sorted([(k * period, 0) for k in range(n)] + [(t, 2) for t in t_c]):
        m.pop_due(t)
        m.on_frame(s, _frame(1, s), now=t)
    m.pop_due(1e9)
    m.flush_counters()
    emu_loss = 1 - m.counters["rx"][0, 1] / n
    net = make_net(pos, radio=radio, retry_limit=1, backoff="none")
    sends = [(0.1 + k * period, 0, 1) for k in range(n)] + [(0.1 + t, 2, 1) for t in t_c]
    log = drive(net, pos, sends, 0.2 + n * period)
    sa, oa, _ = per_src(log, "v0", after=2.1)  # once the 1 s duty average has seen C's load
    sim_loss = 1 - oa / sa
    assert emu_loss == pytest.approx(0.2, abs=0.03)
    assert sim_loss == pytest.approx(emu_loss, abs=0.03)
