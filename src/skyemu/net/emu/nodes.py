"""Emulated nodes: one network namespace per node with loopback up and a ``wlan0`` TAP inside it.

Bring-up (no subprocess, no fork): one helper thread creates each namespace ``se-<runid>-<node>`` in turn
(``unshare`` + bind mount on ``/run/netns``), and inside it disables IPv6 (unless asked), opens the TAP
``wlan0`` directly in the node namespace (persistent, this process keeps its fd for the medium; creating it
in place avoids the ~16 ms ``synchronize_net`` of a netlink namespace move) and, over one pyroute2 socket
bound to that namespace, brings ``lo`` and ``wlan0`` up with MAC and MTU and adds the address. Every name is
written to the run manifest before it is created (one write for the whole fleet).

Teardown: stop node processes, close the TAP fds, delete uplinks, unmount the namespaces; the kernel then
destroys the namespaces and their devices asynchronously, in one batch.

Node ``i`` keeps index ``i`` of the caller's list (the index of the link table rows / columns); MAC
``02:53:45:xx:xx:xx`` carries ``i``; addresses are allocated from ``subnet`` base stations first.
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import shlex
import shutil
import socket
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from skyemu.net.emu.cgroups import CgroupSupport, NodeCgroup, RunCgroups, detect_cgroups, remove_cgroup_dirs
from skyemu.net.emu.manifest import Run, host_ifname, netns_name
from skyemu.net.emu.nsexec import NETNS_DIR, in_netns, in_new_netns, remove_netns, write_sysctl
from skyemu.net.emu.procs import ProcIdentity, terminate
from skyemu.net.emu.tap import open_tap

WLAN = "wlan0"
UPLINK = "uplink0"
ETC_NETNS = "/etc/netns"


def node_mac(index: int) -> str:
    """Locally administered unicast MAC for node ``index`` (``02:53:45`` + 24-bit index)."""
    if not 0 <= index < 2**24:
        raise ValueError("node index out of range")
    return f"02:53:45:{index >> 16:02x}:{(index >> 8) & 0xFF:02x}:{index & 0xFF:02x}"


@dataclass(frozen=True)
class NodeSpec:
    """What to create for one node: a name, whether it is a base station (addresses are handed out to
    base stations first) and optional limits for processes started in it (``cpu`` in cores, ``memory_mb``
    in MiB; need cgroups)."""

    name: str
    base_station: bool = False
    cpu: float | None = None
    memory_mb: float | None = None


@dataclass
class Node:
    """A created node. ``tap_fd`` is the host-side fd of its ``wlan0`` TAP (-1 once closed)."""

    index: int
    name: str
    netns: str
    mac: str
    ip: str
    prefixlen: int
    base_station: bool = False
    ifname: str = WLAN
    tap_fd: int = -1
    cgroup: NodeCgroup | None = None
    run: Run | None = field(default=None, repr=False)
    procs: list[subprocess.Popen[Any]] = field(default_factory=list, repr=False)

    @property
    def mac_bytes(self) -> bytes:
        """The MAC as 6 bytes."""
        return bytes.fromhex(self.mac.replace(":", ""))

    @property
    def netns_path(self) -> str:
        """``/run/netns/<netns>``."""
        return f"{NETNS_DIR}/{self.netns}"


@dataclass
class Uplink:
    """A routed veth pair between a node (``uplink0``) and the host (``host_ifname``)."""

    node: Node
    host_ifname: str
    host_ip: str
    node_ip: str
    prefixlen: int


def exec_in_node(
    node: Node, cmd: Sequence[str], *, user: str | int | None = None, **popen_kwargs: Any
) -> subprocess.Popen[Any]:
    """Start ``cmd`` inside ``node``'s network namespace and record ``(pid, start time)`` in the run
    manifest: ``ip netns exec <netns>`` when the node has an ``/etc/netns/<netns>`` folder (its hosts file
    is bind-mounted on ``/etc/hosts`` and ``/sys`` shows the node's interfaces, in a private mount
    namespace), else ``nsenter --net``; with a cgroup, a ``sh`` wrapper joins it first, then ``exec``s. The
    process leads a new session (``start_new_session=True`` unless overridden) so cleanup can signal its
    group. ``user`` (a name or uid; None = as the caller) switches to that user and its primary group with
    ``setpriv`` after entering the namespace (supplementary groups, inheritable and bounding capabilities
    dropped; ``HOME``, ``USER`` and ``LOGNAME`` set). Other keyword arguments go to
    :class:`subprocess.Popen`."""
    as_user: list[str] = []
    if user is not None:
        import pwd

        from skyemu.net.emu.policy import resolve_user

        uid, gid, home = resolve_user(user)
        as_user = ["setpriv", f"--reuid={uid}", f"--regid={gid}", "--clear-groups", "--inh-caps=-all",
                   "--bounding-set=-all", "--"]  # fmt: skip
        env = dict(popen_kwargs.get("env") or os.environ)
        env.update(HOME=home, USER=pwd.getpwuid(uid).pw_name, LOGNAME=pwd.getpwuid(uid).pw_name)
        popen_kwargs["env"] = env
    if os.path.isdir(f"{ETC_NETNS}/{node.netns}"):  # iproute2's convention: its hosts file, its own /sys
        argv = ["ip", "netns", "exec", node.netns, *as_user, *cmd]
    else:
        argv = ["nsenter", f"--net={node.netns_path}", "--", *as_user, *cmd]
    if node.cgroup is not None and node.cgroup.dirs:
        joins = "".join(f"echo $$ > {shlex.quote(p)} && " for p in node.cgroup.procs_files())
        argv = ["/bin/sh", "-c", joins + 'exec "$@"', "sh", *argv]
    popen_kwargs.setdefault("start_new_session", True)
    proc = subprocess.Popen(argv, **popen_kwargs)
    with contextlib.suppress(ProcessLookupError):
        ident = ProcIdentity.of(proc.pid)
        if node.run is not None:
            node.run.manifest.record_process(ident, list(cmd), node.name)
    node.procs.append(proc)
    return proc


class Fleet:
    """The nodes of one run. ``up()`` creates them, ``down()`` removes them (stop the medium first: it
    uses the TAP fds). Usable as a context manager.

    Args:
        run: the run whose manifest records everything.
        specs: one per node, in link-table index order.
        subnet: IPv4 subnet for ``wlan0`` addresses (base stations get the first host addresses).
        mtu: MTU of ``wlan0``.
        ipv6: keep IPv6 enabled in nodes (off by default: no DAD / MLD / RS chatter on the medium).
        static_arp: add permanent neighbour entries for every other node (N² netlink calls).
        cgroups: cgroup support to use for nodes with limits (default: :func:`detect_cgroups`).
        hosts: write ``/etc/netns/<netns>/hosts`` for every node (every node's name → its IP, plus
            ``localhost``), so names resolve for programs started with :func:`exec_in_node` /
            ``ip netns exec`` (skipped if ``/etc`` is not writable).
    """

    def __init__(
        self,
        run: Run,
        specs: Sequence[NodeSpec],
        *,
        subnet: str = "10.0.0.0/16",
        mtu: int = 1500,
        ipv6: bool = False,
        static_arp: bool = False,
        cgroups: CgroupSupport | None = None,
        hosts: bool = True,
    ) -> None:
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise ValueError("node names must be unique")
        kernel: dict[str, str] = {}
        for nm in names:
            other = kernel.setdefault(netns_name(run.run_id, nm), nm)
            if other != nm:
                raise ValueError(
                    f"node names '{other}' and '{nm}' map to the same namespace "
                    f"{netns_name(run.run_id, nm)!r}; rename one of them"
                )
        net = ipaddress.ip_network(subnet)
        if net.num_addresses - 2 < len(specs):
            raise ValueError(f"subnet {subnet} too small for {len(specs)} nodes")
        self.run = run
        self.specs = list(specs)
        self.mtu = mtu
        self.ipv6 = ipv6
        self.static_arp = static_arp
        self.hosts = hosts
        self._cgroup_support = cgroups
        self._cgroups: RunCgroups | None = None
        self.uplinks: list[Uplink] = []
        order = sorted(range(len(specs)), key=lambda i: not specs[i].base_station)
        hosts = net.hosts()  # pyright: ignore[reportAssignmentType]
        ips: dict[int, str] = {i: str(next(hosts)) for i in order}
        rid = run.run_id
        self.nodes = [
            Node(
                i,
                s.name,
                netns_name(rid, s.name),
                node_mac(i),
                ips[i],
                net.prefixlen,
                s.base_station,
                run=run,
            )
            for i, s in enumerate(specs)
        ]
        self._by_name = {n.name: n for n in self.nodes}
        self.is_up = False

    # -- access -------------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.nodes)

    def __getitem__(self, key: int | str) -> Node:
        return self._by_name[key] if isinstance(key, str) else self.nodes[key]

    @property
    def tap_fds(self) -> list[int]:
        """TAP fds in node-index order (for the medium)."""
        return [n.tap_fd for n in self.nodes]

    @property
    def macs(self) -> list[bytes]:
        """MACs (6 bytes) in node-index order (for the medium)."""
        return [n.mac_bytes for n in self.nodes]

    def exec(
        self, node: int | str, cmd: Sequence[str], *, user: str | int | None = None, **popen_kwargs: Any
    ) -> subprocess.Popen[Any]:
        """:func:`exec_in_node` on ``self[node]``."""
        return exec_in_node(self[node], cmd, user=user, **popen_kwargs)

    # -- bring-up -----------------------------------------------------------------------------------------
    def up(self) -> Fleet:
        """Create every namespace, TAP, address (and cgroup). On failure, what was made is removed."""
        self.run.manifest.record(
            netns=[n.netns for n in self.nodes],
            interfaces=[{"name": n.ifname, "netns": n.netns, "host_name": None} for n in self.nodes],
        )
        self.is_up = True
        try:
            self._make_cgroups()
            by_ns = {n.netns: n for n in self.nodes}
            in_new_netns(by_ns, lambda ns: self._setup_inside(by_ns[ns]))
            if self.hosts:
                self._write_hosts()
        except BaseException:
            self.down()
            raise
        return self

    def hosts_text(self) -> str:
        """The nodes' ``/etc/hosts``: ``localhost`` and one line per node (its name, and its namespace-safe
        spelling if different)."""
        lines = ["127.0.0.1\tlocalhost", "::1\tlocalhost ip6-localhost ip6-loopback"]
        for n in self.nodes:
            safe = n.netns.removeprefix(f"se-{self.run.run_id}-")
            names = [safe] + ([n.name] if n.name != safe and not any(c.isspace() for c in n.name) else [])
            lines.append(f"{n.ip}\t{' '.join(names)}")
        return "\n".join(lines) + "\n"

    def _write_hosts(self) -> None:
        dirs = [f"{ETC_NETNS}/{n.netns}" for n in self.nodes]
        self.run.manifest.record(files=dirs)
        text = self.hosts_text()
        try:
            for d in dirs:
                os.makedirs(d, exist_ok=True)
                with open(f"{d}/hosts", "w") as f:
                    f.write(text)
        except OSError:  # read-only /etc: programs fall back to nsenter (no names)
            for d in dirs:
                shutil.rmtree(d, ignore_errors=True)

    def _setup_inside(self, n: Node) -> None:
        """Runs on the helper thread inside ``n``'s new namespace: sysctls, TAP, links, address."""
        from pyroute2 import IPRoute

        if not self.ipv6:
            _disable_ipv6()
        n.tap_fd = open_tap(n.ifname, persist=True)
        with IPRoute() as ipr:  # bound to the thread's (= the node's) namespace
            ipr.link("set", index=socket.if_nametoindex("lo"), state="up")
            w = socket.if_nametoindex(n.ifname)
            ipr.link("set", index=w, address=n.mac, mtu=self.mtu, state="up")
            ipr.addr("add", index=w, address=n.ip, prefixlen=n.prefixlen)
            if self.static_arp:
                for o in self.nodes:
                    if o is not n:
                        ipr.neigh("add", dst=o.ip, lladdr=o.mac, ifindex=w, state="permanent")

    def _make_cgroups(self) -> None:
        limited = [
            (n, s)
            for n, s in zip(self.nodes, self.specs, strict=True)
            if s.cpu is not None or s.memory_mb is not None
        ]
        if not limited:
            return
        support = self._cgroup_support or detect_cgroups()
        self._cgroups = RunCgroups(support, self.run.manifest)
        for n, s in limited:
            n.cgroup = self._cgroups.node(n.name, cpu=s.cpu, memory_mb=s.memory_mb)

    def add_uplink(
        self,
        node: int | str,
        *,
        host_cidr: str | None = None,
        node_cidr: str | None = None,
        route_fleet: bool = False,
        routes_in_nodes: bool = False,
    ) -> Uplink:
        """Add a routed veth pair ``se<runid>u<k>`` (host) ↔ ``uplink0`` (in ``node``, normally a base
        station), addresses ``10.254.<k>.1/30`` (host) and ``.2/30`` (node) unless given. The node
        forwards IPv4. ``route_fleet`` adds a host route to the fleet subnet via the node (removed with the
        veth); ``routes_in_nodes`` gives every other node a route to the host address via this node."""
        from pyroute2 import IPRoute

        bs = self[node]
        k = len(self.uplinks)
        hif = host_ifname(self.run.run_id, k, "u")
        host_if = ipaddress.ip_interface(host_cidr or f"10.254.{k}.1/30")
        node_if = ipaddress.ip_interface(node_cidr or f"10.254.{k}.2/30")
        self.run.manifest.record(
            interfaces=[
                {"name": hif, "netns": None, "host_name": hif},
                {"name": UPLINK, "netns": bs.netns, "host_name": hif},
            ]
        )
        with IPRoute() as host:
            host.link("add", ifname=hif, kind="veth", peer={"ifname": UPLINK, "net_ns_fd": bs.netns})
            hidx = host.link_lookup(ifname=hif)[0]  # pyright: ignore[reportIndexIssue]
            host.addr("add", index=hidx, address=str(host_if.ip), prefixlen=host_if.network.prefixlen)
            host.link("set", index=hidx, state="up")
            if route_fleet:
                net = ipaddress.ip_interface(f"{bs.ip}/{bs.prefixlen}").network
                host.route("add", dst=str(net), gateway=str(node_if.ip), oif=hidx)
        with IPRoute(netns=bs.netns) as ns:
            uidx = ns.link_lookup(ifname=UPLINK)[0]  # pyright: ignore[reportIndexIssue]
            ns.addr("add", index=uidx, address=str(node_if.ip), prefixlen=node_if.network.prefixlen)
            ns.link("set", index=uidx, state="up")
        in_netns([bs.netns], lambda _n: write_sysctl("net.ipv4.ip_forward", "1"))
        if routes_in_nodes:
            for o in self.nodes:
                if o is bs:
                    continue
                with IPRoute(netns=o.netns) as ns:
                    ns.route(
                        "add",
                        dst=str(host_if.network),
                        gateway=bs.ip,
                        oif=ns.link_lookup(ifname=o.ifname)[0],  # pyright: ignore[reportIndexIssue]
                    )
        up = Uplink(bs, hif, str(host_if.ip), str(node_if.ip), host_if.network.prefixlen)
        self.uplinks.append(up)
        return up

    # -- teardown -----------------------------------------------------------------------------------------
    def down(self, timeout_s: float = 2.0) -> None:
        """Stop node processes, close TAP fds, delete uplinks and namespaces, remove cgroups."""
        if not self.is_up:
            return
        procs = [p for n in self.nodes for p in n.procs]
        idents = []
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                if p.poll() is None:
                    idents.append(ProcIdentity.of(p.pid))
        terminate(idents, timeout_s)
        for p in procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=timeout_s)
        for n in self.nodes:
            n.procs.clear()
            if n.tap_fd >= 0:
                os.close(n.tap_fd)
                n.tap_fd = -1
        if self.uplinks:
            from pyroute2 import IPRoute

            with IPRoute() as host:
                for u in self.uplinks:
                    for idx in host.link_lookup(ifname=u.host_ifname):
                        with contextlib.suppress(Exception):
                            host.link("del", index=idx)
            self.uplinks.clear()
        for n in self.nodes:
            remove_netns(n.netns)
            if self.hosts:
                shutil.rmtree(f"{ETC_NETNS}/{n.netns}", ignore_errors=True)
        cg = [d for n in self.nodes if n.cgroup for d in n.cgroup.dirs]
        if cg:
            remove_cgroup_dirs([str(d) for d in cg], timeout_s)
            if self._cgroups is not None:
                remove_cgroup_dirs([str(d) for d in self._cgroups._run_dirs.values()], timeout_s)
        self.is_up = False

    def __enter__(self) -> Fleet:
        return self.up()

    def __exit__(self, *exc: object) -> None:
        self.down()


def _disable_ipv6() -> None:
    for key in ("net.ipv6.conf.all.disable_ipv6", "net.ipv6.conf.default.disable_ipv6"):
        with contextlib.suppress(FileNotFoundError):
            write_sysctl(key, "1")
