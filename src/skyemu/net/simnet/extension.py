"""The ``network`` run extension (simulated mode): wires :class:`SimNetwork` and the applications into a run.

Active when ``sim.options["network"]`` (``skyemu run --network``) or else the scenario's ``network.mode`` is
``sim`` or ``emu``; ``off`` (or no ``network`` section) disables it. In ``emu`` mode the same channel and
association drive :class:`skyemu.net.emu.backend.EmuBackend` (namespaces, TAPs, the userspace medium) and
the applications use its real-UDP transport.

It fills the ``network`` slot of the tick: every physics step it runs the network's due events (in emulated
mode: polls the real sockets); every ``1 / tickRate`` s it computes the shared link state once
(:class:`~skyemu.net.linkstate.LinkState`) and hands it to the simulated network and, in emulated mode, to
the medium. Contracts it implements (:mod:`skyemu.ext.contracts`): ``RadioView`` (RSSI, SNR, serving
station, coverage radii: the viewer, the learning envs), ``TrafficView`` (datagrams sent / delivered: the
learning envs; counted by the simulated network, so they stay 0 in emulated mode), ``MissionLinkProvider``
(missions over the network: logistics) and ``CoverageProvider`` (per-vehicle coverage: logistics drones).

Outputs in the run folder: ``network.parquet`` (per vehicle per tick: t, node, rssi_dbm, snr_db, serving_bs,
serving_index, rate_mbit_s, connected, distance_m, los), ``rssi/<node>_rssi.csv`` (columns
``PlayerName,RSSI,t``: the original's two columns, unpadded, integer dBm while associated, every
``rssiLogInterval`` s, plus the simulation time ``t`` in s), ``network_links.csv`` (per-link counters),
``network_messages.parquet`` (one row per message); telemetry columns ``rssi_dbm`` and ``serving_bs`` (the
station's name); summary section ``network``. Network events carry their own time as ``t``.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from skyemu.ext.base import Extension, register_extension
from skyemu.ext.errors import SetupError
from skyemu.frames import yaw_of
from skyemu.net.apps.coverage import CoverageMonitor
from skyemu.net.apps.messages import drone_info
from skyemu.net.apps.missions import NetworkMissionLink
from skyemu.net.apps.status import StatusReporter
from skyemu.net.config import Network, building_grid, link_state
from skyemu.net.simnet.network import NetParams, SimNetwork
from skyemu.sim.columns import MESSAGES, NETWORK, with_units
from skyemu.sim.durable import PartedParquet

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

FLUSH_S = 5.0  #: simulated seconds per network.parquet row group


def network_mode(sim: Simulation) -> str:
    """Effective mode: the run option, else the scenario's ``network.mode``, else ``off``."""
    opt = sim.options.get("network")
    if opt is not None:
        return str(opt)
    net = getattr(sim.scenario, "network", None)
    return net.mode if net is not None else "off"


class NetworkExtension(Extension):
    """The network of a run (``sim.extension(NetworkExtension)``).

    Viewer-facing arrays (vehicles, (N,)): :attr:`rssi_dbm`, :attr:`serving` (station index, -1 none),
    :attr:`connected`; stations: :attr:`station_names`, :attr:`station_pos` (M, 3) antenna positions,
    :attr:`coverage_radius_m` (M,). :attr:`net` is the :class:`SimNetwork` (transport for applications),
    :attr:`coverage` the :class:`CoverageMonitor` (online flags, ``on_change`` hook).
    """

    name = "network"

    def __init__(self, sim: Simulation, cfg: Network, mode: str = "sim") -> None:
        super().__init__(sim)
        self.cfg = cfg
        self.mode = mode
        model = sim.model
        n = model.n
        self.vehicle_names = model.names
        stations = list(model.base_stations)
        self.station_names = [b.name for b in stations]
        self.station_pos = np.array([b.antenna_pos() for b in stations], dtype=float).reshape(-1, 3)
        ss = sim.seed_sequence("network")
        s_net, s_shadow = ss.spawn(2)
        #: the run's one link state (radios, buildings, links, association), shared with the emulated medium
        self.links = link_state(cfg, model, np.random.default_rng(s_shadow), self._emit)
        params = NetParams(
            tick_rate_hz=cfg.tickRate,
            threshold_dbm=cfg.association.threshold,
            hysteresis_db=cfg.association.hysteresis,
            min_dwell_s=cfg.association.minDwell,
            retry_limit=cfg.mac.retryLimit,
            backoff=cfg.mac.backoff,
            backhaul_latency_s=cfg.mac.backhaulLatency,
            header_bytes=cfg.mac.headerBytes,
            queue_limit=cfg.mac.queueLimit,
            adhoc=cfg.adhoc,
            compat=cfg.compat,
            shadowing=cfg.propagation.uses_shadowing(),
            capture_db=cfg.mac.captureThreshold,
        )
        self.net = SimNetwork(
            self.vehicle_names, self.station_names, self.station_pos, self.links.vradio, self.links.sradio,
            self.links.cfg, self.links.grid, params, s_net, emit=self._emit, links=self.links,
        )  # fmt: skip
        # The channel, association and outputs always come from the link state; in emulated mode the
        # applications' datagrams travel as real UDP packets through the namespaces and the userspace medium.
        self.emu = None
        transport: Any = self.net
        if mode == "emu":
            from skyemu.net.emu.backend import EmuBackend

            self.emu = EmuBackend(sim, cfg, [*self.vehicle_names, *self.station_names], link_state=self.links)
            transport = self.emu.transport
        self.coverage = CoverageMonitor(n)
        centre = None
        if stations:
            centre = n + (self.station_names.index(cfg.centre) if cfg.centre else 0)
        self.centre = centre
        self._last_status: dict[int, dict[str, Any]] = {}
        self.status = StatusReporter(transport, list(range(n)), centre, self._status, cfg.statusInterval)
        self.missions = NetworkMissionLink(
            transport, centre, list(range(model.n_drones)),
            ack_timeout=cfg.missions.ackTimeout, max_attempts=cfg.missions.maxAttempts, emit=self._emit,
            on_mission_arrived=self.status.report_now,
        )  # fmt: skip
        self.missions.on_report(self._on_report)
        self.dt_tick = 1.0 / cfg.tickRate
        self._next_tick = 0.0
        self._next_rssi = 0.0
        self.ticks = 0
        self._rows: dict[str, list] = {k: [] for k in _ROW_KEYS}
        self._rows_t0 = 0.0
        self._writer: PartedParquet | None = None  # closed part files per flush (crash-safe), merged at close
        self._rssi_files: dict[int, Any] = {}
        self.run_dir: Path | None = Path(sim.run_dir) if sim.run_dir is not None else None
        self.pcap = None
        if self.run_dir is not None and mode == "sim" and sim.options.get("pcap", True):
            from skyemu.net.pcap import SimPcap

            self.pcap = SimPcap(self.run_dir / "network.pcap", self.net)  # every frame heard, radiotap
            self.net.tap = self.pcap.frame
        sim.fill("network", self._step)
        # the first tick now, before behaviours start and send: a vehicle in range at t = 0 is associated
        # when its first message leaves
        self._tick(sim.t)
        self._next_tick = sim.t + self.dt_tick

    # ------------------------------------------------------------------------------------ wiring
    def _emit(self, kind: str, **fields: Any) -> None:
        at = fields.pop("at", None)  # the network's own event time becomes the event's one time key ``t``
        self.sim.emit(kind, t=at, **fields)

    def _on_report(self, drone_index: int, status: dict[str, Any]) -> None:
        """A drone reported an event: remember its mission id / status for the periodic reports and send
        one of those at once."""
        self._last_status[drone_index] = dict(status)
        self.status.report_now(drone_index)

    def _status(self, i: int) -> dict[str, Any]:
        """The periodic ``DroneInfo`` report of vehicle i (:func:`~skyemu.net.apps.messages.drone_info`),
        at the position of the last network tick."""
        st = self.sim.state
        pos = self.net.veh_pos[i] if self.ticks else st.all_pos_w()[i]
        last = self._last_status.get(i, {})
        drone = i < self.sim.model.n_drones
        return drone_info(
            self.vehicle_names[i],
            self.net.now(),
            pos,
            float(yaw_of(st.all_quat_w()[i])),
            float(st.soc[i]) * 100 if drone else None,
            st.task_names[st.task[i]],
            last.get("missionId"),
            last.get("missionStatus"),
        )

    # ------------------------------------------------------------------------------------ contracts
    def mission_link(self) -> NetworkMissionLink:
        """The missions-over-the-network link (:class:`~skyemu.ext.contracts.MissionLinkProvider`)."""
        return self.missions

    def coverage_monitor(self) -> CoverageMonitor:
        """Per-vehicle coverage flags (:class:`~skyemu.ext.contracts.CoverageProvider`)."""
        return self.coverage

    # ------------------------------------------------------------------------------------ viewer API
    @property
    def rssi_dbm(self) -> np.ndarray:
        """(N,) RSSI to the serving station (best station when not connected), dBm."""
        return self.net.rssi_dbm

    @property
    def serving(self) -> np.ndarray:
        """(N,) serving station index, -1 none."""
        return self.net.serving

    @property
    def snr_db(self) -> np.ndarray:
        """(N,) SNR to the serving station (best station when not connected), dB."""
        return self.net.snr_db

    @property
    def connected(self) -> np.ndarray:
        """(N,) associated to a station."""
        return self.net.connected

    @property
    def sent(self) -> np.ndarray:
        """(N + B,) unicast datagrams sent, by sender (:class:`~skyemu.ext.contracts.TrafficView`)."""
        return self.net.sent

    @property
    def delivered(self) -> np.ndarray:
        """(N + B,) unicast datagrams delivered end to end, by sender."""
        return self.net.delivered

    @property
    def coverage_radius_m(self) -> np.ndarray:
        """(M,) coverage radius per station (m), Mininet-WiFi's definition."""
        return self.net.coverage_radius_m

    # ------------------------------------------------------------------------------------ run
    def start(self) -> None:
        pass  # the first tick ran in __init__

    def _step(self) -> None:
        t = self.sim.t
        if t >= self._next_tick - 1e-9:
            self._tick(t)
            self._next_tick += self.dt_tick
        elif self.net.next_event_time() <= t:
            self.net.advance(t)
        if self.emu is not None:
            self.emu.poll()

    def _tick(self, t: float) -> None:
        net = self.net
        net.update(t, self.sim.state.all_pos_w())  # the link state, once per tick
        if self.emu is not None:
            self.emu.update_links()  # the same link state -> the medium's table
        self.coverage.update(net.connected, t)
        net.advance(t)
        self.ticks += 1
        if self.run_dir is None or net.n_vehicles == 0:
            return
        n = net.n_vehicles
        r = self._rows
        r["t"].append(np.full(n, t))
        r["node"].append(np.arange(n))
        r["rssi_dbm"].append(net.rssi_dbm.copy())
        r["snr_db"].append(net.snr_db.copy())
        r["serving_index"].append(net.serving.copy())
        r["rate_mbit_s"].append(net.rate_mbit_s.copy())
        r["connected"].append(net.connected.copy())
        r["distance_m"].append(net.distance_m.copy())
        r["los"].append(net.los.copy())
        if t - self._rows_t0 >= FLUSH_S:
            self._flush()
        if t >= self._next_rssi - 1e-9:
            self._next_rssi += self.cfg.rssiLogInterval
            self._log_rssi()

    def _log_rssi(self) -> None:
        assert self.run_dir is not None
        net = self.net
        for i in np.flatnonzero(net.connected):
            f = self._rssi_files.get(int(i))
            if f is None:
                d = self.run_dir / "rssi"
                d.mkdir(exist_ok=True)
                f = self._rssi_files[int(i)] = open(  # noqa: SIM115  (kept open for the run)
                    d / f"{self.vehicle_names[i]}_rssi.csv", "w", encoding="utf-8"
                )
                f.write("PlayerName,RSSI,t\n")
            f.write(f"{self.vehicle_names[i]},{round(float(net.rssi_dbm[i]))},{net.now():.3f}\n")

    def _flush(self) -> None:
        r = self._rows
        if not r["t"] or self.run_dir is None:
            return
        cols = {k: np.concatenate(v) for k, v in r.items()}
        names = np.array(self.vehicle_names, dtype=object)
        st_names = np.array([*self.station_names, ""], dtype=object)
        table = with_units(pa.table(
            {
                "t": cols["t"],
                "node": pa.array(names[cols["node"]], type=pa.string()),
                "rssi_dbm": cols["rssi_dbm"],
                "snr_db": cols["snr_db"],
                "serving_bs": pa.array(st_names[cols["serving_index"]], type=pa.string()),
                "serving_index": cols["serving_index"].astype(np.int32),
                "rate_mbit_s": cols["rate_mbit_s"],
                "connected": cols["connected"],
                "distance_m": cols["distance_m"],
                "los": cols["los"],
            }
        ), NETWORK)  # fmt: skip
        if self._writer is None:
            self._writer = PartedParquet(self.run_dir / "network.parquet")
        self._writer.write(table)
        self._rows = {k: [] for k in _ROW_KEYS}
        self._rows_t0 = float(cols["t"][-1])
        for f in self._rssi_files.values():
            f.flush()
        if self.pcap is not None:
            self.pcap.flush()

    def telemetry_columns(self) -> dict[str, np.ndarray]:
        names = np.array([*self.station_names, ""], dtype=object)  # index -1 (none) -> ""
        return {"rssi_dbm": self.net.rssi_dbm.copy(), "serving_bs": names[self.net.serving]}

    def summary(self) -> dict[str, Any]:
        if self.emu is not None:  # messages went through the medium: its counters are the truth
            out = {"channel": self.net.stats(), **self.emu.summary()}
        else:
            out = self.net.stats()
        out["mode"] = self.mode
        out["ticks"] = self.ticks
        out["status_reports"] = {"sent": self.status.sent, "received": self.status.received_count}
        out["missions"] = self.missions.summary()
        return out

    def close(self) -> None:
        try:
            self._close_outputs()
        finally:
            if self.emu is not None:
                self.emu.close()

    def _close_outputs(self) -> None:
        self.net.advance(self.sim.t)
        if self.run_dir is None:
            return
        self._flush()
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        for f in self._rssi_files.values():
            f.close()
        self._rssi_files.clear()
        if self.pcap is not None:
            self.pcap.close()
        records = self.emu.transport if self.emu is not None and self.emu.transport is not None else self.net
        links = records.link_rows()  # emulated: from the applications' own send / receive records
        with open(self.run_dir / "network_links.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(list(links))
            w.writerows(zip(*links.values(), strict=True))
        log = records.message_log()
        types = {"src": pa.string(), "dst": pa.string(), "lost_reason": pa.string(), "broadcast": pa.bool_(),
                 "distance_m": pa.float64(), "recv_t": pa.float64(), "sent_t": pa.float64()}  # fmt: skip
        pq.write_table(
            with_units(pa.table({k: pa.array(v, type=types.get(k)) for k, v in log.items()}), MESSAGES),
            self.run_dir / "network_messages.parquet",
        )  # fmt: skip


__all__ = ["NetworkExtension", "building_grid", "network_mode"]

_ROW_KEYS = (
    "t",
    "node",
    "rssi_dbm",
    "snr_db",
    "serving_index",
    "rate_mbit_s",
    "connected",
    "distance_m",
    "los",
)


@register_extension
def _factory(sim: Simulation) -> Extension | None:
    mode = network_mode(sim)
    if mode == "off":
        return None
    if mode not in ("sim", "emu"):
        raise SetupError(f"unknown network mode {mode!r}; use off, sim or emu")
    cfg = getattr(sim.scenario, "network", None) or Network()
    return NetworkExtension(sim, cfg, mode)
