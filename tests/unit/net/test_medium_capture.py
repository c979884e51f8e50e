"""medium.pcap of the emulated medium (no root): one radiotap + 802.11 record per attempt and receiver, whose
outcome (radiotap bad-FCS flag, sidecar ``medium_attempts.csv``) agrees with the medium's own counters."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from skyemu.net.emu.capture import ATTEMPTS_CSV, CaptureSpec
from skyemu.net.emu.links import LinkTable
from skyemu.net.emu.mac import MacTiming
from skyemu.net.emu.medium import Medium, MediumConfig
from skyemu.net.pcap import F_BADFCS, LINKTYPE_IEEE802_11_RADIOTAP, read_pcap

scapy_all = pytest.importorskip("scapy.all")
MACS = [bytes([2, 0x53, 0x45, 0, 0, i]) for i in range(4)]


def _frame(dst: bytes, src: bytes, size: int = 200) -> bytes:
    return dst + src + b"\x08\x00" + bytes(size - 14)


def _run(tmp_path: Path, lt: LinkTable, events, attempts: bool = True, stations=None, retry_limit: int = 4):
    from skyemu.net.emu.capture import AirCapture

    spec = CaptureSpec(str(tmp_path / "medium.pcap"), attempts=attempts, freq_mhz=2437, mode="g",
                       noise_dbm=[-91.0, -92.0, -93.0, -94.0][: lt.n], stations=stations,
                       names=["a", "b", "c", "d"][: lt.n])  # fmt: skip
    cfg = MediumConfig(timing=MacTiming(retry_limit=retry_limit), queue_limit=1000, seed=3)
    m = Medium([-1] * lt.n, MACS[: lt.n], lt, cfg)
    m.capture = AirCapture(spec, lt.n)
    for t, s, d in events:
        m.pop_due(t)
        m.on_frame(s, _frame(MACS[d] if d >= 0 else b"\xff" * 6, MACS[s]), now=t)
    m.pop_due(1e9)
    m.capture.close()
    m.flush_counters()
    return m


def test_every_attempt_is_recorded_with_the_links_radio_fields_and_its_outcome(tmp_path: Path) -> None:
    from scapy.layers.dot11 import Dot11, RadioTap

    rssi = np.array([[0, -71.4, -60, -60], [-70.6, 0, -60, -60], [-60, -60, 0, -60], [-60, -60, -60, 0.0]])
    lt = LinkTable(3, per=0.4, rate_mbit_s=24.0, rssi_dbm=rssi[:3, :3])
    events = [(k * 0.002, 0, 1) for k in range(300)] + [(0.7, 1, -1)]  # a → b unicast, one broadcast from b
    m = _run(tmp_path, lt, events)
    lt_type, recs = read_pcap(tmp_path / "medium.pcap")
    assert lt_type == LINKTYPE_IEEE802_11_RADIOTAP
    c = m.counters
    assert len(recs) == c["attempts"].sum()  # one record per attempt and receiver
    rows = list(csv.DictReader((tmp_path / ATTEMPTS_CSV).read_text(encoding="utf-8").splitlines()))
    assert [int(r["frame"]) for r in rows] == list(range(1, len(recs) + 1))
    pk = scapy_all.rdpcap(str(tmp_path / "medium.pcap"))
    uni = [(p, r) for p, r in zip(pk, rows, strict=True) if r["dst"] == "b"]
    assert len(uni) == c["attempts"][0, 1]
    for p, r in uni:
        rt, d11 = p[RadioTap], p[Dot11]
        assert rt.dBm_AntSignal == -71 and rt.dBm_AntNoise == -92  # rssi_dbm[a, b], b's noise floor
        assert rt.Rate == 24.0 and rt.ChannelFrequency == 2437 and "OFDM" in str(rt.ChannelFlags)
        assert d11.type == 2 and d11.addr1 == "02:53:45:00:00:01" and d11.addr2 == "02:53:45:00:00:00"
        assert ("badFCS" in str(rt.Flags)) == (r["outcome"] != "delivered")
        assert d11.FCfield.retry == (int(r["attempt"]) > 1)
    out = [r["outcome"] for _, r in uni]
    assert out.count("delivered") == c["rx"][0, 1] and out.count("per") == c["attempts"][0, 1] - c["rx"][0, 1]
    assert 0.3 < out.count("per") / len(out) < 0.5  # PER 0.4 per attempt
    # retries keep the frame's sequence number; the attempt numbers count up to the delivered one
    by_seq: dict[int, list[int]] = {}
    for p, r in uni:
        by_seq.setdefault(p[Dot11].SC >> 4, []).append(int(r["attempt"]))
    assert len(by_seq) == 300 and all(v == list(range(1, len(v) + 1)) for v in by_seq.values())
    bc = [r for r in rows if r["src"] == "b"]
    assert {r["dst"] for r in bc} == {"a", "c"} and all(r["attempt"] == "1" for r in bc)
    times = [t for t, _ in recs]
    assert times == sorted(times)


def test_hidden_terminal_collisions_appear_as_collision_copies(tmp_path: Path) -> None:
    cca = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], bool)  # a and c hidden from each other, b hears both
    lt = LinkTable(3, rate_mbit_s=54.0, cca=cca, rssi_dbm=-50.0)
    rng = np.random.default_rng(5)
    events = sorted([(k * 0.0035, 0, 1) for k in range(400)] + [(t, 2, 1) for t in rng.uniform(0, 1.4, 400)])
    m = _run(tmp_path, lt, events, retry_limit=1)
    rows = list(csv.DictReader((tmp_path / ATTEMPTS_CSV).read_text(encoding="utf-8").splitlines()))
    coll = [r for r in rows if r["outcome"] == "collision"]
    assert len(coll) == m.counters["collided"].sum() > 50
    _, recs = read_pcap(tmp_path / "medium.pcap")
    bad = [fr[8] & F_BADFCS for _, fr in recs]  # radiotap Flags byte
    assert sum(1 for b in bad if b) == len(coll)


def test_delivered_only_capture_and_ds_bits(tmp_path: Path) -> None:
    from scapy.layers.dot11 import Dot11

    lt = LinkTable(2, per=0.5, rate_mbit_s=54.0)
    events = [(k * 0.001, 0, 1) for k in range(50)] + [(0.2 + k * 0.001, 1, 0) for k in range(50)]
    m = _run(tmp_path, lt, events, attempts=False, stations=[False, True])
    pk = scapy_all.rdpcap(str(tmp_path / "medium.pcap"))
    assert len(pk) == m.counters["rx"].sum() and not (tmp_path / ATTEMPTS_CSV).exists()
    up = [p for p in pk if p[Dot11].addr2 == "02:53:45:00:00:00"]
    assert up and all(p[Dot11].FCfield.to_DS and not p[Dot11].FCfield.from_DS for p in up)
    down = [p for p in pk if p[Dot11].addr2 == "02:53:45:00:00:01"]
    assert down and all(p[Dot11].FCfield.from_DS and not p[Dot11].FCfield.to_DS for p in down)
