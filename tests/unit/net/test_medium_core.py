"""The medium's I/O-free core, link table, MAC timing and pcap writer (no root needed)."""

from __future__ import annotations

import numpy as np
import pytest

from skyemu.net.emu.links import LinkCounters, LinkTable
from skyemu.net.emu.mac import MacTiming
from skyemu.net.emu.medium import Medium, MediumConfig
from skyemu.net.emu.pcap import LINKTYPE_ETHERNET, PcapWriter, read_pcap

MACS = [bytes([2, 0x53, 0x45, 0, 0, i]) for i in range(6)]
BCAST = b"\xff" * 6


def frame(dst: bytes, src: bytes, size: int = 100) -> bytes:
    return dst + src + b"\x08\x00" + bytes(size - 14)


def _air_us(nbytes: int, rate: float) -> float:
    """One successful exchange without backoff (DIFS + DATA + SIFS + ACK), µs: the shared MAC model."""
    return MacTiming(backoff="none").attempt_us(nbytes, rate)[0]


def _est_us(nbytes: int, rate: float) -> float:
    """The medium's airtime estimate of a queued unicast frame (DIFS + DATA + SIFS + ACK bound), µs."""
    t = MacTiming(backoff="none")
    return t.difs_us + t.duration_us(nbytes, rate) + t.ack_us


def medium(links: LinkTable, **cfg: object) -> Medium:
    return Medium([-1] * links.n, MACS[: links.n], links, MediumConfig(**cfg))  # type: ignore[arg-type]


def test_airtime_matches_reference_values() -> None:
    t = MacTiming.for_mode("a", 5.18e9)  # 802.11a: no signal extension
    assert t.duration_us(1500, 6) == pytest.approx(2024)
    assert t.duration_us(1500, 12) == pytest.approx(1024)
    assert t.duration_us(1500, 24) == pytest.approx(524)
    assert t.duration_us(1500, 54) == pytest.approx(244)
    assert t.duration_us(14, 6) == pytest.approx(44)
    assert MacTiming().duration_us(1500, 54) == pytest.approx(250)  # 802.11g: + 6 µs signal extension


def test_unicast_retries_and_loss() -> None:
    t = MacTiming(backoff="none")  # 802.11g, 7 attempts
    ok, att, air = t.unicast(1500, 54, 1.0, True, lambda: 0.5)
    assert (ok, att) == (False, 7)
    # each failed attempt: DIFS 28 + DATA 250 + ACK timeout (SIFS 10 + slot 9 + ACK preamble 20) µs
    assert air == pytest.approx(7 * (28 + 250 + 10 + 9 + 20))
    ok, att, _ = t.unicast(1500, 54, 0.0, False, lambda: 0.5)
    assert (ok, att) == (False, 7)
    draws = iter([0.1, 0.2, 0.9])  # two failures at PER 0.5, then success
    ok, att, _ = t.unicast(1500, 54, 0.5, True, lambda: next(draws))
    assert (ok, att) == (True, 3)


def test_ideal_unicast_is_immediate_and_counted() -> None:
    lt = LinkTable.ideal(2)
    m = medium(lt, timing=MacTiming.ideal())
    m.on_frame(0, frame(MACS[1], MACS[0]), now=10.0)
    ((t, dst, _f),) = m.pop_due(10.0 + 1e-6)
    assert dst == 1 and t - 10.0 < 1e-6
    m.flush_counters()
    assert m.counters["rx"][0, 1] == 1 and m.counters["bytes"][0, 1] == 100


def test_channel_is_serialised_and_delay_added() -> None:
    lt = LinkTable(3, rate_mbit_s=54.0, delay_s=0.001)
    m = medium(lt, timing=MacTiming(backoff="none"))
    m.on_frame(0, frame(MACS[1], MACS[0], 1500), now=0.0)
    m.on_frame(2, frame(MACS[1], MACS[2], 1500), now=0.0)
    one = (28 + 250 + 10 + 34) * 1e-6  # DIFS + DATA + SIFS + ACK at 24 Mbit/s (802.11g: 322 µs)
    times = [t for t, _, _ in m.pop_due(1.0)]
    assert times == pytest.approx([one + 0.001, 2 * one + 0.001])


def test_separate_collision_domains_do_not_serialise() -> None:
    lt = LinkTable(4, rate_mbit_s=54.0)
    m = medium(lt, timing=MacTiming(backoff="none"), domains=[0, 0, 1, 1])
    m.on_frame(0, frame(MACS[1], MACS[0], 1500), now=0.0)
    m.on_frame(2, frame(MACS[3], MACS[2], 1500), now=0.0)
    t = [x for x, _, _ in m.pop_due(1.0)]
    assert t[0] == pytest.approx(t[1])


def test_queue_tail_drop() -> None:
    lt = LinkTable(2, rate_mbit_s=6.0)
    m = medium(lt, queue_limit=5)
    for _ in range(8):
        m.on_frame(0, frame(MACS[1], MACS[0], 1500), now=0.0)
    assert len(m.pop_due(1.0)) == 5
    m.flush_counters()
    c = m.counters
    assert c["tx"][0, 1] == 8 and c["dropped_queue"][0, 1] == 3 and c["rx"][0, 1] == 5


def test_broadcast_reaches_only_cca_and_passes_per() -> None:
    cca = np.zeros((4, 4), bool)
    cca[0, 1] = cca[0, 2] = True
    per = np.zeros((4, 4))
    per[0, 2] = 1.0
    lt = LinkTable(4, cca=False)
    lt.update(cca=cca, per=per)
    m = medium(lt)
    m.on_frame(0, frame(BCAST, MACS[0]), now=0.0)
    assert [d for _, d, _ in m.pop_due(1.0)] == [1]
    m.flush_counters()
    assert m.counters["lost"][0, 2] == 1 and m.counters["tx"][0, 3] == 0


def _arp(src: int, sender_ip: str, target_ip: str, op: int = 1) -> bytes:
    """An Ethernet ARP frame from node ``src`` (42 bytes): request (op 1) or reply (op 2)."""
    import socket

    return (BCAST + MACS[src] + b"\x08\x06" + b"\x00\x01\x08\x00\x06\x04" + bytes([0, op]) + MACS[src]
            + socket.inet_aton(sender_ip) + bytes(6) + socket.inet_aton(target_ip))  # fmt: skip


IPS = [f"10.0.0.{i + 1}" for i in range(6)]


def test_arp_request_goes_to_its_target_only_but_takes_the_channel_as_a_broadcast() -> None:
    cca = np.ones((4, 4), bool)
    cca[0, 3] = False  # node 3 does not hear node 0
    lt = LinkTable(4, rate_mbit_s=54.0, cca=False)
    lt.update(cca=cca)
    m = medium(lt, ips=IPS[:4], timing=MacTiming(backoff="none"))
    m.on_frame(0, _arp(0, IPS[0], IPS[2]), now=0.0)  # who-has node 2
    m.on_frame(1, frame(MACS[2], MACS[1], 100), now=0.0)  # waits for the broadcast's airtime
    due = m.pop_due(1.0)
    assert [d for _, d, _ in due] == [2, 2]
    t_bc = MacTiming(backoff="none").broadcast_us(42, 54.0, lambda: 0.5) * 1e-6
    assert due[0][0] == pytest.approx(t_bc)  # one broadcast on the air ...
    assert due[1][0] > t_bc  # ... which the other sender deferred to
    m.on_frame(0, _arp(0, IPS[0], IPS[3]), now=2.0)  # the target does not hear the sender: nobody gets it
    assert m.pop_due(3.0) == []
    m.on_frame(0, _arp(0, IPS[0], IPS[0]), now=4.0)  # gratuitous: every node that hears
    m.on_frame(0, _arp(0, IPS[0], "10.9.9.9"), now=5.0)  # not a node's address: every node that hears
    m.on_frame(0, frame(BCAST, MACS[0]), now=6.0)  # an IPv4 broadcast: every node that hears
    assert sorted(d for _, d, _ in m.pop_due(10.0)) == [1, 1, 1, 2, 2, 2]
    assert m.arp_targeted == 2
    plain = medium(lt, timing=MacTiming(backoff="none"))  # without the nodes' addresses: a plain broadcast
    plain.on_frame(0, _arp(0, IPS[0], IPS[2]), now=0.0)
    assert sorted(d for _, d, _ in plain.pop_due(1.0)) == [1, 2]


def test_unknown_destination_counted() -> None:
    m = medium(LinkTable(2))
    m.on_frame(0, frame(b"\x02\x00\x00\x00\x00\x99", MACS[0]), now=0.0)
    m.flush_counters()
    assert m.counters["unknown_dst"][0] == 1 and not m.pop_due(1.0)


def test_same_seed_same_losses() -> None:
    def run(seed: int) -> list[int]:
        m = medium(LinkTable(2, per=0.5), seed=seed, timing=MacTiming(retry_limit=1))
        for k in range(200):
            m.on_frame(0, frame(MACS[1], MACS[0]), now=float(k))
        return [int(t) for t, _, _ in m.pop_due(1e9)]

    assert run(3) == run(3) != run(4)


def test_link_table_update_and_validation() -> None:
    lt = LinkTable(3)
    g = lt.generation
    lt.update(per=np.full((3, 3), 0.25))
    assert lt.generation == g + 2 and lt.read() is not None
    assert lt.array("per")[0, 1] == 0.25
    with pytest.raises(ValueError):
        lt.update(per=1.5)
    with pytest.raises(KeyError):
        lt.update(snr=1.0)
    m = medium(lt)
    lt.update(reachable=False)
    assert m.refresh_links() and m._link(0, 1)[2] is False


def test_counters_add() -> None:
    c = LinkCounters(2)
    c.add({(0, 1): [1, 2, 3, 4, 5, 6, 7]}, [1, 0])
    assert c["attempts"][0, 1] == 6 and c["collided"][0, 1] == 7 and c["unknown_dst"][0] == 1


def test_pcap_round_trip(tmp_path: object) -> None:
    path = f"{tmp_path}/x.pcap"
    w = PcapWriter(path)
    w.write(1700000000.25, frame(MACS[1], MACS[0]))
    w.close()
    lt, recs = read_pcap(path)
    assert lt == LINKTYPE_ETHERNET and len(recs) == 1
    assert recs[0][0] == pytest.approx(1700000000.25) and recs[0][1][:6] == MACS[1]


def test_timing_comes_from_the_channel_library_per_mode():
    from skyemu.net.mac import exchange_airtime_s, frame_airtime_s, phy_timing

    assert MacTiming.for_mode("g") == MacTiming()  # the defaults are 802.11g's
    for mode, freq, rate in (("a", 5.18e9, 54.0), ("b", None, 11.0), ("g", None, 54.0), ("n", None, 65.0)):
        t = MacTiming.for_mode(mode, freq, backoff="none")
        assert t.slot_us == pytest.approx(phy_timing(mode, freq).slot_s * 1e6)
        assert t.duration_us(1500, rate) == pytest.approx(
            float(frame_airtime_s(1500, rate, mode, freq_hz=freq)) * 1e6
        )
        ok_us, _ = t.attempt_us(1500, rate)
        assert ok_us == pytest.approx(float(exchange_airtime_s(1500, rate, mode, freq_hz=freq)) * 1e6)
    with pytest.raises(ValueError, match="attempts"):
        MacTiming(retry_limit=0)
    a = MacTiming.for_mode("a", 5.18e9)
    assert (a.slot_us, a.sifs_us, a.difs_us) == pytest.approx((9.0, 16.0, 34.0))
    b = MacTiming.for_mode("b")
    assert (b.slot_us, b.sifs_us, b.difs_us, b.cw_min) == pytest.approx((20.0, 10.0, 50.0, 31))


def _delivered_by(m: Medium, t_end: float, dt: float, offer: dict[int, tuple[int, int]]) -> dict[int, int]:
    """Offer ``offer[src] = (dst, size)`` frames every ``dt`` s until ``t_end`` (more than the channel
    carries, so every queue stays full); returns frames delivered per source."""
    got = dict.fromkeys(offer, 0)
    src_of = {MACS[s]: s for s in offer}
    t = 0.0
    while t < t_end:
        for s, (d, size) in offer.items():
            m.on_frame(s, frame(MACS[d], MACS[s], size), now=t)
        for _, _, f in m.pop_due(t):
            got[src_of[f[6:12]]] += 1
        t += dt
    return got


def test_backlog_is_bounded_in_airtime_not_frames() -> None:
    """The same airtime bound (12 ms) holds 20 frames of 1500 bytes at 54 Mbit/s but only 5 at 6 Mbit/s."""
    held = {}
    for rate in (54.0, 6.0):
        m = medium(
            LinkTable(2, rate_mbit_s=rate), timing=MacTiming(backoff="none"), queue_limit=10_000,
            queue_airtime_us=12000.0,
        )  # fmt: skip
        for _ in range(500):
            m.on_frame(0, frame(MACS[1], MACS[0], 1500), now=0.0)
        n_wait, air_us = m.backlog(0)
        assert air_us <= m.config.queue_airtime_us
        held[rate] = n_wait + 1  # + the frame on the air
        m.flush_counters()
        assert m.counters["dropped_queue"][0, 1] == 500 - held[rate]
    assert held[54.0] == 12000 // _est_us(1500, 54.0)
    assert held[6.0] == 12000 // _est_us(1500, 6.0)
    assert held[54.0] > 3 * held[6.0]


def test_flooding_node_delays_another_by_about_one_frame() -> None:
    lt = LinkTable(3, rate_mbit_s=54.0)
    m = medium(lt, timing=MacTiming(backoff="none"), queue_limit=1000)
    for _ in range(1000):  # node 0 floods node 2 with full-size frames
        m.on_frame(0, frame(MACS[2], MACS[0], 1500), now=0.0)
    m.pop_due(0.0101)
    m.on_frame(1, frame(MACS[2], MACS[1], 100), now=0.0101)  # node 1: one small frame
    mine = [t for t, d, f in m.pop_due(1.0) if f[6:12] == MACS[1]]
    big = _air_us(1500, 54.0) * 1e-6
    small = _air_us(100, 54.0) * 1e-6
    assert len(mine) == 1 and mine[0] - 0.0101 <= big + small + 1e-9


def test_round_robin_shares_airtime_not_frames() -> None:
    """Two saturated senders at 54 and 6 Mbit/s get equal airtime (mac80211 airtime fairness), so the
    fast one delivers ~6× more frames instead of both being dragged down to the slow rate."""
    rate = np.full((3, 3), 54.0)
    rate[1, 2] = 6.0
    timing = MacTiming(backoff="none")
    m = medium(LinkTable(3, rate_mbit_s=rate), timing=timing, queue_limit=1000)
    got = _delivered_by(m, 2.0, 0.0005, {0: (2, 1500), 1: (2, 1500)})
    air = {0: _air_us(1500, 54.0), 1: _air_us(1500, 6.0)}
    share = {s: got[s] * air[s] for s in got}
    assert share[0] / share[1] == pytest.approx(1.0, abs=0.1)
    assert (share[0] + share[1]) * 1e-6 == pytest.approx(2.0, rel=0.02)  # the channel never idles


def test_outcome_drawn_at_transmission_start() -> None:
    """A frame queued while the link is up but sent after it went down is lost (decided on the air)."""
    lt = LinkTable(2, rate_mbit_s=6.0)
    m = medium(lt, timing=MacTiming(backoff="none"), queue_limit=1000)
    for _ in range(3):
        m.on_frame(0, frame(MACS[1], MACS[0], 1500), now=0.0)
    lt.update(reachable=False)
    m.refresh_links()
    assert len(m.pop_due(1.0)) == 1  # only the frame already on the air
    m.flush_counters()
    assert m.counters["lost"][0, 1] == 2


def _cells(n: int, groups: list[list[int]]) -> np.ndarray:
    """cca table: nodes hear each other only inside their group."""
    cca = np.zeros((n, n), bool)
    for g in groups:
        for a in g:
            for b in g:
                cca[a, b] = a != b
    return cca


def test_separated_cells_reuse_the_airtime_and_a_distant_node_burdens_nobody() -> None:
    timing = MacTiming(backoff="none")
    offer = {0: (1, 1500), 2: (3, 1500)}
    shared = _delivered_by(medium(LinkTable(5, rate_mbit_s=54.0), timing=timing, queue_limit=1000), 1.0,
                           0.0002, offer)  # fmt: skip
    lt = LinkTable(5, rate_mbit_s=54.0, cca=_cells(5, [[0, 1], [2, 3], [4]]))
    lt.update(reachable=np.where(np.arange(5)[:, None] == 4, False, True))  # node 4: out of everyone's range
    m = medium(lt, timing=timing, queue_limit=1000)
    apart = _delivered_by(m, 1.0, 0.0002, {**offer, 4: (0, 1500)})
    one = _air_us(1500, 54.0) * 1e-6
    assert shared[0] + shared[2] == pytest.approx(1.0 / one, rel=0.02)  # one channel, shared
    assert apart[0] == pytest.approx(1.0 / one, rel=0.02) and apart[2] == pytest.approx(1.0 / one, rel=0.02)
    m.flush_counters()
    assert m.counters["attempts"][4, 0] > 1000 and m.collisions == 0  # retrying into the void, harmlessly


def _hidden_terminal(cca_ac: bool, rssi_c_at_b: float, n: int = 3000, seed: int = 1) -> tuple[float, float]:
    """A (0) sends to B (1) every 3.38 ms (10 frame times); C (2) sends to B at uniformly random times.
    No retries, no backoff: a copy overlapped by the other's frame is lost unless captured. Returns the
    loss fractions of A's and C's frames."""
    cca = _cells(3, [[0, 1], [1, 2]])
    cca[0, 2] = cca[2, 0] = cca_ac
    rssi = np.full((3, 3), -50.0)
    rssi[2, 1] = rssi_c_at_b
    lt = LinkTable(3, rate_mbit_s=54.0, cca=cca, rssi_dbm=rssi)
    m = medium(lt, timing=MacTiming(backoff="none", retry_limit=1), queue_limit=1000)
    period = 10 * _air_us(1500, 54.0) * 1e-6
    t_c = np.sort(np.random.default_rng(seed).uniform(0, n * period, n))
    events = sorted([(k * period, 0) for k in range(n)] + [(t, 2) for t in t_c])
    for t, s in events:
        m.pop_due(t)
        m.on_frame(s, frame(MACS[1], MACS[s], 1500), now=t)
    m.pop_due(1e9)
    m.flush_counters()
    _hidden_terminal.last = m  # type: ignore[attr-defined]
    rx = m.counters["rx"]
    return 1 - rx[0, 1] / n, 1 - rx[2, 1] / n


def test_hidden_terminals_collide_at_the_receiver_as_pure_aloha_predicts() -> None:
    """A and C cannot hear each other: C's frame is lost whenever it overlaps one of A's, i.e. starts within
    one frame time before or after A's start — a vulnerable window of 2 frame times in A's period of 10:
    20 % loss for both. If they hear each other (carrier sense) nobody collides; if C is 30 dB weaker at
    B, B captures A's frames (SINR 30 dB > 10) and only C's are lost."""
    loss_a, loss_c = _hidden_terminal(cca_ac=False, rssi_c_at_b=-50.0)
    assert loss_c == pytest.approx(0.2, abs=0.03) and loss_a == pytest.approx(0.2, abs=0.03)
    assert _hidden_terminal.last.counters["collided"][2, 1] == round(loss_c * 3000)  # counted, per link
    assert _hidden_terminal(cca_ac=True, rssi_c_at_b=-50.0) == (0.0, 0.0)
    loss_a, loss_c = _hidden_terminal(cca_ac=False, rssi_c_at_b=-80.0)
    assert loss_a == 0.0 and loss_c == pytest.approx(0.2, abs=0.03)
