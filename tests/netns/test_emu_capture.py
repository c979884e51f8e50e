"""medium.pcap of an emulated run (root): Scapy reads radiotap + 802.11 records whose signal is the channel's
RSSI of that link, whose rate and channel are the run's, and which include every failed attempt with its
outcome (radiotap bad FCS, ``medium_attempts.csv``), in numbers equal to the medium's own counters."""

from __future__ import annotations

import csv
import time

import numpy as np
import pytest
from tests.netns.conftest import needs_netns, needs_ping, ping
from tests.netns.test_emu_backend import antenna_distance_pos, backends, place, scenario, static_arp  # noqa: F401

pytestmark = [needs_netns, needs_ping]
scapy_all = pytest.importorskip("scapy.all")


def test_medium_pcap_records_every_attempt_with_the_channels_radio_fields(backends):  # noqa: F811
    from scapy.layers.dot11 import Dot11, RadioTap
    from scapy.layers.inet import ICMP

    from skyemu.net.emu.capture import ATTEMPTS_CSV

    sim, b = backends(scenario(network={"emulation": {"pcap": "attempts"}}))
    static_arp(b)
    place(b, antenna_distance_pos(250.0))  # 6 Mbit/s, PER ~0.15: retries on the air
    rssi = b.links.array("rssi_dbm")  # [src, dst]
    rate = b.links.array("rate_mbit_s")
    per = b.links.array("per")
    assert 0.05 < per[1, 0] < 0.5
    drone, bs = b.fleet["DRO001A"], b.fleet["bs1"]
    r = ping(b.fleet, "bs1", drone.ip, 200, 0.005)
    assert r["received"] > 150
    time.sleep(0.3)
    run_dir = b.run_dir
    b.close()  # the medium writes what it holds and closes the files
    counters = b.counters()  # final (flushed when the medium stopped)
    frames = scapy_all.rdpcap(str(run_dir / "medium.pcap"))
    rows = list(csv.DictReader((run_dir / ATTEMPTS_CSV).read_text(encoding="utf-8").splitlines()))
    assert len(frames) == len(rows) == counters["attempts"].sum()  # every attempt, per receiver
    freq = round(sim.scenario.network.baseStationRadio.freq_hz() / 1e6)
    idx = {"DRO001A": 0, "bs1": 1}
    macs = {drone.mac: 0, bs.mac: 1}
    outcomes = {0: [], 1: []}
    for f, row in zip(frames, rows, strict=True):
        rt, d11 = f[RadioTap], f[Dot11]
        s, d = macs[d11.addr2], macs.get(d11.addr1, -1)
        if d < 0:  # a broadcast copy (e.g. IPv6 neighbour discovery): its receiver is in the sidecar
            d = idx[row["dst"]]
        assert (idx[row["src"]], idx[row["dst"]]) == (s, d)
        assert rt.ChannelFrequency == freq
        if f.haslayer(ICMP):
            assert abs(rt.dBm_AntSignal - rssi[s, d]) <= 0.5 + 1e-9  # the channel's RSSI of that link
            assert rt.Rate == rate[s, d]
            assert d11.FCfield.to_DS == (s == 0) and d11.FCfield.from_DS == (s == 1)
            assert ("badFCS" in str(rt.Flags)) == (row["outcome"] != "delivered")
            assert d11.FCfield.retry == (int(row["attempt"]) > 1)
            outcomes[s].append(row["outcome"])
    for s, d in ((1, 0), (0, 1)):
        out = outcomes[s]
        failed = out.count("per")
        assert failed > 10 and out.count("delivered") >= r["received"]
        assert failed / len(out) == pytest.approx(per[s, d], abs=0.07)  # the channel's PER, per attempt
    assert np.all(np.diff([float(f.time) for f in frames]) >= 0)
