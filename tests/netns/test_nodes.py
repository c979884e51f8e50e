"""Namespaces, TAPs, addresses, manifest, exec_in_node, cgroups and uplinks (root)."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest

from conftest import Emu, needs_netns, needs_ping
from skyemu.net.emu.manifest import index_path

pytestmark = needs_netns


def _links(netns: str) -> dict[str, dict[str, object]]:
    from pyroute2 import IPRoute

    with IPRoute(netns=netns, flags=0) as ipr:
        out = {}
        for link in ipr.get_links():
            name = link.get("ifname")
            addrs = [a.get("address") for a in ipr.get_addr(index=link["index"], family=2)]
            out[name] = {
                "mac": link.get("address"),
                "mtu": link.get("mtu"),
                "up": bool(link["flags"] & 1),
                "addrs": addrs,
            }
        return out


def test_fleet_up_creates_named_namespaces_with_wlan0(emu: Emu) -> None:
    from skyemu.net.emu import NodeSpec

    rid = emu.run.run_id
    f = emu.fleet(["uav0", NodeSpec("bs0", base_station=True), "uav1"])
    assert [n.netns for n in f.nodes] == [f"se-{rid}-uav0", f"se-{rid}-bs0", f"se-{rid}-uav1"]
    assert f["bs0"].ip == "10.0.0.1" and f["uav0"].ip == "10.0.0.2"  # base stations first
    for n in f.nodes:
        assert os.path.exists(f"/run/netns/{n.netns}")
        links = _links(n.netns)
        assert set(links) == {"lo", "wlan0"}
        assert links["lo"]["up"] and links["wlan0"]["up"]
        assert links["wlan0"]["mac"] == n.mac and links["wlan0"]["mtu"] == 1500
        assert links["wlan0"]["addrs"] == [n.ip]
        assert int(n.mac.split(":")[0], 16) & 2  # locally administered
    m = json.loads(Path(emu.run.manifest.path).read_text())
    assert set(m["netns"]) == {n.netns for n in f.nodes}
    idx = json.loads((index_path() / f"{rid}.json").read_text())
    assert idx["manifest"] == str(emu.run.manifest.path) and idx["owner"]["pid"] == os.getpid()
    f.down()
    assert not any(os.path.exists(f"/run/netns/{n.netns}") for n in f.nodes)


def test_exec_in_node_runs_inside_and_is_recorded(emu: Emu) -> None:
    f = emu.fleet(["a", "b"])
    p = f.exec("b", ["cat", "/proc/net/dev"], stdout=subprocess.PIPE, text=True)
    out = p.communicate(timeout=10)[0]
    assert "wlan0" in out and p.returncode == 0
    procs = emu.run.manifest.data["processes"]
    assert procs[-1]["pid"] == p.pid and procs[-1]["node"] == "b" and procs[-1]["start_time"] > 0
    sleeper = f.exec("a", ["sleep", "60"])
    f.down()  # terminates node processes
    assert sleeper.poll() is not None


def test_cpu_limit_with_cgroups(emu: Emu) -> None:
    from skyemu.net.emu import NodeSpec
    from skyemu.net.emu.cgroups import detect_cgroups

    sup = detect_cgroups()
    if sup.cpu_parent is None:
        pytest.skip(f"no cgroup cpu controller: {sup.reason or 'cpu not available'}")
    f = emu.fleet([NodeSpec("slow", cpu=0.2)])
    node = f["slow"]
    assert node.cgroup is not None and node.cgroup.dirs
    p = f.exec("slow", ["sh", "-c", "while :; do :; done"])
    time.sleep(1.5)
    with open(f"/proc/{p.pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    cpu_s = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    assert p.pid in node.cgroup.pids()
    assert cpu_s < 0.5, f"busy loop used {cpu_s:.2f} s CPU in 1.5 s with a 0.2-core limit"
    dirs = [str(d) for d in node.cgroup.dirs]
    f.down()
    assert not any(os.path.isdir(d) for d in dirs)


def test_uplink_veth_configured_and_removed(emu: Emu) -> None:
    from pyroute2 import IPRoute

    from skyemu.net.emu import NodeSpec

    f = emu.fleet([NodeSpec("bs", base_station=True), "uav"])
    up = f.add_uplink("bs", routes_in_nodes=True)
    assert up.host_ifname.startswith(f"se{emu.run.run_id}") and len(up.host_ifname) <= 15
    with IPRoute() as host:
        idx = host.link_lookup(ifname=up.host_ifname)
        assert idx
        assert [a.get("address") for a in host.get_addr(index=idx[0], family=2)] == [up.host_ip]
    assert _links(f["bs"].netns)["uplink0"]["addrs"] == [up.node_ip]
    with IPRoute(netns=f["uav"].netns, flags=0) as ipr:
        gws = [r.get("gateway") for r in ipr.get_routes(family=2)]
        assert f["bs"].ip in gws
    f.down()
    with IPRoute() as host:
        assert not host.link_lookup(ifname=up.host_ifname)


def test_bringup_failure_leaves_nothing(emu: Emu) -> None:
    from skyemu.net.emu import Fleet, NodeSpec

    f = Fleet(emu.run, [NodeSpec("x")], subnet="10.0.0.0/30")
    f.static_arp = True
    f.mtu = 10**6  # rejected by the kernel after the namespace exists
    with pytest.raises(Exception):  # noqa: B017 - netlink error class varies
        f.up()
    assert not os.path.exists(f"/run/netns/{f['x'].netns}")


def test_memory_limit_with_cgroups(emu: Emu) -> None:
    from skyemu.net.emu import NodeSpec
    from skyemu.net.emu.cgroups import _own_groups, detect_cgroups

    sup = detect_cgroups()
    if sup.memory_parent is None:
        pytest.skip(f"no cgroup memory controller: {sup.reason or 'memory not available'}")
    own = _own_groups().get("memory", "/")
    if sup.version == 1 and own != "/":
        pytest.skip(f"this process's memory cgroup {own} belongs to whoever started it; not nesting groups")
    f = emu.fleet([NodeSpec("small", memory_mb=32)])
    node = f["small"]
    assert node.cgroup is not None
    limit_file = "memory.max" if sup.version == 2 else "memory.limit_in_bytes"
    assert int((node.cgroup.dirs[0] / limit_file).read_text()) == 32 * 2**20


@needs_ping
def test_tap_fd_keeps_working_after_move_to_namespace(emu: Emu) -> None:
    """The alternative bring-up path: TAP created in the host namespace, moved by netlink."""
    import select

    from pyroute2 import IPRoute

    from skyemu.net.emu.manifest import host_ifname
    from skyemu.net.emu.nodes import Node, exec_in_node
    from skyemu.net.emu.nsexec import in_new_netns, remove_netns
    from skyemu.net.emu.tap import open_tap

    rid = emu.run.run_id
    ns, name = f"se-{rid}-moved", host_ifname(rid, 0, "m")
    emu.run.manifest.record(netns=[ns], interfaces=[{"name": "wlan0", "netns": ns, "host_name": name}])
    in_new_netns([ns], lambda _n: None)
    fd = open_tap(name)
    try:
        with IPRoute() as host:
            idx = host.link_lookup(ifname=name)[0]
            host.link("set", index=idx, net_ns_fd=ns, ifname="wlan0")
        with IPRoute(netns=ns, flags=0) as ipr:
            w = ipr.link_lookup(ifname="wlan0")[0]
            ipr.addr("add", index=w, address="10.0.0.1", prefixlen=24)
            ipr.link("set", index=w, state="up")
        node = Node(0, "moved", ns, "02:00:00:00:00:01", "10.0.0.1", 24, run=emu.run)
        exec_in_node(
            node,
            ["ping", "-c", "1", "-W", "1", "10.0.0.2"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        types = []
        deadline = time.monotonic() + 5.0
        while b"\x08\x06" not in types and time.monotonic() < deadline:  # IPv6 chatter may come first
            r, _, _ = select.select([fd], [], [], 0.5)
            if r:
                types.append(os.read(fd, 65536)[12:14])
        assert b"\x08\x06" in types, types  # the ARP request for 10.0.0.2 came out of the moved TAP
        node.procs[0].wait(timeout=5)
    finally:
        os.close(fd)
        remove_netns(ns)
