"""Wireless channel: batched link budget (RSSI, SNR, SINR, PER, rate, LoS), coverage, association, and a
Mininet-WiFi compatibility mode.

This module is the public facade of the channel library; the pieces live in :mod:`.radio` (radio
parameters, channels, noise), :mod:`.propagation` (path-loss models, shadowing), :mod:`.per` (PER and rate
selection), :mod:`.los` (building line of sight). Array conventions: node sets A (N nodes) and B (M nodes);
link matrices have shape (N, M) and entry ``[i, j]`` describes what A-node i receives when B-node j
transmits (downlink when A are vehicles and B base stations). Formulas: ``reference/channel-models.md``.

Pure NumPy + stdlib; imports nothing else from skyemu (only its own sibling modules).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .los import BuildingGrid, segment_box_crossings
from .per import (
    RATE_TABLES,
    PerTable,
    packet_error_rate,
    per_at_rate,
    per_table,
    rates_mbit_s,
    select_rate,
)
from .propagation import (
    AIR_TO_GROUND_ENVIRONMENTS,
    ITU,
    NS3_REFERENCE_LOSS_DB,
    PROPAGATION_MODELS,
    PropagationConfig,
    ShadowingField,
    airToGround,
    elevation_angle_deg,
    friis,
    logDistance,
    logNormalShadowing,
    los_probability,
    path_loss_db,
    two_ray_crossover_m,
    twoRayGround,
)
from .radio import (
    DEFAULT_CCA_DBM,
    DEFAULT_NOISE_DBM,
    SPEED_OF_LIGHT_M_S,
    Radio,
    channel_to_freq_hz,
    db_to_mw,
    mw_to_db,
    thermal_noise_dbm,
)

__all__ = [
    "AIR_TO_GROUND_ENVIRONMENTS",
    "DEFAULT_CCA_DBM",
    "DEFAULT_NOISE_DBM",
    "ITU",
    "NS3_REFERENCE_LOSS_DB",
    "PROPAGATION_MODELS",
    "RATE_TABLES",
    "Associator",
    "BuildingGrid",
    "LinkTable",
    "PerTable",
    "PropagationConfig",
    "Radio",
    "ShadowingField",
    "airToGround",
    "associate",
    "channel_to_freq_hz",
    "compute_links",
    "coverage_radius_m",
    "db_to_mw",
    "elevation_angle_deg",
    "friis",
    "logDistance",
    "logNormalShadowing",
    "los_probability",
    "mininet_range_m",
    "mininet_rssi_dbm",
    "mininet_txpower_for_range",
    "mw_to_db",
    "packet_error_rate",
    "path_loss_db",
    "per_at_rate",
    "per_table",
    "rates_mbit_s",
    "rssi_dbm",
    "segment_box_crossings",
    "select_rate",
    "sinr_db",
    "snr_db",
    "thermal_noise_dbm",
    "twoRayGround",
    "two_ray_crossover_m",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


# ---- link budget primitives ---------------------------------------------------------------------------
def rssi_dbm(
    tx_power_dbm: ArrayLike, tx_gain_dbi: ArrayLike, rx_gain_dbi: ArrayLike, path_loss: ArrayLike
) -> FloatArray:
    """Received power ``P_tx + G_tx + G_rx - PL`` (dBm), broadcast over the inputs."""
    return (
        np.asarray(tx_power_dbm, dtype=np.float64)
        + np.asarray(tx_gain_dbi, dtype=np.float64)
        + np.asarray(rx_gain_dbi, dtype=np.float64)
        - np.asarray(path_loss, dtype=np.float64)
    )


def snr_db(rssi: ArrayLike, noise_dbm: ArrayLike = DEFAULT_NOISE_DBM) -> FloatArray:
    """Signal-to-noise ratio ``RSSI - N`` (dB), broadcast."""
    return np.asarray(rssi, dtype=np.float64) - np.asarray(noise_dbm, dtype=np.float64)


def sinr_db(
    rx_power_dbm: ArrayLike, transmitting: ArrayLike, noise_dbm: ArrayLike = DEFAULT_NOISE_DBM
) -> FloatArray:
    """SINR (dB) of every (receiver, transmitter) pair given a set of simultaneous transmitters.

    rx_power_dbm: (R, T) power at receiver r from transmitter t (dBm), e.g. ``LinkTable.rssi_dbm``.
    transmitting: (T,) bool, the transmitters active at the same time. noise_dbm: scalar or (R,).
    Returns (R, T): ``S_rt / (N_r + sum_{t' active, t' != t} S_rt')`` with powers summed in mW; entries of
    inactive transmitters are the SINR they would have if they joined the active set.
    """
    p_mw = db_to_mw(rx_power_dbm)
    active = np.asarray(transmitting, dtype=bool)
    if p_mw.ndim != 2 or active.shape != (p_mw.shape[1],):
        raise ValueError(
            f"rx_power_dbm must be (R, T) and transmitting (T,), got {p_mw.shape}, {active.shape}"
        )
    total = p_mw @ active.astype(np.float64)  # (R,) power of every active transmitter
    interference = total[:, None] - p_mw * active[None, :]
    noise_mw = db_to_mw(np.asarray(noise_dbm, dtype=np.float64)).reshape(-1, 1)
    return mw_to_db(p_mw / (noise_mw + interference))


# ---- link table ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinkTable:
    """Link state between node sets A (N) and B (M); every array is (N, M), entry [i, j]: B_j -> A_i.

    distance_m: 3-D antenna distance; path_loss_db: total loss incl. buildings and shadowing; rssi_dbm;
    snr_db; los: True if the straight path is clear; walls: building walls crossed; rate_index: selected
    rate in ``RATE_TABLES[mode]`` (-1 none); rate_mbit_s (0 if none); per: PER of a ``frame_bytes`` frame at
    that rate. For all-pairs tables the diagonal is "no link" (RSSI -inf, PER 1, rate 0).
    """

    distance_m: FloatArray
    path_loss_db: FloatArray
    rssi_dbm: FloatArray
    snr_db: FloatArray
    los: BoolArray
    walls: IntArray
    rate_index: IntArray
    rate_mbit_s: FloatArray
    per: FloatArray
    frame_bytes: int


def _antennas(pos: ArrayLike, radio: Radio, name: str) -> FloatArray:
    p = np.asarray(pos, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {p.shape}")
    if len(radio) != len(p):
        raise ValueError(f"{name} has {len(p)} nodes but its Radio has {len(radio)}")
    out = p.copy()
    out[:, 2] += radio.height_offset_m
    return out


def pair_distances(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Euclidean distances (N, M) between points a (N, 3) and b (M, 3) (m); Gram form after centring."""
    pa, pb = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    centre = np.concatenate([pa, pb]).mean(axis=0) if len(pa) + len(pb) else np.zeros(3)
    pa, pb = pa - centre, pb - centre
    d2 = pa @ pb.T
    d2 *= -2.0
    d2 += np.einsum("ij,ij->i", pa, pa)[:, None]
    d2 += np.einsum("ij,ij->i", pb, pb)[None, :]
    np.maximum(d2, 0.0, out=d2)
    return np.sqrt(d2, out=d2)


def _geometry_params(config: PropagationConfig, d: FloatArray, a: FloatArray, b: FloatArray) -> dict:
    if config.model == "twoRayGround":
        return {"h_tx_m": b[None, :, 2], "h_rx_m": a[:, 2, None]}
    if config.model == "airToGround":
        return {"elevation_deg": elevation_angle_deg(d, a[:, 2, None] - b[None, :, 2])}
    return {}


def compute_links(
    pos_a: ArrayLike,
    pos_b: ArrayLike | None,
    radio_a: Radio,
    radio_b: Radio | None = None,
    config: PropagationConfig | None = None,
    grid: BuildingGrid | None = None,
    *,
    shadowing: ShadowingField | None = None,
    frame_bytes: int = 1500,
) -> LinkTable:
    """Full link table between node positions pos_a (N, 3) and pos_b (M, 3) (m), one network tick.

    pos_b=None (and radio_b=None): all pairs within A. Antennas sit ``height_offset_m`` above the positions.
    The transmitter (B side) supplies power, frequency and 802.11 mode; the receiver (A side) its gain and
    noise floor. With a ``grid``, blocked links get the model's NLoS branch (airToGround) or
    ``config.nlos_extra_db``, plus ``config.wall_loss_db`` per wall crossed. A ``shadowing`` field (required
    for ``logNormalShadowing``, optional for the others) adds its correlated per-link value.
    """
    cfg = config or PropagationConfig()
    all_pairs = pos_b is None
    rb = radio_a if radio_b is None else radio_b
    a = _antennas(pos_a, radio_a, "pos_a")
    b = a if all_pairs else _antennas(pos_b, rb, "pos_b")
    d = pair_distances(a, b)
    blocked = np.zeros(d.shape, dtype=bool)
    walls = np.zeros(d.shape, dtype=np.int64)
    if grid is not None:
        blocked, walls = grid.los_matrix(a, None if all_pairs else b)
    params = {**cfg.model_params(), **_geometry_params(cfg, d, a, b)}
    if cfg.model == "airToGround" and grid is not None:
        params["los"] = ~blocked
    if cfg.model == "logNormalShadowing" and shadowing is None:
        raise ValueError("model 'logNormalShadowing' needs a ShadowingField (shadowing=...)")
    pl = path_loss_db(cfg.model, d, rb.freq_hz[None, :], **params)
    if grid is not None:
        extra = 0.0 if cfg.model == "airToGround" else cfg.nlos_extra_db
        pl = pl + blocked * extra + walls * cfg.wall_loss_db
    if shadowing is not None:
        pl = pl + shadowing.update(pos_a, None if all_pairs else pos_b)
    rssi = (rb.tx_power_dbm + rb.gain_dbi)[None, :] + radio_a.gain_dbi[:, None]
    rssi -= pl
    if all_pairs:
        np.fill_diagonal(rssi, -np.inf)
    snr = rssi - radio_a.noise_dbm[:, None]
    idx, rate, per = per_table(rb.mode, int(frame_bytes)).lookup(snr)
    return LinkTable(d, pl, rssi, snr, ~blocked, walls, idx, rate, per, int(frame_bytes))


# ---- association (handover) ---------------------------------------------------------------------------
def associate(
    rssi: ArrayLike,
    current: ArrayLike,
    threshold_dbm: float = DEFAULT_CCA_DBM,
    hysteresis_db: float = 3.0,
    *,
    time_in_state_s: ArrayLike | None = None,
    min_dwell_s: float = 0.0,
) -> IntArray:
    """New serving station per node: best RSSI above a threshold, with hysteresis and minimum dwell time.

    rssi: (N, M) dBm from each of M stations; current: (N,) serving index, -1 = none; time_in_state_s:
    (N,) seconds since each node's last change (None = dwell satisfied). Rules, per node:
    * not associated: join the best station if its RSSI >= threshold;
    * associated: stay while the serving RSSI >= threshold - hysteresis (so a node at the edge does not
      flap); if it falls below, move to the best station at or above threshold, else disconnect (-1);
    * hand over to another station only if it is at least ``hysteresis_db`` stronger than the serving one
      and the node has stayed ``min_dwell_s`` with its current choice.
    Returns (N,) int.
    """
    r = np.asarray(rssi, dtype=np.float64)
    cur = np.asarray(current, dtype=np.int64)
    if r.ndim != 2 or cur.shape != (r.shape[0],):
        raise ValueError(f"rssi must be (N, M) and current (N,), got {r.shape} and {cur.shape}")
    if r.shape[1] == 0:
        return np.full(r.shape[0], -1, dtype=np.int64)
    if np.any(cur >= r.shape[1]):
        raise ValueError("current contains station indices >= M")
    rows = np.arange(r.shape[0])
    best = np.argmax(np.nan_to_num(r, nan=-np.inf), axis=1)
    best_rssi = r[rows, best]
    serving = np.where(cur >= 0, r[rows, np.maximum(cur, 0)], -np.inf)
    dwell_ok = (
        np.ones(len(cur), dtype=bool)
        if time_in_state_s is None
        else np.asarray(time_in_state_s, dtype=np.float64) >= min_dwell_s
    )
    joinable = best_rssi >= threshold_dbm
    keep = (cur >= 0) & (serving >= threshold_dbm - hysteresis_db)
    better = keep & (best != cur) & (best_rssi >= serving + hysteresis_db) & joinable & dwell_ok
    out = np.where(keep, cur, np.where(joinable, best, -1))
    return np.where(better, best, out).astype(np.int64)


class Associator:
    """Stateful :func:`associate` for a simulation: keeps the serving index and dwell timers of N nodes."""

    def __init__(
        self,
        n: int,
        threshold_dbm: float = DEFAULT_CCA_DBM,
        hysteresis_db: float = 3.0,
        min_dwell_s: float = 1.0,
    ) -> None:
        if hysteresis_db < 0 or min_dwell_s < 0:
            raise ValueError("hysteresis_db and min_dwell_s must be >= 0")
        self.threshold_dbm = threshold_dbm
        self.hysteresis_db = hysteresis_db
        self.min_dwell_s = min_dwell_s
        self.serving = np.full(n, -1, dtype=np.int64)
        self.time_in_state_s = np.full(n, np.inf)

    def step(self, rssi: ArrayLike, dt_s: float) -> tuple[IntArray, BoolArray]:
        """Advance by dt_s with the current RSSI (N, M); returns (serving (N,), changed (N,) bool)."""
        self.time_in_state_s = self.time_in_state_s + dt_s
        new = associate(
            rssi,
            self.serving,
            self.threshold_dbm,
            self.hysteresis_db,
            time_in_state_s=self.time_in_state_s,
            min_dwell_s=self.min_dwell_s,
        )
        changed = new != self.serving
        self.time_in_state_s = np.where(changed, 0.0, self.time_in_state_s)
        self.serving = new
        return new, changed


# ---- coverage radius ----------------------------------------------------------------------------------
def coverage_radius_m(
    model: str = "logDistance",
    tx_power_dbm: float = 14.0,
    tx_gain_dbi: float = 5.0,
    rx_gain_dbi: float = 5.0,
    noise_dbm: float = DEFAULT_NOISE_DBM,
    freq_hz: float = 2.412e9,
    *,
    max_range_m: float = 1e7,
    **params: Any,
) -> float:
    """Coverage radius (m): the largest distance where ``P_tx + G_tx + G_rx - PL(d) >= noise_dbm``.

    Mininet-WiFi's definition (RSSI reaches the noise threshold), here with the actual transmitter and
    receiver gains and the exact model: closed form for logDistance / logNormalShadowing / friis,
    bisection on log d otherwise (monotone models; ITU's jump at 16 m is handled). ``params`` go to the
    model. Returns 0 if even the minimum distance is out of budget and ``inf`` beyond ``max_range_m``. For
    Mininet-WiFi's own numbers use :func:`mininet_range_m`.
    """
    budget = tx_power_dbm + tx_gain_dbi + rx_gain_dbi - noise_dbm

    def pl(d: float) -> float:
        return float(path_loss_db(model, np.asarray(d), freq_hz, **params))

    if model in ("logDistance", "logNormalShadowing"):
        d0 = float(params.get("ref_distance_m", 1.0))
        excess = budget - pl(d0)
        return d0 * 10.0 ** (excess / (10.0 * float(params.get("exp", 3.0)))) if excess >= 0 else 0.0
    if model == "friis":
        radius = 10.0 ** ((budget - pl(1.0)) / 20.0)  # PL grows 20 dB per decade above min_distance_m
        if radius >= float(params.get("min_distance_m", 0.1)):
            return radius
    return _bisect_radius(pl, budget, max_range_m)


def _bisect_radius(pl: Callable[[float], float], budget: float, max_range_m: float) -> float:
    """Largest d in [1 mm, max_range_m] with pl(d) <= budget for a non-decreasing pl (geometric bisection)."""
    lo, hi = 1e-3, max_range_m
    if pl(lo) > budget:
        return 0.0
    if pl(hi) <= budget:
        return math.inf
    while hi / lo > 1 + 1e-12:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if pl(mid) <= budget else (lo, mid)
    return lo


# ---- Mininet-WiFi compatibility (reference §3.2-3.4; int() truncation toward zero is part of it) -------
_MN_MODELS = ("friis", "logDistance", "logNormalShadowing", "ITU", "twoRayGround")


def _mn_check(model: str) -> None:
    if model not in _MN_MODELS:
        raise ValueError(f"compat 'mininet-wifi' supports models {_MN_MODELS}, not {model!r}")


def _mn_path_loss(d: FloatArray, freq_ghz: float, sl: float) -> FloatArray:
    """Mininet-WiFi ``path_loss`` (not yet truncated): ``10 log10((4 pi d)^2 sL / lambda^2)``."""
    lam = SPEED_OF_LIGHT_M_S / (freq_ghz * 1e9)
    return 10.0 * np.log10((4.0 * np.pi * d) ** 2 * sl / lam**2)


def mininet_rssi_dbm(
    model: str,
    d_m: ArrayLike,
    txpower_dbm: float = 14.0,
    tx_gain_dbi: float = 5.0,
    rx_gain_dbi: float = 5.0,
    freq_ghz: float = 2.412,
    *,
    exp: float = 3.0,
    sL: float = 1.0,
    lF: float = 0.0,
    pL: float = 0.0,
    nFloors: int = 0,
    gRandom: float = 0.0,
    ht: float = 1.0,
    hr: float = 1.0,
    band_mhz: float = 20.0,
) -> FloatArray:
    """RSSI (dBm) exactly as Mininet-WiFi's ``PropagationModel`` computes it, vectorised over d_m.

    ``gains = pt_AP + gt_AP + gr_STA`` (the access point's power and gain, the station's gain); d = 0 is
    replaced by 0.1 m; ``int()`` truncations reproduced. twoRayGround reproduces the original's defects
    (20 MHz channel width used as the carrier, cross-over distance divided by 1000, linear power subtracted
    from dB); never use it outside comparisons.
    """
    _mn_check(model)
    d = np.asarray(d_m, dtype=np.float64)
    if np.any(d < 0):
        raise ValueError("distances must be >= 0")
    d = np.where(d == 0, 0.1, d)
    gains = txpower_dbm + tx_gain_dbi + rx_gain_dbi
    if model == "friis":
        return gains - np.trunc(_mn_path_loss(d, freq_ghz, sL))
    if model in ("logDistance", "logNormalShadowing"):
        pl1 = np.trunc(_mn_path_loss(np.asarray(1.0), freq_ghz, sL))
        g_rand = gRandom if model == "logNormalShadowing" else 0.0
        return gains - (pl1 + np.trunc(10.0 * exp * np.log10(d) + g_rand))
    if model == "ITU":
        n = np.where(d > 16, 38.0, 28.0) if pL == 0 else np.full(d.shape, float(pL))
        f_mhz = freq_ghz * 1e3
        return gains - np.trunc(20.0 * math.log10(f_mhz) + n * np.log10(d) + lF * nFloors - 28.0)
    # twoRayGround, defects included
    pt, gt, gr = int(txpower_dbm), int(tx_gain_dbi), int(rx_gain_dbi)
    wrong_lambda = (SPEED_OF_LIGHT_M_S / (band_mhz * 1e6)) / 1000.0
    d_cross = 4.0 * math.pi * ht * hr / wrong_lambda
    near = txpower_dbm + tx_gain_dbi + rx_gain_dbi - np.trunc(_mn_path_loss(d, freq_ghz, sL))
    far = (pt + gt + gr) - np.trunc(pt * gt * gr * ht**2 * hr**2 / d**4)
    return np.where(d < d_cross, near, far)


def mininet_range_m(
    model: str,
    txpower_dbm: float = 14.0,
    gain_dbi: float = 5.0,
    freq_ghz: float = 2.412,
    noise_th: float = DEFAULT_NOISE_DBM,
    *,
    exp: float = 3.0,
    sL: float = 1.0,
    lF: float = 0.0,
    nFloors: int = 0,
    gRandom: float = 0.0,
    ht: float = 1.0,
    band_mhz: float = 20.0,
) -> float:
    """Coverage radius (m) as Mininet-WiFi's ``SetSignalRange``: own ``int(txpower) + 2 int(gain)``.

    Exact formulas of reference §3.3 (path loss at 1 m not truncated; ITU always with N = 28; the
    twoRayGround expression is the original's dimensionally meaningless one). Defaults: 313.92 m.
    """
    _mn_check(model)
    pt, g = int(txpower_dbm), int(gain_dbi)
    gains = pt + 2 * g
    lam = SPEED_OF_LIGHT_M_S / (freq_ghz * 1e9)
    if model == "friis":
        return 10.0 ** (
            ((-noise_th + gains + 10.0 * math.log10(lam**2)) / 10.0 - math.log10((4 * math.pi) ** 2 * sL)) / 2
        )
    if model in ("logDistance", "logNormalShadowing"):
        pl1 = float(_mn_path_loss(np.asarray(1.0), freq_ghz, sL))
        if model == "logNormalShadowing":
            pl1 -= gRandom
        return 10.0 ** ((-noise_th - pl1 + gains) / (10.0 * exp))
    if model == "ITU":
        return 10.0 ** ((-noise_th + gains - 20.0 * math.log10(freq_ghz * 1e3) - lF * nFloors + 28.0) / 28.0)
    wrong_lambda = (SPEED_OF_LIGHT_M_S / (band_mhz * 1e6)) / 1000.0
    d_cross = 4.0 * math.pi * ht * ht / wrong_lambda
    return (pt * g * g * ht**2 * ht**2 / ((pt + g) - noise_th) / sL) * d_cross


def mininet_txpower_for_range(
    model: str,
    range_m: float,
    gain_dbi: float = 5.0,
    freq_ghz: float = 2.412,
    noise_th: float = DEFAULT_NOISE_DBM,
    *,
    exp: float = 3.0,
    sL: float = 1.0,
    lF: float = 0.0,
    nFloors: int = 0,
    gRandom: float = 0.0,
) -> float:
    """Transmit power (dBm) Mininet-WiFi's ``GetPowerGivenRange`` assigns to a node created with ``range``.

    logDistance: ``ceil(10 exp log10(d) + PL(1) + noise_th - 2 gain)``; results below 1 become 1 (a range
    that needs less than 1 dBm "cannot be satisfied"). Example: 350 m, exp 3, 2 dBi -> 22 dBm.
    """
    _mn_check(model)
    if model == "twoRayGround":
        raise ValueError(
            "Mininet-WiFi's twoRayGround power-from-range depends on a measured RSSI; not supported"
        )
    if range_m <= 0:
        raise ValueError("range_m must be > 0")
    lam = SPEED_OF_LIGHT_M_S / (freq_ghz * 1e9)
    pl1 = float(_mn_path_loss(np.asarray(1.0), freq_ghz, sL))
    if model == "logDistance":
        tx = math.ceil(10.0 * exp * math.log10(range_m) + pl1 + noise_th - 2 * gain_dbi)
    elif model == "logNormalShadowing":
        tx = 10.0 * exp * math.log10(range_m) + noise_th + (pl1 - gRandom) - 2 * gain_dbi
    elif model == "friis":
        tx = (
            10.0 * math.log10((4 * math.pi) ** 2 * sL * range_m**2)
            + noise_th
            - 10.0 * math.log10(lam**2)
            - 2 * gain_dbi
        )
    else:  # ITU
        tx = (
            28.0 * math.log10(range_m)
            + noise_th
            + 20.0 * math.log10(freq_ghz * 1e3)
            + lF * nFloors
            - 28.0
            - 2 * gain_dbi
        )
    return float(max(1, tx if tx >= 0 else 1))
