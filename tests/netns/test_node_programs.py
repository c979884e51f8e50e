"""What programs inside nodes see (root): names resolve from the run's hosts file, ``/sys`` is the node's,
``skyemu net iw`` gives the iw view from the channel, ``skyemu net shell`` runs ``NODE CMD`` lines."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from tests.netns.conftest import needs_netns, needs_ping
from tests.netns.test_emu_backend import backends, place, scenario  # noqa: F401  (fixture)

pytestmark = [needs_netns, needs_ping]
ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "skyemu", *args], input=stdin, capture_output=True,
                          text=True, cwd=ROOT, timeout=60)  # fmt: skip


def test_node_names_resolve_inside_nodes_and_the_hosts_files_go_with_the_run(backends):  # noqa: F811
    scn = scenario(n_drones=1, stations=(("bs1", (10.0, 0.0, 0.0)), ("Base Station", (-10.0, 0.0, 0.0))))
    _sim, b = backends(scn)
    place(b, [[0.0, 0.0, 2.0]])
    p = b.fleet.exec("DRO001A", ["ping", "-n", "-c", "2", "-i", "0.05", "-W", "2", "bs1"],
                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    out = p.communicate(timeout=30)[0]
    assert p.returncode == 0 and f"PING bs1 ({b.fleet['bs1'].ip})" in out, out
    g = b.fleet.exec("bs1", ["getent", "hosts", "Base_Station", "DRO001A"], stdout=subprocess.PIPE, text=True)
    lines = g.communicate(timeout=10)[0].split("\n")
    assert lines[0].split()[0] == b.fleet["Base Station"].ip and lines[1].split()[0] == b.fleet["DRO001A"].ip
    s = b.fleet.exec("DRO001A", ["ls", "/sys/class/net"], stdout=subprocess.PIPE, text=True)
    assert sorted(s.communicate(timeout=10)[0].split()) == ["lo", "wlan0"]  # the node's own /sys
    dirs = [f"/etc/netns/{n.netns}" for n in b.fleet.nodes]
    assert all(os.path.isfile(f"{d}/hosts") for d in dirs)
    man = json.loads((b.run_dir / "manifest.json").read_text())
    assert sorted(man["files"]) == sorted(dirs)
    b.close()
    assert not any(os.path.exists(d) for d in dirs)


def test_net_iw_shows_link_and_station_dump_from_the_channel(backends):  # noqa: F811
    serving = {0: 1}
    _sim, b = backends(scenario(network={"adhoc": False}), gateway=lambda i: serving.get(i))
    place(b, [[-30.0, 0.0, 2.0]])  # 40 m from bs1's antenna
    p = b.fleet.exec("DRO001A", ["ping", "-n", "-c", "5", "-i", "0.02", "-W", "2", "bs1"],
                     stdout=subprocess.DEVNULL)  # fmt: skip
    p.wait(timeout=30)
    time.sleep(0.3)
    b._iw_next = 0.0  # write the view now (normally about once per simulated second)
    place(b, [[-30.0, 0.0, 2.0]])
    rid = b.run.run_id
    link = _cli("net", "iw", "DRO001A", "--run", rid)
    assert link.returncode == 0, link.stderr
    bs = b.fleet["bs1"]
    assert f"Connected to {bs.mac} (on wlan0)" in link.stdout and f"SSID: skyemu-{rid}" in link.stdout
    rssi = float(b.state.all_pairs()[0][0, 1])  # the shared link state at that position: [rx, tx] dBm
    assert f"signal: {rssi:.0f} dBm" in link.stdout
    rec = json.loads(_cli("net", "iw", "DRO001A", "--run", rid, "--json").stdout)
    assert rec["connected_to"] == "bs1" and rec["link"]["tx_packets"] >= 5 and rec["link"]["rx_packets"] >= 5
    dump = _cli("net", "iw", "bs1", "--run", rid)
    assert f"Station {b.fleet['DRO001A'].mac} (on wlan0)" in dump.stdout and "tx bitrate:" in dump.stdout
    serving[0] = None
    b._iw_next = 0.0
    place(b, [[-30.0, 0.0, 2.0]])
    assert _cli("net", "iw", "DRO001A", "--run", rid).stdout.strip() == "Not connected."
    assert "Station" not in _cli("net", "iw", "bs1", "--run", rid).stdout


def test_net_shell_runs_a_ping_between_nodes_by_name(backends):  # noqa: F811
    _sim, b = backends(scenario())
    place(b, [[0.0, 0.0, 2.0]])
    r = _cli(
        "net", "shell", "--run", b.run.run_id, stdin="nodes\nDRO001A ping -n -c 2 -i 0.05 -W 2 bs1\nexit\n"
    )
    assert r.returncode == 0, r.stderr
    assert f"PING {b.fleet['bs1'].ip} ({b.fleet['bs1'].ip})" in r.stdout  # 'bs1' became its IP, Mininet style
    assert "2 received" in r.stdout and "DRO001A" in r.stdout
