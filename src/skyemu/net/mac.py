"""802.11 MAC timing: frame airtime, ACK, DCF backoff, retries; expected and sampled delivery of frames.

Timing constants from IEEE 802.11-2016 (DSSS clause 16, OFDM clause 17, ERP clause 18, HT clause 19):

| mode | slot | SIFS | signal extension | CWmin / CWmax | preamble + header |
|------|------|------|------------------|---------------|-------------------|
| b    | 20 us| 10 us| 0                | 31 / 1023     | 192 us (long) / 96 us (short) DSSS |
| g    | 9 us | 10 us| 6 us (OFDM rates)| 15 / 1023     | 20 us OFDM (DSSS rates: as b)     |
| a    | 9 us | 16 us| 0                | 15 / 1023     | 20 us                              |
| n    | 9 us | 10 us at 2.4 GHz (+6 us ext), 16 us at 5 GHz | | 15 / 1023 | 36 us HT-mixed, 1 stream |

``DIFS = SIFS + 2 slot``. OFDM data: ``4 us * ceil((16 + 8 len + 6) / N_DBPS)`` (SERVICE + PSDU + tail bits).
Unlike wmediumd (reference §4.5, §9) the backoff ``U{0..CW} * slot`` precedes *every* attempt, the
contention window doubles after each failure, an ACK follows every success and an ACK timeout every
failure. ``retry_limit`` = maximum number of transmission attempts (``dot11ShortRetryLimit`` = 7), in both
network modes (the scenario's ``mac.retryLimit``).

This module is the only source of 802.11 timing and of the exchange draw: the simulated network
(:mod:`skyemu.net.simnet.network`) and the emulated medium (:mod:`skyemu.net.emu.mac`) both call
:func:`attempt_times_s`, :func:`contention` and :func:`draw_exchange` / :func:`draw_broadcast`.

Pure NumPy + stdlib; imports nothing else from skyemu (only its sibling :mod:`.per`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .per import rate_table

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

US = 1e-6
ACK_BYTES = 14
DEFAULT_RETRY_LIMIT = 7
_DSSS_RATES = (1.0, 2.0, 5.5, 11.0)


@dataclass(frozen=True)
class PhyTiming:
    """Interframe timing of one PHY (seconds) and the contention window bounds (slots)."""

    slot_s: float
    sifs_s: float
    signal_ext_s: float
    cw_min: int
    cw_max: int

    @property
    def difs_s(self) -> float:
        """DIFS = SIFS + 2 slots (s)."""
        return self.sifs_s + 2.0 * self.slot_s


def phy_timing(mode: str = "g", freq_hz: float | None = None) -> PhyTiming:
    """Timing of an 802.11 mode; ``freq_hz`` selects 2.4 vs 5 GHz for mode "n" (default 2.4 GHz)."""
    rate_table(mode)  # validates the mode
    if mode == "b":
        return PhyTiming(20 * US, 10 * US, 0.0, 31, 1023)
    if mode == "g":
        return PhyTiming(9 * US, 10 * US, 6 * US, 15, 1023)
    if mode == "a" or (mode == "n" and freq_hz is not None and freq_hz > 3e9):
        return PhyTiming(9 * US, 16 * US, 0.0, 15, 1023)
    return PhyTiming(9 * US, 10 * US, 6 * US, 15, 1023)  # n at 2.4 GHz


def _is_dsss(rate: FloatArray, mode: str) -> BoolArray:
    return np.isin(rate, _DSSS_RATES) & (mode in ("b", "g"))


def _n_dbps(rate: FloatArray, mode: str) -> FloatArray:
    table = {r.mbit_s: r.n_dbps for r in rate_table(mode) if r.phy == "ofdm"}
    out = np.zeros(rate.shape)
    for mbit, nd in table.items():
        out = np.where(np.isclose(rate, mbit), nd, out)
    return out


def _check_rates(rate: FloatArray, mode: str) -> None:
    valid = np.array([r.mbit_s for r in rate_table(mode)])
    bad = ~np.isclose(rate.reshape(-1, 1), valid.reshape(1, -1)).any(axis=1)
    if np.any(bad):
        raise ValueError(
            f"rate(s) {np.unique(rate.reshape(-1)[bad]).tolist()} not in 802.11{mode}: {valid.tolist()}"
        )


def preamble_s(rate_mbit_s: ArrayLike, mode: str = "g", short_preamble: bool = False) -> FloatArray:
    """PHY preamble + header duration (s) of frames sent at the given rates."""
    rate = np.asarray(rate_mbit_s, dtype=np.float64)
    ofdm = 36 * US if mode == "n" else 20 * US
    dsss = np.where(short_preamble & (rate > 1.0), 96 * US, 192 * US)
    return np.where(_is_dsss(rate, mode), dsss, ofdm)


def frame_airtime_s(
    length_bytes: ArrayLike,
    rate_mbit_s: ArrayLike,
    mode: str = "g",
    *,
    freq_hz: float | None = None,
    short_preamble: bool = False,
) -> FloatArray:
    """Air time (s) of PSDUs of ``length_bytes`` (MAC header + body + FCS) at ``rate_mbit_s``, broadcast.

    802.11g 1500 B at 54 Mbit/s: 20 + 4 * ceil(12022 / 216) + 6 = 250 us; 802.11a: 244 us;
    802.11b 1500 B at 1 Mbit/s: 192 + 12000 = 12192 us.
    """
    length = np.asarray(length_bytes, dtype=np.float64)
    rate = np.asarray(rate_mbit_s, dtype=np.float64)
    if np.any(length < 0):
        raise ValueError("frame length must be >= 0 bytes")
    _check_rates(rate, mode)
    timing = phy_timing(mode, freq_hz)
    dsss = _is_dsss(rate, mode)
    with np.errstate(divide="ignore", invalid="ignore"):
        dsss_t = np.ceil(8.0 * length / rate) * US
        n_dbps = _n_dbps(rate, mode)
        ofdm_t = (
            4 * US * np.ceil((16.0 + 8.0 * length + 6.0) / np.where(n_dbps > 0, n_dbps, 1.0))
            + timing.signal_ext_s
        )
    return preamble_s(rate, mode, short_preamble) + np.where(dsss, dsss_t, ofdm_t)


def ack_rate_mbit_s(rate_mbit_s: ArrayLike, mode: str = "g") -> FloatArray:
    """Control-response rate: the highest basic rate <= the data rate, of the same PHY family (Mbit/s)."""
    rate = np.asarray(rate_mbit_s, dtype=np.float64)
    dsss = _is_dsss(rate, mode)
    out_dsss = np.where(rate >= 2.0, 2.0, 1.0)
    out_ofdm = np.where(rate >= 24.0, 24.0, np.where(rate >= 12.0, 12.0, 6.0))
    return np.where(dsss, out_dsss, out_ofdm)


def ack_airtime_s(rate_mbit_s: ArrayLike, mode: str = "g", *, freq_hz: float | None = None) -> FloatArray:
    """Air time (s) of the 14-byte ACK answering a frame sent at ``rate_mbit_s``.

    HT (mode "n") data is acknowledged by a legacy OFDM ACK (plus the 2.4 GHz signal extension).
    """
    ack_rate = ack_rate_mbit_s(rate_mbit_s, mode)
    if mode == "n":
        return frame_airtime_s(ACK_BYTES, ack_rate, "a") + phy_timing(mode, freq_hz).signal_ext_s
    return frame_airtime_s(ACK_BYTES, ack_rate, mode, freq_hz=freq_hz)


def exchange_airtime_s(
    length_bytes: ArrayLike, rate_mbit_s: ArrayLike, mode: str = "g", *, freq_hz: float | None = None
) -> FloatArray:
    """One successful unicast exchange without backoff: ``DIFS + DATA + SIFS + ACK`` (s)."""
    timing = phy_timing(mode, freq_hz)
    data = frame_airtime_s(length_bytes, rate_mbit_s, mode, freq_hz=freq_hz)
    return timing.difs_s + data + timing.sifs_s + ack_airtime_s(rate_mbit_s, mode, freq_hz=freq_hz)


def contention_windows(retry_limit: int, mode: str = "g", freq_hz: float | None = None) -> IntArray:
    """CW (slots) before each attempt k = 0..retry_limit-1: ``min((CWmin + 1) 2^k - 1, CWmax)``."""
    timing = phy_timing(mode, freq_hz)
    k = np.arange(retry_limit)
    return np.minimum((timing.cw_min + 1) * 2**k - 1, timing.cw_max).astype(np.int64)


def _attempt_costs(length, rate, mode, freq_hz, broadcast):
    """(success, failure) time of one attempt without backoff (s), broadcast over length and rate."""
    timing = phy_timing(mode, freq_hz)
    data = frame_airtime_s(length, rate, mode, freq_hz=freq_hz)
    if broadcast:
        base = timing.difs_s + data
        return base, base
    ack = ack_airtime_s(rate, mode, freq_hz=freq_hz)
    # ACKTimeout = SIFS + slot + PHY-RX-START delay (taken as the ACK's preamble + header)
    ack_timeout = (
        timing.sifs_s + timing.slot_s + preamble_s(ack_rate_mbit_s(rate, mode), "a" if mode == "n" else mode)
    )
    return timing.difs_s + data + timing.sifs_s + ack, timing.difs_s + data + ack_timeout


@dataclass(frozen=True)
class DeliveryStats:
    """Expected outcome of sending frames (arrays, one entry per frame / link).

    p_delivered: probability of delivery within the retry limit; mean_attempts; mean_delay_s: expected
    time from the first access attempt until success or drop; mean_delay_delivered_s: expected time given
    delivery (nan where p_delivered = 0).
    """

    p_delivered: FloatArray
    mean_attempts: FloatArray
    mean_delay_s: FloatArray
    mean_delay_delivered_s: FloatArray


def _check_limit(retry_limit: int) -> None:
    if retry_limit < 1:
        raise ValueError(f"retry_limit must be >= 1 attempt, got {retry_limit}")


def expected_delivery(
    per: ArrayLike,
    length_bytes: ArrayLike = 1500,
    rate_mbit_s: ArrayLike = 54.0,
    mode: str = "g",
    *,
    retry_limit: int = DEFAULT_RETRY_LIMIT,
    broadcast: bool = False,
    freq_hz: float | None = None,
) -> DeliveryStats:
    """Closed-form expectation of DCF delivery with mean backoff ``CW_k / 2`` slots, vectorised over frames.

    per: PER per attempt (any shape), independent attempts. Broadcast frames get one attempt, no ACK.
    """
    _check_limit(retry_limit)
    p = np.clip(np.asarray(per, dtype=np.float64), 0.0, 1.0)
    limit = 1 if broadcast else retry_limit
    timing = phy_timing(mode, freq_hz)
    ok_t, fail_t = _attempt_costs(length_bytes, rate_mbit_s, mode, freq_hz, broadcast)
    ok_t, fail_t, p = np.broadcast_arrays(ok_t, fail_t, p)
    backoff = contention_windows(limit, mode, freq_hz) / 2.0 * timing.slot_s
    reach = np.ones(p.shape)  # probability that attempt k happens
    spent = np.zeros(p.shape)  # time spent on failed attempts before attempt k
    attempts = np.zeros(p.shape)
    delay = np.zeros(p.shape)
    delay_ok = np.zeros(p.shape)
    for k in range(limit):
        success_time = spent + backoff[k] + ok_t
        attempts += reach
        delay_ok += reach * (1.0 - p) * success_time
        delay += reach * (1.0 - p) * success_time
        spent = spent + backoff[k] + fail_t
        reach = reach * p
    delay += reach * spent  # dropped after the last attempt
    p_ok = 1.0 - p**limit
    with np.errstate(invalid="ignore", divide="ignore"):
        delay_given = np.where(p_ok > 0, delay_ok / p_ok, np.nan)
    return DeliveryStats(p_ok, attempts, delay, delay_given)


def simulate_delivery(
    per: ArrayLike,
    rng: np.random.Generator,
    length_bytes: ArrayLike = 1500,
    rate_mbit_s: ArrayLike = 54.0,
    mode: str = "g",
    *,
    retry_limit: int = DEFAULT_RETRY_LIMIT,
    broadcast: bool = False,
    backoff: str = "random",
    freq_hz: float | None = None,
) -> tuple[BoolArray, FloatArray, IntArray]:
    """Draw the fate of K frames: (delivered (K,) bool, total_delay_s (K,), attempts (K,) int).

    per: (K,) PER per attempt. Each attempt succeeds with probability 1 - PER (one uniform draw from
    ``rng`` per attempt); before attempt k the station backs off ``U{0..CW_k}`` slots (``backoff="random"``,
    drawn from ``rng``) or ``CW_k / 2`` slots (``backoff="mean"``). The delay runs from the first channel
    access until the ACK of the successful attempt, or until the last failed attempt's ACK timeout.
    Reproducible for a given generator state.
    """
    _check_limit(retry_limit)
    if backoff not in ("random", "mean"):
        raise ValueError(f"backoff must be 'random' or 'mean', got {backoff!r}")
    p = np.clip(np.asarray(per, dtype=np.float64).reshape(-1), 0.0, 1.0)
    k = len(p)
    limit = 1 if broadcast else retry_limit
    timing = phy_timing(mode, freq_hz)
    ok_t, fail_t = _attempt_costs(length_bytes, rate_mbit_s, mode, freq_hz, broadcast)
    ok_t = np.broadcast_to(np.asarray(ok_t, dtype=np.float64), (k,))
    fail_t = np.broadcast_to(np.asarray(fail_t, dtype=np.float64), (k,))
    success = rng.random((k, limit)) >= p[:, None]
    cw = contention_windows(limit, mode, freq_hz)
    if backoff == "random":
        slots = rng.integers(0, cw + 1, size=(k, limit))
    else:
        slots = np.broadcast_to(cw / 2.0, (k, limit))
    bo = slots * timing.slot_s
    delivered = success.any(axis=1)
    first = np.where(delivered, np.argmax(success, axis=1), limit - 1)
    failed_before = np.cumsum(bo + fail_t[:, None], axis=1) - (bo + fail_t[:, None])  # failures before k
    rows = np.arange(k)
    last = bo[rows, first] + np.where(delivered, ok_t, fail_t)
    delay = failed_before[rows, first] + last
    return np.asarray(delivered, dtype=np.bool_), delay, (first + 1).astype(np.int64)


# ---- the exchange draw, one frame at a time (the hot path of both network modes) ----------------------
class UniformStream:
    """U(0, 1) draws from a generator, fetched in blocks (a fast scalar ``uniform()`` callable)."""

    def __init__(self, rng: np.random.Generator, block: int = 4096) -> None:
        self.rng = rng
        self.block = block
        self._u: list[float] = []
        self._i = 0

    def __call__(self) -> float:
        if self._i >= len(self._u):
            self._u = self.rng.random(self.block).tolist()
            self._i = 0
        u = self._u[self._i]
        self._i += 1
        return u


@functools.lru_cache(maxsize=8192)
def attempt_times_s(
    mode: str, length_bytes: int, rate_mbit_s: float, broadcast: bool, freq_hz: float | None = None
) -> tuple[float, float]:
    """(success, failure) time of one attempt without backoff, s: ``DIFS + DATA + SIFS + ACK`` and
    ``DIFS + DATA + ACK timeout`` (broadcast: ``DIFS + DATA`` both)."""
    ok, fail = _attempt_costs(length_bytes, np.float64(rate_mbit_s), mode, freq_hz, broadcast)
    return float(ok), float(fail)


@functools.lru_cache(maxsize=256)
def contention(mode: str, retry_limit: int, freq_hz: float | None = None) -> tuple[tuple[int, ...], float]:
    """(CW per attempt (slots), slot time s) for ``retry_limit`` attempts (:func:`contention_windows`)."""
    _check_limit(retry_limit)
    return tuple(int(c) for c in contention_windows(retry_limit, mode, freq_hz)), phy_timing(
        mode, freq_hz
    ).slot_s


def backoff_s(cw: int, slot_s: float, uniform: Callable[[], float], backoff: str = "random") -> float:
    """One backoff before an attempt (s): ``U{0..cw}`` slots (``"random"``), ``cw / 2`` (``"mean"``) or 0
    (``"none"``)."""
    if backoff == "random":
        return int(uniform() * (cw + 1)) * slot_s
    if backoff == "mean":
        return cw * slot_s / 2.0
    if backoff == "none":
        return 0.0
    raise ValueError(f"backoff must be 'random', 'mean' or 'none', got {backoff!r}")


def draw_exchange(
    per: float,
    ok_s: float,
    fail_s: float,
    cw: tuple[int, ...],
    slot_s: float,
    uniform: Callable[[], float],
    backoff: str = "random",
    attempt_starts: list[float] | None = None,
) -> tuple[bool, float, int]:
    """Draw one unicast frame's DCF exchange: before attempt k a backoff (window ``cw[k]``), then success with
    probability ``1 - per`` (one ``uniform()`` draw; none when ``per`` is 0 or 1). Returns ``(delivered,
    delay s from the first channel access to the ACK or the last ACK timeout, attempts)``; at most
    ``len(cw)`` attempts. ``attempt_starts`` (if given) receives each attempt's start (s after the first
    channel access, after its backoff: where its DIFS begins)."""
    spent = 0.0
    for k, w in enumerate(cw):
        bo = backoff_s(w, slot_s, uniform, backoff)
        if attempt_starts is not None:
            attempt_starts.append(spent + bo)
        if per <= 0.0 or (per < 1.0 and uniform() >= per):
            return True, spent + bo + ok_s, k + 1
        spent += bo + fail_s
    return False, spent, len(cw)


def draw_broadcast(
    ok_s: float, cw: int, slot_s: float, uniform: Callable[[], float], backoff: str = "random"
) -> float:
    """Channel time (s) of one broadcast: a backoff (window ``cw``) and ``DIFS + DATA``; no ACK, no retry."""
    return backoff_s(cw, slot_s, uniform, backoff) + ok_s
