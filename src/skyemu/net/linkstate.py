"""LinkState: the per-tick radio state of a run, shared by the simulated network and the emulated medium.

One object holds the radios (vehicles, then base stations), the building grid, the propagation model and its
shadowing field, the association (with its events ``attach``, ``handover``, ``coverage_lost``,
``coverage_regained``) and the per-vehicle arrays. :meth:`LinkState.update` computes the vehicle ↔ station
link table once per network tick (one batched :func:`~skyemu.net.channel.compute_links`); the simulated
network reads it for every air hop (:meth:`LinkState.air`), the emulated backend turns it into the medium's
``(K, K)`` table (:meth:`LinkState.all_pairs`), so both modes see the same channel.

Ad hoc (vehicle ↔ vehicle) links are computed on demand without a per-pair shadowing draw: the shadowed
model falls back to its median (log-distance with the same parameters).

Pure NumPy + the channel library; no import of sim, viewer or cli.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from skyemu.net.channel import (
    Associator,
    BuildingGrid,
    LinkTable,
    PropagationConfig,
    Radio,
    ShadowingField,
    compute_links,
    coverage_radius_m,
    mininet_range_m,
    mininet_rssi_dbm,
)
from skyemu.net.per import per_table

Emit = Callable[..., None]
TABLE_FRAME_BYTES = 1500  #: frame length of the per-tick rate / PER columns


@dataclass(frozen=True)
class LinkParams:
    """Association and channel options (the scenario's ``network.association``, ``compat``, shadowing)."""

    threshold_dbm: float = -90.0
    hysteresis_db: float = 3.0
    min_dwell_s: float = 1.0
    compat: str | None = None
    shadowing: bool = False


def _sub(radio: Radio, idx: np.ndarray) -> Radio:
    return Radio(
        n=len(idx),
        tx_power_dbm=radio.tx_power_dbm[idx],
        gain_dbi=radio.gain_dbi[idx],
        height_offset_m=radio.height_offset_m[idx],
        freq_hz=radio.freq_hz[idx],
        noise_dbm=radio.noise_dbm[idx],
        cca_dbm=radio.cca_dbm[idx],
        mode=radio.mode,
    )


def _cat(a: Radio, b: Radio) -> Radio:
    return Radio(
        n=len(a) + len(b),
        tx_power_dbm=np.concatenate([a.tx_power_dbm, b.tx_power_dbm]),
        gain_dbi=np.concatenate([a.gain_dbi, b.gain_dbi]),
        height_offset_m=np.concatenate([a.height_offset_m, b.height_offset_m]),
        freq_hz=np.concatenate([a.freq_hz, b.freq_hz]),
        noise_dbm=np.concatenate([a.noise_dbm, b.noise_dbm]),
        cca_dbm=np.concatenate([a.cca_dbm, b.cca_dbm]),
        mode=a.mode,
    )


class LinkState:
    """Radio state of N vehicles and M base stations (see the module docstring).

    Args:
        vehicle_names (N), station_names (M), station_pos (M, 3) m (antenna base: the mast top).
        vehicle_radio (N nodes), station_radio (M nodes): channel-library radios.
        config: propagation; grid: building grid for line of sight (None: open field).
        params: :class:`LinkParams`; rng: generator of the shadowing field (None: no shadowing).
        emit: ``emit(kind, **fields)`` for association events (default: kept in :attr:`events`).

    Arrays updated every tick (vehicles, (N,)): ``rssi_dbm`` (serving station, or the best one when not
    connected), ``snr_db``, ``serving`` (station index, -1 none), ``connected``, ``rate_mbit_s``,
    ``distance_m`` (to the serving / best station), ``los``; ``handovers``, ``time_out_s`` (accumulated);
    ``coverage_radius_m`` (M,) per station; ``down_snr`` (N, M), ``up_snr`` (M, N), ``pair_dist`` (N, M).
    """

    def __init__(
        self,
        vehicle_names: list[str],
        station_names: list[str],
        station_pos: np.ndarray,
        vehicle_radio: Radio,
        station_radio: Radio,
        config: PropagationConfig | None = None,
        grid: BuildingGrid | None = None,
        params: LinkParams | None = None,
        rng: np.random.Generator | None = None,
        emit: Emit | None = None,
    ) -> None:
        self.p = params or LinkParams()
        self.names = list(vehicle_names) + list(station_names)
        self.n_vehicles = n = len(vehicle_names)
        self.n_stations = m = len(station_names)
        self.n_nodes = n + m
        self.station_pos = np.asarray(station_pos, dtype=np.float64).reshape(m, 3)
        self.vradio, self.sradio = vehicle_radio, station_radio
        self.radio_all = _cat(vehicle_radio, station_radio)
        self.mode = vehicle_radio.mode
        self.cfg = config or PropagationConfig()
        self.cfg_pair = (
            replace(self.cfg, model="logDistance") if self.cfg.model == "logNormalShadowing" else self.cfg
        )
        self.grid = grid
        self.shadowing = (
            ShadowingField(self.cfg.sigma_db, self.cfg.decorrelation_m, rng)
            if rng is not None
            and (self.p.shadowing or self.cfg.model == "logNormalShadowing")
            and self.p.compat is None
            else None
        )
        self.events: list[dict[str, Any]] = []
        self._emit = emit or (lambda kind, **f: self.events.append({"event": kind, **f}))
        self.assoc = Associator(n, self.p.threshold_dbm, self.p.hysteresis_db, self.p.min_dwell_s)
        self.ever_attached = np.zeros(n, dtype=bool)
        self.rssi_dbm = np.full(n, -np.inf)
        self.snr_db = np.full(n, -np.inf)
        self.serving = np.full(n, -1, dtype=np.int64)
        self.connected = np.zeros(n, dtype=bool)
        self.rate_mbit_s = np.zeros(n)
        self.distance_m = np.full(n, np.nan)
        self.los = np.ones(n, dtype=bool)
        self.handovers = np.zeros(n, dtype=np.int64)
        self.time_out_s = np.zeros(n)
        self.veh_pos = np.zeros((n, 3))
        self.down_snr = np.full((n, m), -np.inf)  # station j -> vehicle i
        self.up_snr = np.full((m, n), -np.inf)  # vehicle i -> station j
        self.down_rssi = np.full((n, m), -np.inf)
        self.up_rssi = np.full((m, n), -np.inf)
        self.pair_dist = np.full((n, m), np.nan)
        self.coverage_radius_m = self._coverage()
        self.ticks = 0
        self._last_update: float | None = None
        self._pair_cache: dict[tuple[int, int], tuple[float, float]] = {}
        self._all_pairs: LinkTable | None = None
        #: the last tick's vehicle <- station table (positions, distance, rssi, snr, path loss, los; (N, M)
        #: each): rows of vehicles that did not move are reused (no shadowing: a link is a function of its
        #: two ends, so the reuse changes nothing)
        self._down_cache: tuple[np.ndarray, ...] | None = None
        #: :meth:`rssi_from`'s culled RSSI ``[rx, tx]`` (K, K) before the link-table overrides, valid for
        #: the columns flagged in ``_rc_ok`` at the positions ``_rc_pos`` with the floor ``_rc_floor``
        self._rc: np.ndarray | None = None
        self._rc_ok = np.zeros(n + m, dtype=bool)
        self._rc_pos: np.ndarray | None = None
        self._rc_floor: float | None = None
        self._rc_tick = -1

    # ------------------------------------------------------------------------------------ channel
    def _coverage(self) -> np.ndarray:
        out = np.full(self.n_stations, np.nan)
        rx_gain = float(self.vradio.gain_dbi[0]) if self.n_vehicles else 5.0
        rx_noise = float(self.vradio.noise_dbm[0]) if self.n_vehicles else -91.0
        for j in range(self.n_stations):
            tx, g, f = (
                float(self.sradio.tx_power_dbm[j]),
                float(self.sradio.gain_dbi[j]),
                float(self.sradio.freq_hz[j]),
            )
            try:
                if self.p.compat == "mininet-wifi":
                    out[j] = mininet_range_m(self.cfg.model, tx, g, f / 1e9, rx_noise, exp=self.cfg.exp)
                    continue
                params = dict(self.cfg.model_params())
                if self.cfg.model == "airToGround":
                    params["height_m"] = 30.0
                elif self.cfg.model == "twoRayGround":
                    params |= {"h_tx_m": self.station_pos[j, 2], "h_rx_m": 30.0}
                out[j] = coverage_radius_m(self.cfg.model, tx, g, rx_gain, rx_noise, f, **params)
            except (ValueError, TypeError):
                out[j] = math.nan
        return out

    def _links_down(self, veh_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(rssi (N, M), snr down (N, M), path loss (N, M), los (N, M)) vehicles <- stations."""
        if self.p.compat == "mininet-wifi":
            d = np.linalg.norm(veh_pos[:, None, :] - self.station_pos[None, :, :], axis=2)
            rssi = np.empty_like(d)
            for j in range(self.n_stations):
                rssi[:, j] = mininet_rssi_dbm(
                    self.cfg.model, d[:, j], float(self.sradio.tx_power_dbm[j]),
                    float(self.sradio.gain_dbi[j]),
                    self.vradio.gain_dbi, float(self.sradio.freq_hz[j]) / 1e9, exp=self.cfg.exp,  # type: ignore[arg-type]
                )  # fmt: skip
            pl = (
                (self.sradio.tx_power_dbm + self.sradio.gain_dbi)[None, :]
                + self.vradio.gain_dbi[:, None]
                - rssi
            )
            return rssi, rssi - self.vradio.noise_dbm[:, None], pl, np.ones(d.shape, dtype=bool)
        prev = self._down_cache
        moved = None
        if self.shadowing is None and prev is not None:  # a shadowing field draws anew every tick
            moved = np.flatnonzero((veh_pos != prev[0]).any(axis=1))
            if moved.size == 0:
                self.pair_dist = prev[1].copy()
                return prev[2].copy(), prev[3].copy(), prev[4].copy(), prev[5].copy()
        if moved is None or moved.size > len(veh_pos) // 2:
            lt = compute_links(
                veh_pos, self.station_pos, self.vradio, self.sradio, self.cfg, self.grid,
                shadowing=self.shadowing,
            )  # fmt: skip
            d, rssi, snr, pl, los = lt.distance_m, lt.rssi_dbm, lt.snr_db, lt.path_loss_db, lt.los
        else:  # only the vehicles that moved since the last tick: a link is a function of its two ends
            assert prev is not None
            lt = compute_links(
                veh_pos[moved], self.station_pos, _sub(self.vradio, moved), self.sradio, self.cfg, self.grid
            )
            d, rssi, snr, pl, los = (a.copy() for a in prev[1:])
            d[moved], rssi[moved], snr[moved], pl[moved], los[moved] = (
                lt.distance_m, lt.rssi_dbm, lt.snr_db, lt.path_loss_db, lt.los,
            )  # fmt: skip
        self._down_cache = (veh_pos.copy(), d, rssi, snr, pl, los)
        self.pair_dist = d.copy()
        return rssi.copy(), snr.copy(), pl.copy(), los.copy()

    def update(self, t: float, veh_pos: np.ndarray) -> None:
        """Network tick at time t (s): new link table from vehicle positions (N, 3) m, association, events."""
        self.ticks += 1
        self._all_pairs = None
        n, m = self.n_vehicles, self.n_stations
        self.veh_pos = np.asarray(veh_pos, dtype=np.float64).reshape(n, 3).copy()
        self._pair_cache.clear()
        dt = 0.0 if self._last_update is None else t - self._last_update
        self._last_update = t
        if n == 0:
            return
        if m == 0:
            self.time_out_s += dt
            return
        rssi, snr, pl, los = self._links_down(self.veh_pos)
        if self.p.compat == "mininet-wifi":
            self.pair_dist = np.linalg.norm(self.veh_pos[:, None, :] - self.station_pos[None, :, :], axis=2)
        self.down_rssi, self.down_snr = rssi, snr
        up_rssi = (
            (self.vradio.tx_power_dbm + self.vradio.gain_dbi)[None, :] + self.sradio.gain_dbi[:, None] - pl.T
        )
        self.up_rssi = up_rssi
        self.up_snr = up_rssi - self.sradio.noise_dbm[:, None]
        old = self.assoc.serving.copy()
        self.time_out_s += dt * (old < 0)
        new, changed = self.assoc.step(rssi, dt)
        rows = np.arange(n)
        best = np.argmax(rssi, axis=1)
        col = np.where(new >= 0, new, best)
        self.serving[:] = new
        self.connected[:] = new >= 0
        self.rssi_dbm[:] = rssi[rows, col]
        self.snr_db[:] = snr[rows, col]
        self.distance_m[:] = self.pair_dist[rows, col]
        self.los[:] = los[rows, col]
        _, rate, _ = per_table(self.mode, TABLE_FRAME_BYTES).lookup(self.snr_db)
        self.rate_mbit_s[:] = np.where(self.connected, rate, 0.0)
        for i in np.flatnonzero(changed):
            self._association_event(int(i), int(old[i]), int(new[i]), t)

    def _association_event(self, i: int, old: int, new: int, t: float) -> None:
        name = self.names[i]
        st = self.names
        n = self.n_vehicles
        rssi = round(float(self.rssi_dbm[i]), 2)
        if old < 0 and new >= 0:
            kind = "coverage_regained" if self.ever_attached[i] else "attach"
            self.ever_attached[i] = True
            self._emit(kind, vehicle=name, station=st[n + new], rssi_dbm=rssi, at=round(t, 6))
        elif new < 0:
            self._emit("coverage_lost", vehicle=name, station=st[n + old], rssi_dbm=rssi, at=round(t, 6))
        else:
            self.handovers[i] += 1
            self._emit(
                "handover",
                vehicle=name,
                station=st[n + new],
                previous=st[n + old],
                rssi_dbm=rssi,
                at=round(t, 6),
            )

    def air(self, tx: int, rx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(SNR dB, distance m) of air links tx -> rx (K,) at the current positions."""
        n = self.n_vehicles
        rx = np.asarray(rx, dtype=np.int64)
        snr = np.full(len(rx), -np.inf)
        dist = np.full(len(rx), np.nan)
        todo = []
        for k, r in enumerate(rx):
            r = int(r)
            if tx < n <= r:
                snr[k], dist[k] = self.up_snr[r - n, tx], self.pair_dist[tx, r - n]
            elif r < n <= tx:
                snr[k], dist[k] = self.down_snr[r, tx - n], self.pair_dist[r, tx - n]
            elif (tx, r) in self._pair_cache:
                snr[k], dist[k] = self._pair_cache[(tx, r)]
            else:
                todo.append(k)
        if todo:
            idx = rx[todo]
            pos = self._positions()
            lt = compute_links(
                pos[idx], pos[[tx]], _sub(self.radio_all, idx), _sub(self.radio_all, np.array([tx])),
                self.cfg_pair, self.grid if self.p.compat is None else None,
            )  # fmt: skip
            snr[todo], dist[todo] = lt.snr_db[:, 0], lt.distance_m[:, 0]
            for k, s, d in zip(todo, lt.snr_db[:, 0], lt.distance_m[:, 0], strict=True):
                self._pair_cache[(tx, int(rx[k]))] = (float(s), float(d))
        return snr, dist

    def _positions(self) -> np.ndarray:
        return np.concatenate([self.veh_pos, self.station_pos], axis=0)

    def _rssi_block(
        self, pos: np.ndarray, rx: np.ndarray, tx: np.ndarray, floor_dbm: float | None
    ) -> np.ndarray:
        """RSSI (R, T) dBm at the nodes ``rx`` (R,) from ``tx`` (T,) at the node positions ``pos`` (K, 3):
        the median channel, traced through the building grid where the open-field value reaches
        ``floor_dbm`` (None: every pair); no link-table override, no -inf for a node and itself."""
        grid = self.grid if self.p.compat is None else None
        cull = floor_dbm is not None and grid is not None and self.cfg_pair.model != "airToGround"
        every = rx.size == self.n_nodes
        lt = compute_links(
            pos[rx], pos[tx], self.radio_all if every else _sub(self.radio_all, rx),
            _sub(self.radio_all, tx), self.cfg_pair, None if cull else grid,
        )  # fmt: skip
        rssi = np.array(lt.rssi_dbm, dtype=np.float64)
        if cull and grid is not None and floor_dbm is not None:
            ri, ci = np.nonzero(rssi >= floor_dbm)
            if ri.size:
                ant = pos.copy()
                ant[:, 2] += self.radio_all.height_offset_m
                blocked, walls = grid.los(ant[rx[ri]], ant[tx[ci]])
                rssi[ri, ci] -= blocked * self.cfg_pair.nlos_extra_db + walls * self.cfg_pair.wall_loss_db
        return rssi

    def _cached_columns(self, pos: np.ndarray, tx: np.ndarray, floor_dbm: float) -> np.ndarray:
        """:meth:`_rssi_block` of every node from ``tx`` (T,) with the floor, through the column cache."""
        k = self.n_nodes
        if self._rc is None or self._rc_floor != floor_dbm or self._rc_pos is None:
            self._rc = np.empty((k, k))
            self._rc_ok[:] = False
            self._rc_floor = floor_dbm
        elif self._rc_tick != self.ticks:  # positions change only at a tick
            moved = np.flatnonzero((pos != self._rc_pos).any(axis=1))
            if moved.size:
                self._rc_ok[moved] = False
                ok = np.flatnonzero(self._rc_ok)
                if ok.size:
                    self._rc[np.ix_(moved, ok)] = self._rssi_block(pos, moved, ok, floor_dbm)
        self._rc_pos, self._rc_tick = pos, self.ticks
        need = np.unique(tx[~self._rc_ok[tx]])
        if need.size:
            self._rc[:, need] = self._rssi_block(pos, np.arange(k), need, floor_dbm)
            self._rc_ok[need] = True
        return self._rc[:, tx]

    def rssi_from(self, tx: np.ndarray, floor_dbm: float | None = None) -> np.ndarray:
        """RSSI (K, T) dBm ``[rx, tx]`` at every node (vehicles, then stations) from the transmitters ``tx``
        (T,) at the last tick: the same numbers as the matching columns of :meth:`all_pairs` (vehicle ↔
        station from this tick's link table, the rest the median channel), computed for those columns only;
        a node does not receive itself (-inf).

        ``floor_dbm``: only pairs whose open-field RSSI reaches it are traced through the building grid;
        the others keep the open-field value, an upper bound below the floor (the channel-access rule only
        asks whether a power reaches a CCA threshold, so ``floor_dbm`` = the lowest one is exact for it).
        With a floor the columns are cached across ticks: only the pairs with an end that moved since the
        column was computed are computed again (every pair is a function of its two ends and radios, so the
        cache changes nothing beyond the rounding of the distances' Gram form).
        """
        tx = np.asarray(tx, dtype=np.int64).reshape(-1)
        n = self.n_vehicles
        pos = self._positions()
        if floor_dbm is None:
            rssi = self._rssi_block(pos, np.arange(self.n_nodes), tx, None)
        else:
            rssi = self._cached_columns(pos, tx, float(floor_dbm))
        if n and self.n_stations and self.ticks:
            veh = tx < n
            if veh.any():  # vehicle -> stations: this tick's uplink table
                rssi[n:, np.flatnonzero(veh)] = self.up_rssi[:, tx[veh]]
            if (~veh).any():  # station -> vehicles: this tick's downlink table
                rssi[:n, np.flatnonzero(~veh)] = self.down_rssi[:, tx[~veh] - n]
        rssi[tx, np.arange(tx.size)] = -np.inf
        return rssi

    def all_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rssi_dbm, snr_db, distance_m), each (K, K) ``[rx, tx]`` over every node (vehicles, then stations)
        at the last tick: vehicle ↔ station entries are this tick's link table (the same numbers the
        simulated network uses), vehicle ↔ vehicle and station ↔ station the median channel; the diagonal is
        no link. Computed at most once per tick."""
        n = self.n_vehicles
        if self._all_pairs is None:
            pos = self._positions()
            self._all_pairs = compute_links(
                pos, None, self.radio_all, None, self.cfg_pair, self.grid if self.p.compat is None else None
            )
        lt = self._all_pairs
        rssi, snr, dist = lt.rssi_dbm.copy(), lt.snr_db.copy(), lt.distance_m.copy()
        if n and self.n_stations and self.ticks:
            rssi[:n, n:], snr[:n, n:] = self.down_rssi, self.down_snr
            rssi[n:, :n], snr[n:, :n] = self.up_rssi, self.up_snr
            dist[:n, n:], dist[n:, :n] = self.pair_dist, self.pair_dist.T
        np.fill_diagonal(rssi, -np.inf)
        np.fill_diagonal(snr, -np.inf)
        return rssi, snr, dist
