"""``EmuBackend``: everything one emulated run needs, behind four calls (the network extension's hook).

Integration (one place, in the network extension, when the mode is ``emu``)::

    from skyemu.net.emu.backend import EmuBackend

    emu = EmuBackend(sim, cfg)                  # cfg: the scenario's Network section; SetupError if not root
    apps_transport = emu.transport              # a Transport: run the status / mission apps on it
    emu.update_links(sim.state.all_pos_w())     # every network tick: channel -> medium link table
    emu.poll()                                  # every physics step: receive datagrams, run timers
    emu.close()                                 # in Extension.close(): removes everything (idempotent)

(or ``emu.install_stages()`` fills the run's ``network`` tick slot with both).
``push(per, rate_mbit_s, reachable, cca)`` takes an explicit ``(K, K)`` table instead of positions;
``push_state()`` republishes the link state.
``link_state=`` is the run's shared :class:`~skyemu.net.linkstate.LinkState` (radios, building grid, links,
association: the same one the simulated network uses, computed once per network tick by the network
extension); without it the backend makes and updates its own from the scenario. ``gateway=`` gives the
serving base station of a vehicle (default: the link state's association).

What the constructor does, in order (on any failure it removes what it made and raises):

1. root on Linux, ``/dev/net/tun`` and pyroute2, else :class:`~skyemu.ext.errors.SetupError` (nothing made);
2. :meth:`Run.create` in the run folder (``manifest.json``; index entry in ``/run/skyemu``); node name →
   IP / MAC / namespace recorded in the manifest under ``nodes``;
3. a namespace with a ``wlan0`` TAP per vehicle and base station (``se-<runid>-<name>``), cgroup limits
   from ``emulation.groups``, optional uplink from the centre station (``emulation.uplink``);
4. the link table from the channel at the current positions, then the medium in a forked process
   (``medium.pcap`` in the run folder with ``emulation.pcap``);
5. the :class:`~skyemu.net.emu.udp.UdpTransport`;
6. ``emulation.apps`` started in their nodes (output in ``apps/<node>-<k>.log``, recorded in the manifest);
7. real-time pacing: ``sim.pacer`` is set if the run was not paced.

The link table: node order = ``names`` (vehicles, then base stations). Entry ``[src, dst]``: the channel's
PER and best-goodput rate of ``src → dst`` for a 1500-byte frame, ``reachable`` = a rate exists (and, with
``adhoc`` off, not vehicle ↔ vehicle), ``cca`` = received power at ``dst`` ≥ its CCA threshold. Base
station ↔ base station unicast is the wired backhaul: PER 0, 1000 Mbit/s, delay ``mac.backhaulLatency``.
"""

from __future__ import annotations

import atexit
import contextlib
import csv
import ipaddress
import os
import shutil
import subprocess
import sys
import tempfile
import weakref
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from skyemu.net.access import channel_domains
from skyemu.net.emu.links import LinkTable
from skyemu.net.emu.mac import MacTiming
from skyemu.net.emu.manifest import Run
from skyemu.net.emu.medium import Medium, MediumConfig, MediumHandle
from skyemu.net.emu.nodes import Fleet, NodeSpec
from skyemu.net.emu.udp import UdpTransport

if TYPE_CHECKING:
    from skyemu.net.config import Network
    from skyemu.net.linkstate import LinkState
    from skyemu.sim.simulation import Simulation

NOT_ROOT = (
    "emulated network mode needs root on Linux (network namespaces and TAP devices): run as root, "
    "or use --network sim"
)
BACKHAUL_RATE_MBIT_S = 1000.0


def preflight() -> None:
    """Raise :class:`SetupError` if this process cannot build an emulated network (nothing is created)."""
    from skyemu.ext.errors import SetupError

    if not sys.platform.startswith("linux") or os.geteuid() != 0:
        raise SetupError(NOT_ROOT)
    if not os.path.exists("/proc/self/ns/net"):
        raise SetupError(
            "this kernel has no network namespaces; the emulated mode needs them (use --network sim)"
        )
    if not os.path.exists("/dev/net/tun"):
        raise SetupError("no /dev/net/tun (TUN/TAP): load the tun module or use --network sim")
    try:
        import pyroute2  # noqa: F401
    except ImportError:
        raise SetupError(
            "the emulated mode needs pyroute2: pip install pyroute2 (or use --network sim)"
        ) from None


class EmuBackend:
    """The emulated network of one run (see module docstring).

    Args:
        sim: the simulation (its model, state, seed, run folder, clock).
        cfg: the scenario's ``network`` section (default: all defaults).
        names: node names (default: the vehicles in state order, then the base stations).
        is_base_station: ``is_base_station(i)`` (default: ``i >= number of vehicles``); base stations must
            come after vehicles.
        gateway: ``gateway(i) -> node index of i's serving station | None`` (default: the link state's).
        link_state: the run's shared :class:`~skyemu.net.linkstate.LinkState` (default: an own one).
        medium_mode: ``"process"`` (default) or ``"thread"``.
        index_dir: where live runs are indexed (default ``$SKYEMU_RUN_INDEX``, else ``/run/skyemu``).
    """

    def __init__(
        self,
        sim: Simulation,
        cfg: Network | None = None,
        names: Sequence[str] | None = None,
        is_base_station: Callable[[int], bool] | None = None,
        gateway: Callable[[int], int | None] | None = None,
        *,
        link_state: LinkState | None = None,
        medium_mode: str = "process",
        index_dir: Path | None = None,
    ) -> None:
        from skyemu.net.config import Network
        from skyemu.net.emu import policy

        cfg = cfg or getattr(sim.scenario, "network", None) or Network()
        policy.check_apps(cfg.emulation.apps, sim.options)  # SetupError before anything is created
        preflight()
        self.sim = sim
        self.cfg = cfg
        model = sim.model
        self.n_vehicles = nv = len(model.names)
        self.stations = list(model.base_stations)
        self.names = list(names) if names is not None else [*model.names, *(b.name for b in self.stations)]
        k = len(self.names)
        if k != nv + len(self.stations):
            raise ValueError(f"names must cover {nv} vehicles and {len(self.stations)} stations, got {k}")
        is_bs = is_base_station or (lambda i: i >= nv)
        self.is_bs = np.array([bool(is_bs(i)) for i in range(k)])
        if self.is_bs[:nv].any() or not self.is_bs[nv:].all():
            raise ValueError("base stations must come after vehicles in names")
        policy.check_names(self.names)
        self.closed = False
        self.run: Run | None = None
        self.fleet: Fleet | None = None
        self.medium: MediumHandle | None = None
        self.transport: UdpTransport | None = None
        self.assoc: Any = None  #: :class:`~skyemu.net.emu.infra.AssociationSync` (carrier, routes)
        self._iw_next = 0.0
        self.apps: list[dict[str, Any]] = []
        self._app_logs: list[Any] = []
        self._tmp_dir: str | None = None
        self._external_gateway = gateway
        self.ticks = 0
        self._t_last: float | None = None
        self._setup_channel(link_state)
        try:
            self._build(medium_mode, index_dir)
        except BaseException:
            self.close()
            raise
        atexit.register(_close_ref, weakref.ref(self))

    # ------------------------------------------------------------------------------------ set-up
    def _setup_channel(self, link_state: LinkState | None) -> None:
        """The link state: the run's shared one (the network extension updates it every tick), else an own one
        from the scenario (updated by :meth:`update_links`)."""
        from skyemu.net.config import link_state as make_link_state

        cfg = self.cfg
        mac, radio = cfg.mac, cfg.baseStationRadio  # one shared channel: the stations' 802.11 mode and band
        self.timing = MacTiming.for_mode(
            radio.mode, radio.freq_hz(), retry_limit=mac.retryLimit, backoff=mac.backoff
        )
        self._owns_links = link_state is None
        self.state = link_state if link_state is not None else make_link_state(cfg, self.sim.model)
        self.radio = self.state.radio_all
        self.station_pos = self.state.station_pos
        self.centre = (
            self.n_vehicles + [b.name for b in self.stations].index(cfg.centre)
            if cfg.centre
            else (self.n_vehicles if self.stations else None)
        )

    @property
    def serving(self) -> np.ndarray:
        """(N,) serving station index of each vehicle (-1 none), from the link state."""
        return self.state.serving

    def _specs(self) -> list[NodeSpec]:
        limits = self.cfg.emulation.groups
        model = self.sim.model
        specs = []
        for i, name in enumerate(self.names):
            key = model.player(i).group if i < self.n_vehicles else name
            lim = limits.get(name) or limits.get(key)
            specs.append(
                NodeSpec(
                    name,
                    base_station=bool(self.is_bs[i]),
                    cpu=lim.cpu if lim else None,
                    memory_mb=lim.memoryMb if lim else None,
                )
            )
        return specs

    def _build(self, medium_mode: str, index_dir: Path | None) -> None:
        from skyemu.ext.errors import SetupError
        from skyemu.net.emu import policy

        emu = self.cfg.emulation
        if self.sim.run_dir is not None:
            self.run_dir = Path(self.sim.run_dir)
        else:
            self._tmp_dir = tempfile.mkdtemp(prefix="skyemu-emu-")
            self.run_dir = Path(self._tmp_dir)
        self.run = Run.create(self.run_dir, index_dir=index_dir)
        self.fleet = Fleet(self.run, self._specs(), subnet=emu.subnet)
        try:
            self.fleet.up()
        except (OSError, RuntimeError) as e:
            if any(s.cpu is not None or s.memory_mb is not None for s in self.fleet.specs):
                raise SetupError(f"cannot create the emulated nodes with cgroup limits ({e}); "
                                 "remove network.emulation.groups or enable cgroup v2") from e  # fmt: skip
            raise
        if emu.uplink and self.centre is not None:
            self.fleet.add_uplink(self.centre, route_fleet=True, routes_in_nodes=True)
        from skyemu.net.emu.infra import AssociationSync

        self.assoc = AssociationSync(self.fleet, self.n_vehicles, adhoc=self.cfg.adhoc)  # carrier, routes
        net = ipaddress.ip_network(emu.subnet)
        m = self.run.manifest
        with m._lock:
            m.data["nodes"] = {
                n.name: {"index": n.index, "ip": n.ip, "mac": n.mac, "netns": n.netns,
                         "base_station": n.base_station}
                for n in self.fleet.nodes
            }  # fmt: skip
            m.flush()
        self.links = LinkTable(
            len(self.names), per=1.0, rate_mbit_s=self.timing.lowest_rate_mbit_s, reachable=False, cca=False
        )
        self.update_links(self.sim.state.all_pos_w())
        seed = self.sim.seed_sequence("medium")
        k = len(self.names)
        mcfg = MediumConfig(
            timing=self.timing,
            queue_limit=self.cfg.mac.queueLimit,
            seed=int(seed.generate_state(1)[0]),
            capture=self._capture_spec(),
            # the simulated network's rule (skyemu.net.access): same capture threshold, each receiver's
            # noise floor, nodes on different carriers never interfere
            capture_db=self.cfg.mac.captureThreshold,
            noise_dbm=[float(x) for x in np.broadcast_to(self.radio.noise_dbm, (k,))],
            domains=[int(x) for x in channel_domains(np.broadcast_to(self.radio.freq_hz, (k,)))],
            ips=[nd.ip for nd in self.fleet.nodes],
        )
        self.medium = Medium(self.fleet.tap_fds, self.fleet.macs, self.links, mcfg).start(medium_mode, m)
        self.transport = UdpTransport(
            self.names,
            self.n_vehicles,
            [n.ip for n in self.fleet.nodes],
            [n.netns for n in self.fleet.nodes],
            str(net.broadcast_address),
            lambda: self.sim.t,
            self._external_gateway or self._gateway,
            adhoc=self.cfg.adhoc,
        )
        for k, app in enumerate(emu.apps):  # allowed by policy.check_apps; unprivileged unless asked
            self.start_app(app.node, list(app.cmd), label=str(k), user=app.user or policy.DEFAULT_APP_USER)
        self.sim.ensure_paced()

    def _capture_spec(self) -> Any:
        """``medium.pcap`` settings from ``emulation.pcap`` (None: no capture)."""
        from skyemu.net.emu.capture import CaptureSpec

        mode = self.cfg.emulation.pcap
        if not mode:
            return None
        radio = self.cfg.baseStationRadio
        return CaptureSpec(
            str(self.run_dir / "medium.pcap"),
            attempts=mode == "attempts",
            freq_mhz=round(radio.freq_hz() / 1e6),
            mode=radio.mode,
            noise_dbm=[float(x) for x in np.broadcast_to(self.radio.noise_dbm, (len(self.names),))],
            stations=[bool(x) for x in self.is_bs],
            names=list(self.names),
        )

    # ------------------------------------------------------------------------------------ link table
    def _gateway(self, i: int) -> int | None:
        if i >= self.n_vehicles:
            return None
        s = int(self.serving[i])
        return None if s < 0 else self.n_vehicles + s

    def update_links(self, veh_pos: np.ndarray | None = None) -> None:
        """Network tick: the link state at the current positions (updated here only when this backend owns
        it; the shared one is updated once per tick by the network extension) → the medium's link table.
        Raises :class:`~skyemu.ext.errors.SetupError` if the medium stopped (the run fails, exit 2)."""
        if self.medium is not None:
            self._check_medium()
        t = float(self.sim.t)
        if self._owns_links:
            pos = self.sim.state.all_pos_w() if veh_pos is None else veh_pos
            self.state.update(t, pos)
        lt = self.push_state()
        nv = self.n_vehicles
        if self.assoc is not None:
            gw = self._external_gateway or self._gateway
            self.assoc.update([gw(i) for i in range(nv)], t)
            if t >= self._iw_next:  # the `skyemu net iw` view, about once per simulated second
                self._iw_next = t + 1.0
                self._write_iw(lt, t)
        self.ticks += 1

    def push_state(self) -> Any:
        """Convert the link state's all-pairs channel (``[rx, tx]`` over every node) into the medium's
        ``[src, dst]`` table: PER and rate of a 1500-byte frame, reachable = a rate exists, cca = the
        receiver's CCA threshold is reached. Returns the ``[rx, tx]`` table (``rssi_dbm``,
        ``rate_mbit_s``)."""
        from types import SimpleNamespace

        from skyemu.net.linkstate import TABLE_FRAME_BYTES
        from skyemu.net.per import per_table

        rssi, snr, _ = self.state.all_pairs()
        idx, rate, per = per_table(self.state.mode, TABLE_FRAME_BYTES).lookup(snr)
        rate = np.where(idx >= 0, rate, 0.0)
        cca = self.radio.cca_dbm[None, :] <= rssi.T
        self.push(np.clip(per.T, 0.0, 1.0), rate.T, rate.T > 0, cca, rssi_dbm=rssi.T)
        return SimpleNamespace(rssi_dbm=rssi, rate_mbit_s=rate)

    def _write_iw(self, lt: Any, t: float) -> None:
        from skyemu.net.emu.iw import iw_path, snapshot
        from skyemu.net.emu.manifest import write_json_atomic

        assert self.fleet is not None and self.run is not None
        nodes = self.fleet.nodes
        doc = snapshot(
            self.names, [n.mac for n in nodes], [n.ip for n in nodes], self.n_vehicles, self.assoc.serving,
            self.assoc.since, lt.rssi_dbm, lt.rate_mbit_s, self.counters(), t,
            round(self.cfg.baseStationRadio.freq_hz() / 1e6), f"skyemu-{self.run.run_id}",
        )  # fmt: skip
        with contextlib.suppress(OSError):
            write_json_atomic(iw_path(self.run_dir), doc)

    def push(
        self,
        per: np.ndarray,
        rate_mbit_s: np.ndarray,
        reachable: np.ndarray,
        cca: np.ndarray,
        delay_s: np.ndarray | float | None = None,
        rssi_dbm: np.ndarray | None = None,
    ) -> None:
        """Publish a ``(K, K)`` ``[src, dst]`` table to the medium (station ↔ station set to the wired
        backhaul, vehicle ↔ vehicle unreachable without ``adhoc``, the diagonal cleared)."""
        k = len(self.names)
        per = np.array(per, dtype=float).reshape(k, k)
        rate = np.array(rate_mbit_s, dtype=float).reshape(k, k)
        reach = np.array(reachable, dtype=bool).reshape(k, k)
        cca = np.array(cca, dtype=bool).reshape(k, k)
        delay = (
            np.zeros((k, k))
            if delay_s is None
            else np.broadcast_to(np.asarray(delay_s, float), (k, k)).copy()
        )
        bs = self.is_bs
        wired = bs[:, None] & bs[None, :]
        per[wired], rate[wired], reach[wired] = 0.0, BACKHAUL_RATE_MBIT_S, True
        delay[wired] = self.cfg.mac.backhaulLatency
        if not self.cfg.adhoc:
            veh = ~bs
            reach[veh[:, None] & veh[None, :]] = False
        np.fill_diagonal(reach, False)
        np.fill_diagonal(cca, False)
        rate[rate <= 0] = self.timing.lowest_rate_mbit_s  # unreachable links still take airtime
        extra = {} if rssi_dbm is None else {"rssi_dbm": np.asarray(rssi_dbm, float).reshape(k, k)}
        self.links.update(per=per, rate_mbit_s=rate, delay_s=delay, reachable=reach, cca=cca, wired=wired,
                          **extra)  # fmt: skip

    def _check_medium(self) -> None:
        from skyemu.ext.errors import SetupError
        from skyemu.net.emu.medium import MediumError

        assert self.medium is not None
        try:
            self.medium.check()
        except MediumError as e:
            self.sim.emit("emu_medium_died", message=str(e))
            raise SetupError(str(e)) from None

    # ------------------------------------------------------------------------------------ running
    def poll(self) -> int:
        """Receive datagrams and run due timers (call every physics step)."""
        return 0 if self.transport is None else self.transport.poll()

    def install_stages(self) -> None:
        """Fill the run's ``network`` tick slot (a run without the network extension, e.g. a test driving
        the backend alone): the link table at ``network.tickRate``, :meth:`poll` every physics step."""
        sim = self.sim
        every = sim.every(self.cfg.tickRate)
        steps = [0]

        def network() -> None:
            if steps[0] % every == 0:
                self.update_links(sim.state.all_pos_w())
            steps[0] += 1
            self.poll()

        sim.fill("network", network)

    def start_app(
        self, node: str | int, cmd: list[str], label: str | None = None, user: str | int | None = None
    ) -> subprocess.Popen[Any]:
        """Start ``cmd`` in ``node`` (output in ``apps/<node>-<label>.log``), recorded in the manifest; as
        ``user`` (name or uid) if given, else as this process's user."""
        assert self.fleet is not None
        nd = self.fleet[node]
        logs = self.run_dir / "apps"
        logs.mkdir(exist_ok=True)
        log = open(logs / f"{nd.name}-{label or len(self.apps)}.log", "wb")  # noqa: SIM115
        self._app_logs.append(log)
        try:
            p = self.fleet.exec(
                nd.name, cmd, user=user, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
            )
        except (OSError, LookupError) as e:
            from skyemu.ext.errors import SetupError

            raise SetupError(f"cannot start app {cmd!r} in {nd.name}: {e}") from e
        self.apps.append({"node": nd.name, "cmd": cmd, "pid": p.pid, "proc": p, "t_start": float(self.sim.t),
                          "user": "(caller)" if user is None else str(user)})  # fmt: skip
        self.sim.emit("emu_app_start", node=nd.name, cmd=cmd, pid=p.pid)
        return p

    def counters(self) -> dict[str, np.ndarray]:
        """The medium's per-link counters ``(K, K)`` (tx, rx, lost, dropped_queue, bytes, attempts,
        collided)."""
        return {} if self.medium is None else self.medium.counters.snapshot()

    def summary(self) -> dict[str, Any]:
        """The ``network`` section of ``summary.json`` in emulated mode."""
        out: dict[str, Any] = {"mode": "emu", "run_id": self.run.run_id if self.run else None}
        if self.fleet is not None:
            out["nodes"] = {n.name: n.ip for n in self.fleet.nodes}
        c = self.counters()
        if c:
            out["medium"] = {k: int(v.sum()) for k, v in c.items()}
        if self.transport is not None:
            out["transport"] = self.transport.stats()
            out.update(self.transport.message_stats())  # PDR and latency figures, as in the simulated mode
        out["link_ticks"] = self.ticks
        out["apps"] = [{k: v for k, v in a.items() if k != "proc"} for a in self.apps]
        if self.sim.pacer is not None:
            out["realtime"] = self.sim.pacer.stats()
        return out

    # ------------------------------------------------------------------------------------ teardown
    def close(self) -> None:
        """Stop apps, medium, sockets; remove namespaces, TAPs, cgroups, the index entry (idempotent)."""
        if self.closed:
            return
        self.closed = True
        errors: list[BaseException] = []
        for a in self.apps:
            p = a["proc"]
            a["returncode"] = p.poll()
        steps = [
            lambda: self.medium.stop() if self.medium is not None else None,
            self._write_counters,
            lambda: self.transport.close() if self.transport is not None else None,
            lambda: self.fleet.down() if self.fleet is not None and self.fleet.is_up else None,
            lambda: self.run.close() if self.run is not None else None,
        ]
        for step in steps:
            try:
                step()
            except Exception as e:  # keep removing the rest
                errors.append(e)
        for f in self._app_logs:
            with contextlib.suppress(OSError):
                f.close()
        if self._tmp_dir is not None:
            shutil.rmtree(self._tmp_dir, ignore_errors=True)
        if errors:
            raise errors[0]

    def _write_counters(self) -> None:
        if self.medium is None or self._tmp_dir is not None:
            return
        c = self.counters()
        if not c:
            return
        names = self.names
        src, dst = np.nonzero(c["tx"] + c["rx"])
        with open(self.run_dir / "emu_links.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            keys = ["tx", "rx", "lost", "dropped_queue", "bytes", "attempts", "collided"]
            w.writerow(["src", "dst", *keys])
            for s, d in zip(src, dst, strict=True):
                w.writerow([names[s], names[d], *(int(c[k][s, d]) for k in keys)])


def _close_ref(ref: weakref.ref[EmuBackend]) -> None:
    b = ref()
    if b is not None:
        with contextlib.suppress(Exception):
            b.close()


__all__ = ["NOT_ROOT", "EmuBackend", "preflight"]
