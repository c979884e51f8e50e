"""The emulated network mode behind a run (root): EmuBackend + UdpTransport, the medium driven by the channel.

Every test builds a small scenario, a Simulation and an :class:`EmuBackend` and drives it directly (link
updates from chosen positions or from the flight, polling from a test-only stage). Everything is removed
afterwards (backend.close(); the run's manifest is then marked cleaned)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from tests.conftest import make_scenario
from tests.netns.conftest import REASON, needs_netns, needs_ping, ping

from skyemu.net.emu.manifest import index_path
from skyemu.sim import Simulation

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
needs_iperf = pytest.mark.skipif(shutil.which("iperf3") is None, reason="iperf3 not installed")


def scenario(n_drones=1, stations=(("bs1", (10.0, 0.0, 0.0)),), network=None, duration=30.0, **top):
    pads = [{"name": f"p{i}", "kind": "hub", "pos": [-6.0 * i, 0, 0]} for i in range(n_drones)]
    world = {
        "size": [400, 400],
        "origin": [-200, -200],
        "pads": pads,
        "baseStations": [{"name": n, "pos": list(p), "mastHeight": 2.0} for n, p in stations],
    }
    spawn = [{"group": "A", "pads": [p["name"] for p in pads]}]
    return make_scenario(duration=duration, world=world, spawn=spawn, network=network or {}, **top)


@pytest.fixture
def backends(tmp_path):
    """Factory of (sim, backend) pairs; every backend is closed afterwards."""
    if REASON is not None:
        pytest.skip(REASON)
    from skyemu.net.emu.backend import EmuBackend

    made = []

    def make(scn, name="r", **kw):
        sim = Simulation(scn, out_dir=tmp_path / name, options={"network": "off", "allow_apps": True})
        b = EmuBackend(sim, scn.network, **kw)
        made.append((sim, b))
        return sim, b

    yield make
    for sim, b in made:
        b.close()
        sim.close()


def place(b, drone_pos):
    """Link table with the vehicles at ``drone_pos`` (N, 3) (the simulation does not move them)."""
    b.update_links(np.asarray(drone_pos, dtype=float).reshape(-1, 3))


def static_arp(b):
    """Permanent neighbour entries between all nodes (no ARP through a lossy medium)."""
    nodes = b.fleet.nodes
    for a in nodes:
        for o in nodes:
            if o is not a:
                subprocess.run(
                    ["ip", "-n", a.netns, "neigh", "replace", o.ip, "lladdr", o.mac, "dev", "wlan0",
                     "nud", "permanent"], check=True,
                )  # fmt: skip


def antenna_distance_pos(d, z=2.0):
    """Drone position at horizontal distance d from bs1's antenna (10, 0, 2)."""
    return [[10.0 - d, 0.0, z]]


# ---------------------------------------------------------------------------------------------- setup
@needs_netns
def test_manifest_records_nodes_apps_and_cleanup_removes_them(backends):
    scn = scenario(
        n_drones=2,
        network={"emulation": {"apps": [{"node": "DRO001A", "cmd": ["sleep", "30"]}],
                               "groups": {"A": {"cpu": 0.5}}}},
    )  # fmt: skip
    sim, b = backends(scn)
    man = json.loads((b.run_dir / "manifest.json").read_text())
    assert man["nodes"]["bs1"]["ip"] == "10.0.0.1" and man["nodes"]["DRO001A"]["ip"] == "10.0.0.2"
    assert {n["netns"] for n in man["nodes"].values()} == set(man["netns"])
    assert any(p["cmd"] == ["sleep", "30"] and p["node"] == "DRO001A" for p in man["processes"])
    pid = b.apps[0]["pid"]
    time.sleep(0.2)
    cg = Path(f"/proc/{pid}/cgroup").read_text()
    assert f"skyemu-{b.run.run_id}" in cg  # the CPU-limited group's cgroup
    cpu_max = [Path(c) / "cpu.max" for c in man["cgroups"] if c.endswith("DRO001A")]
    if cpu_max and cpu_max[0].exists():
        quota, period = cpu_max[0].read_text().split()
        assert int(quota) / int(period) == pytest.approx(0.5)
    assert sim.pacer is not None  # emulated runs are paced
    b.close()
    assert not any(os.path.exists(f"/run/netns/{n}") for n in man["netns"])
    assert not os.path.exists(f"/proc/{pid}") or "zombie" in Path(f"/proc/{pid}/status").read_text().lower()
    assert json.loads((b.run_dir / "manifest.json").read_text())["state"] == "cleaned"


# ---------------------------------------------------------------------------------------------- links
@needs_netns
@needs_ping
def test_ping_between_two_nodes_through_the_medium(backends):
    _sim, b = backends(scenario())
    place(b, antenna_distance_pos(40.0))
    r = ping(b.fleet, "bs1", b.fleet["DRO001A"].ip, 20)
    assert r["received"] >= 19, r["out"]
    time.sleep(0.3)  # counters are published every 0.1 s
    c = b.counters()
    assert c["rx"][1, 0] >= 19 and c["rx"][0, 1] >= 19  # bs1 -> drone and back, through the medium
    place(b, antenna_distance_pos(600.0))  # out of range: nothing arrives
    r = ping(b.fleet, "bs1", b.fleet["DRO001A"].ip, 10)
    assert r["received"] == 0


def _predict_ping(per, rate, retry_limit, nbytes=98, samples=20000, q=10):
    """(loss, mean airtime ms of a successful request + reply, its ``q``-th percentile ms) from the medium's
    own timing model."""
    from skyemu.net.emu import MacTiming

    timing = MacTiming(retry_limit=retry_limit)
    rng = np.random.default_rng(1)
    u = iter(rng.random(samples * 64).tolist())
    ok_air, fails = [], 0
    for _ in range(samples):
        a1 = timing.unicast(nbytes, rate, per, True, lambda: next(u))
        a2 = timing.unicast(nbytes, rate, per, True, lambda: next(u))
        if a1[0] and a2[0]:
            ok_air.append(a1[2] + a2[2])
        else:
            fails += 1
    if not ok_air:
        return fails / samples, float("nan"), float("nan")
    air = np.asarray(ok_air) / 1e3
    return fails / samples, float(np.mean(air)), float(np.percentile(air, q))


@needs_netns
@needs_ping
def test_rtt_and_loss_follow_the_channel_at_three_distances(backends):
    """Ping RTT = host overhead (kernel, scheduling) + the medium's airtime. The overhead is estimated in the
    same ping run as the RTT (its 10th percentile minus the model's 10th percentile of airtime): an overhead
    measured in another window (an earlier baseline ping) drifts by milliseconds on a loaded host, and
    subtracting it gave a negative "RTT" once."""
    _sim, b = backends(scenario(network={"mac": {"retryLimit": 1}}))
    static_arp(b)
    drone = b.fleet["DRO001A"].ip
    results = []
    for d in (120.0, 250.0, 290.0):  # 24 Mbit/s PER ~0.1, 6 Mbit/s PER ~0.15, 2 Mbit/s PER ~0.3
        place(b, antenna_distance_pos(d))
        per = float(b.links.array("per")[1, 0])
        rate = float(b.links.array("rate_mbit_s")[1, 0])
        assert b.links.array("per")[0, 1] == pytest.approx(per, abs=0.02)
        loss_pred, air_ms, air_p10 = _predict_ping(per, rate, 1)
        r = ping(b.fleet, "bs1", drone, 400, 0.005)
        rtts = np.sort(np.asarray(r["rtts_ms"], float))
        overhead = float(np.percentile(rtts, 10)) - air_p10  # the host's share, in this very window
        # mean of the delay distribution without the top 1 % (host scheduling stalls, not the medium)
        rtt = float(np.mean(rtts[: max(1, int(len(rtts) * 0.99))])) - overhead
        results.append((d, per, rate, loss_pred, r["loss"], air_ms, rtt, overhead))
        assert r["loss"] == pytest.approx(loss_pred, abs=0.06 + 0.3 * loss_pred), results
        assert overhead > -0.05, results  # nothing crosses the medium faster than its airtime
        assert rtt == pytest.approx(air_ms, rel=0.25, abs=0.3), results
    assert results[0][6] < results[1][6] < results[2][6]  # slower rates, more retries: longer RTT


def _iperf(b, server, client, seconds, udp_rate=None):
    srv = b.fleet.exec(server, ["iperf3", "-s", "-1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(0.3)
    cmd = ["iperf3", "-c", b.fleet[server].ip, "-t", str(seconds), "-J"]
    if udp_rate is not None:
        cmd += ["-u", "-b", f"{udp_rate}M", "-l", "1472"]
    cli = b.fleet.exec(client, cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    out = cli.communicate(timeout=seconds + 20)[0]
    srv.wait(timeout=10)
    end = json.loads(out)["end"]
    if udp_rate is not None:
        s = end["sum"]
        return s["bits_per_second"] * (1 - s["lost_percent"] / 100) / 1e6
    return end["sum_received"]["bits_per_second"] / 1e6


def _predict_goodput(per, rate, retry_limit, data_bytes, frame_bytes, ack_bytes=None, acks_per_frame=0.0):
    """Goodput (Mbit/s) of a saturated sender: payload bits per frame / mean channel time per frame, from
    the medium's MacTiming (data frames, plus TCP ACK frames sharing the channel)."""
    from skyemu.net.emu import MacTiming

    timing = MacTiming(retry_limit=retry_limit)
    rng = np.random.default_rng(2)
    u = iter(rng.random(400000).tolist())
    air, ok = [], 0
    for _ in range(20000):
        a = timing.unicast(frame_bytes, rate, per, True, lambda: next(u))
        ok += a[0]
        air.append(a[2])
    t = float(np.mean(air))
    if acks_per_frame:
        ta = np.mean([timing.unicast(ack_bytes, rate, per, True, lambda: next(u))[2] for _ in range(5000)])
        t += acks_per_frame * float(ta)
    return data_bytes * 8 * (ok / 20000) / t


@needs_netns
@needs_iperf
def test_iperf3_goodput_falls_with_distance_as_the_model_predicts(backends):
    _sim, b = backends(scenario(network={"mac": {"queueLimit": 50}}))  # short queue: steady state fast
    static_arp(b)
    rows = []
    for d in (40.0, 120.0, 230.0):
        place(b, antenna_distance_pos(d))
        per = float(b.links.array("per")[0, 1])
        rate = float(b.links.array("rate_mbit_s")[0, 1])
        udp = _iperf(b, "bs1", "DRO001A", 2, udp_rate=max(2.0, 1.5 * rate))
        udp_pred = _predict_goodput(per, rate, 7, 1472, 1514)
        tcp = _iperf(b, "bs1", "DRO001A", 3)
        tcp_pred = _predict_goodput(per, rate, 7, 1448, 1514, ack_bytes=66, acks_per_frame=0.5)
        rows.append(dict(d=d, per=per, rate=rate, udp=udp, udp_pred=udp_pred, tcp=tcp, tcp_pred=tcp_pred))
    for r in rows:
        assert r["udp"] == pytest.approx(r["udp_pred"], rel=0.2), rows
        assert r["tcp"] == pytest.approx(r["tcp_pred"], rel=0.2), rows
    assert rows[0]["udp"] > rows[1]["udp"] > rows[2]["udp"]
    assert rows[0]["tcp"] > rows[1]["tcp"] > rows[2]["tcp"]


@needs_netns
def test_broadcast_reaches_only_nodes_in_range(backends):
    from skyemu.net.transport import BROADCAST

    _sim, b = backends(scenario(n_drones=3))
    # drones 0 and 1 near the station, drone 2 600 m away
    place(b, [[0, 0, 2], [-6, 0, 2], [-590, 0, 2]])
    tr = b.transport
    got = {i: [] for i in range(4)}
    for i in range(4):
        tr.on_receive(i, got[i].append, port=6001)
    for _ in range(5):
        tr.send("bs1", BROADCAST, {"hello": "all"}, port=6001)
        time.sleep(0.02)
    deadline = time.time() + 2
    while time.time() < deadline and not (got[0] and got[1] and len(got[0]) == 5):
        tr.poll()
        time.sleep(0.01)
    time.sleep(0.2)
    tr.poll()
    assert len(got[0]) == 5 and len(got[1]) == 5 and got[2] == [] and got[3] == []  # bs1 not its own
    assert got[0][0].payload == {"hello": "all"} and got[0][0].dst == BROADCAST and got[0][0].src == 3


@needs_netns
def test_drone_flying_out_of_coverage_stops_receiving_and_comes_back(backends):
    net = {"radio": {"txPower": -20}, "baseStationRadio": {"txPower": -20}}  # range ~33 m
    sim, b = backends(scenario(network=net, stations=(("bs1", (10.0, 0.0, 0.0)),)))
    from skyemu.sim.clock import Pacer

    sim.pacer = Pacer(0.02, speed=4.0)  # 4x real time for the test (the medium works in wall time)
    static_arp(b)  # (ARP retries run on the wall clock, 1 s apart: too slow for a compressed flight)
    b.install_stages()
    tr = b.transport
    rx_t: list[float] = []
    tr.on_receive("DRO001A", lambda dg: rx_t.append(dg.recv_t), port=6002)
    tr.call_every(0.1, lambda: tr.send("bs1", "DRO001A", {"ping": tr.now()}, port=6002))
    st = sim.state
    dist: list[tuple[float, float]] = []

    def mission():
        t = sim.t
        x = 0.0 if t < 2 or t > 14 else 70.0  # out to 60 m from the station, then home
        st.target[0, 0:3] = (x, 0.0, 5.0)
        dist.append((t, float(np.linalg.norm(st.pos_w[0] - np.array([10.0, 0.0, 2.0])))))

    sim.add_stage("test_mission", mission, 10.0, after="network")

    while sim.t < 24.0:
        sim.step(25)
    d = dict(dist)
    far = [t for t, x in dist if x > 45]
    assert far, "the drone never left coverage"
    t_out, t_back = far[0], far[-1]
    rx = np.array(rx_t)
    assert ((rx > 1.0) & (rx < 2.0)).sum() >= 5  # in coverage at the start
    assert ((rx > t_out + 0.5) & (rx < t_back - 0.5)).sum() == 0  # nothing while out of range
    assert (rx > t_back + 2.0).sum() >= 5, (t_out, t_back, rx[-10:], d)  # back in coverage


@needs_netns
def test_scapy_listing1_packet_arrives_in_the_drone_namespace(backends):
    pytest.importorskip("scapy")
    _sim, b = backends(scenario())
    place(b, antenna_distance_pos(30.0))
    drone, bs = b.fleet["DRO001A"], b.fleet["bs1"]
    sniff = b.fleet.exec(
        "DRO001A",
        [PY, "-c", textwrap.dedent("""
            import socket, sys
            s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x0800))
            s.bind(("wlan0", 0)); s.settimeout(8)
            while True:
                f = s.recv(65535)
                if f[23] == 6 and f[36:38] == (12345).to_bytes(2, "big") and b"Hello drone" in f:
                    print("GOT", socket.inet_ntoa(f[26:30])); sys.exit(0)
        """)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    time.sleep(0.5)
    send = b.fleet.exec(
        "bs1",
        [PY, "-c", "from scapy.all import IP, TCP, Raw, send; "
         f"send(IP(dst='{drone.ip}')/TCP(dport=12345)/Raw(load=b'Hello drone'), "
         "count=3, inter=0.2, verbose=0)"],
    )  # fmt: skip
    assert send.wait(timeout=30) == 0
    out = sniff.communicate(timeout=15)[0]
    assert sniff.returncode == 0 and f"GOT {bs.ip}" in out


# ---------------------------------------------------------------------------------------------- lifecycle
def _netns_of(rid):
    return [
        n
        for n in (os.listdir("/run/netns") if os.path.isdir("/run/netns") else [])
        if n.startswith(f"se-{rid}-")
    ]


@needs_netns
def test_sigkill_of_a_run_then_net_cleanup_leaves_nothing(tmp_path):
    out = tmp_path / "killed"
    code = textwrap.dedent(f"""
        import os, signal, sys, time
        sys.path.insert(0, {str(ROOT)!r})
        from tests.netns.test_emu_backend import scenario
        from skyemu.sim import Simulation
        from skyemu.net.emu.backend import EmuBackend
        apps = [{{"node": "DRO001A", "cmd": ["sleep", "60"]}}]
        scn = scenario(n_drones=2, network={{"emulation": {{"apps": apps}}}})
        sim = Simulation(scn, out_dir={str(out)!r}, options={{"network": "off", "allow_apps": True}})
        b = EmuBackend(sim, scn.network)
        print(b.run.run_id, b.medium.pid, b.apps[0]["pid"], flush=True)
        time.sleep(60)
    """)
    p = subprocess.Popen([PY, "-c", code], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    line = p.stdout.readline().split()
    assert line, "the run did not start"
    rid, medium_pid, app_pid = line[0], int(line[1]), int(line[2])
    try:
        assert len(_netns_of(rid)) == 3
        p.send_signal(signal.SIGKILL)
        p.wait(10)
        time.sleep(0.3)
        assert len(_netns_of(rid)) == 3  # the crash left everything behind
        r = subprocess.run([PY, "-m", "skyemu", "net", "cleanup"], capture_output=True, text=True, cwd=ROOT)
        assert r.returncode == 0, r.stderr
    finally:
        subprocess.run([PY, "-m", "skyemu", "net", "cleanup", "--run", rid], capture_output=True, cwd=ROOT)
    assert _netns_of(rid) == []
    for pid in (medium_pid, app_pid):
        assert (
            not os.path.exists(f"/proc/{pid}")
            or " Z" in Path(f"/proc/{pid}/stat").read_text()[-60:]
            or (Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0] == "Z")
        )
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout
    assert f"se{rid}" not in links
    assert not (index_path() / f"{rid}.json").exists()


@needs_netns
@needs_ping
def test_a_run_never_removes_another_runs_namespaces(backends):
    _sim1, b1 = backends(scenario(), name="one")
    _sim2, b2 = backends(scenario(), name="two")
    assert b1.run.run_id != b2.run.run_id
    for b in (b1, b2):
        place(b, antenna_distance_pos(20.0))
    ns2 = _netns_of(b2.run.run_id)
    b1.close()
    assert _netns_of(b1.run.run_id) == [] and _netns_of(b2.run.run_id) == ns2
    r = ping(b2.fleet, "bs1", b2.fleet["DRO001A"].ip, 5)
    assert r["received"] >= 4
    from skyemu.net.emu import cleanup

    cleanup()  # no argument: only runs whose owner is gone; b2's owner (this process) lives
    assert _netns_of(b2.run.run_id) == ns2


# ---------------------------------------------------------------------------------------------- end to end
@needs_netns
def test_skyemu_run_network_emu_end_to_end(tmp_path):
    scn = json.loads((ROOT / "scenarios" / "first.json").read_text())
    scn["duration"] = 4
    scn["world"]["baseStations"] = [{"name": "bs1", "pos": [50.0, 20.0, 0.0]}]
    scn["network"] = {"statusInterval": 1.0, "emulation": {"pcap": True}}
    path = tmp_path / "scn.json"
    path.write_text(json.dumps(scn))
    out = tmp_path / "run"
    r = subprocess.run(
        [PY, "-m", "skyemu", "run", str(path), "--network", "emu", "--out", str(out), "-q", "--no-plots"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    man = json.loads((out / "manifest.json").read_text())
    assert man["state"] == "cleaned" and man["nodes"]
    assert not any(os.path.exists(f"/run/netns/{n}") for n in man["netns"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["network"]["mode"] == "emu"
    assert summary["network"]["status_reports"]["received"] >= 2  # real UDP through the medium
    assert (out / "medium.pcap").stat().st_size > 24
    assert "network.emulation" not in r.stderr  # no false "only used in emulated mode" warning
    import pyarrow.parquet as pq

    msgs = pq.read_table(out / "network_messages.parquet").to_pylist()
    delivered = [m for m in msgs if (m["src"], m["dst"]) == ("DRO001A", "bs1") and m["recv_t"] == m["recv_t"]]
    assert len(delivered) >= 2
    assert all(0 <= m["recv_t"] - m["sent_t"] < 0.5 for m in delivered)  # real UDP through the medium, paced
    links = (out / "network_links.csv").read_text().splitlines()
    assert links[0].startswith("src,dst,sent,delivered") and any(
        ln.startswith("DRO001A,bs1,") for ln in links
    )
    net = summary["network"]
    assert net["messages_delivered"] >= 2 and net["latency_ms"]["p50"] is not None and net["pdr"] > 0.5
