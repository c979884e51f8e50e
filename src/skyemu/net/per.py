"""Packet error rate from SNR per 802.11 rate and frame length; rate tables; rate selection.

OFDM rates (802.11a/g/n): analytic uncoded BER (BPSK, M-QAM) and the Viterbi union bound of the K = 7
convolutional code, exactly as wmediumd's ``per.c`` (``get_error_prob_from_snr``; same form as ns-3's
``YansErrorRateModel``), ``PER = 1 - (1 - P_u)^(8 len)``. DSSS/CCK rates (802.11b and the b rates of g): ns-3
``DsssErrorRateModel`` (DBPSK/DQPSK closed forms with the 22 MHz / 1 MHz processing gain; CCK 5.5 and
11 Mbit/s by its non-GSL Matlab BER fits). Everything is vectorised over SNR arrays. Reference §4.4.

Pure NumPy + stdlib; imports nothing else from skyemu.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .radio import MODES

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def erfc(x: ArrayLike) -> FloatArray:
    """Complementary error function, vectorised (Numerical Recipes ``erfcc``, relative error < 1.2e-7)."""
    x = np.asarray(x, dtype=np.float64)
    z = np.abs(x)
    t = 1.0 / (1.0 + 0.5 * z)
    poly = (
        -z * z
        - 1.26551223
        + t
        * (
            1.00002368
            + t
            * (
                0.37409196
                + t
                * (
                    0.09678418
                    + t
                    * (
                        -0.18628806
                        + t
                        * (
                            0.27886807
                            + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))
                        )
                    )
                )
            )
        )
    )
    ans = t * np.exp(poly)
    return np.where(x >= 0, ans, 2.0 - ans)


def _lin(snr_db: ArrayLike) -> FloatArray:
    return np.power(10.0, np.asarray(snr_db, dtype=np.float64) / 10.0)


def bpsk_ber(snr_db: ArrayLike) -> FloatArray:
    """Uncoded BPSK bit error rate ``0.5 erfc(sqrt(snr))`` (wmediumd ``bpsk_ber``), SNR in dB, any shape."""
    return 0.5 * erfc(np.sqrt(_lin(snr_db)))


def qam_ber(m: int, snr_db: ArrayLike) -> FloatArray:
    """Uncoded square M-QAM bit error rate (wmediumd ``mqam_ber``; M = 4 is QPSK), SNR in dB, any shape."""
    k = math.sqrt(1.0 / ((2.0 / 3.0) * (m - 1)))
    e = erfc(k * np.sqrt(_lin(snr_db)))
    sqrtm = math.sqrt(m)
    ser = 2.0 * (1.0 - 1.0 / sqrtm) * e - (1.0 - 2.0 / sqrtm + 1.0 / m) * e * e
    return ser / math.log2(m)


def _dqpsk(x: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore"):
        val = ((math.sqrt(2.0) + 1.0) / math.sqrt(8.0 * math.pi * math.sqrt(2.0))) / np.sqrt(x)
    return val * np.exp(-(2.0 - math.sqrt(2.0)) * x)


def dsss_ber(rate_mbit_s: float, snr_db: ArrayLike) -> FloatArray:
    """802.11b bit error rate (ns-3 ``DsssErrorRateModel``, non-GSL) for 1, 2, 5.5 or 11 Mbit/s."""
    snr = _lin(snr_db)
    if rate_mbit_s == 1.0:
        ber = 0.5 * np.exp(-snr * 22.0)  # DBPSK, 1 Msym/s, 22 MHz
    elif rate_mbit_s == 2.0:
        ber = _dqpsk(snr * 22.0 / 2.0)  # DQPSK, 2 bit/symbol
    elif rate_mbit_s == 5.5:
        ber = 5.3681634344056195e-001 * np.exp(
            -np.power(
                np.maximum(snr - 3.3092430025608586e-003, 0.0) / 4.1654372361004000e-001, 1.0288981434358866
            )
        )
    elif rate_mbit_s == 11.0:
        a1, a2, a3 = 7.9056742265333456e-003, -1.8397449399176360e-001, 1.0740689468707241e000
        a4, a5, a6 = 1.0523316904502553e000, 3.0552298746496687e-001, 2.2032715128698435e000
        ber = (a1 * snr * snr + a2 * snr + a3) / (snr**3 + a4 * snr * snr + a5 * snr + a6)
    else:
        raise ValueError(f"no DSSS/CCK rate {rate_mbit_s} Mbit/s (use 1, 2, 5.5 or 11)")
    if rate_mbit_s in (5.5, 11.0):  # ns-3: perfect above SIR 10, impossible below 0.1
        ber = np.where(snr > 10.0, 0.0, np.where(snr < 0.1, 0.5, ber))
    return np.clip(ber, 0.0, 0.5)


# Convolutional code (K = 7, 133/171) free distance and first 10 weight-spectrum coefficients a_d per code
# rate, from wmediumd per.c; rate 5/6 has d_free = 4 (ns-3 YansErrorRateModel: dFree 4, adFree 14, 69, ...).
_CODES: dict[tuple[int, int], tuple[int, tuple[int, ...]]] = {
    (1, 2): (10, (11, 0, 38, 0, 193, 0, 1331, 0, 7275, 0)),
    (2, 3): (6, (1, 16, 48, 158, 642, 2435, 9174, 34701, 131533, 499312)),
    (3, 4): (5, (8, 31, 160, 892, 4512, 23297, 120976, 624304, 3229885, 16721329)),
    (5, 6): (4, (14, 69, 654, 4996, 39677, 314973, 2503576, 19875546, 157824160, 1253169928)),
}


@functools.cache
def _union_terms(code: tuple[int, int]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(coefficient, k, d - k) of every term of ``sum_d a_d P_d(rho)`` (P_d: Viterbi pairwise error)."""
    d_free, a_d = _CODES[code]
    coef, ks, ms = [], [], []
    for i, a in enumerate(a_d):
        if a == 0:
            continue
        d = d_free + i
        for k in range(d // 2 + 1, d + 1):
            coef.append(a * math.comb(d, k))
            ks.append(k)
            ms.append(d - k)
        if d % 2 == 0:
            coef.append(a * 0.5 * math.comb(d, d // 2))
            ks.append(d // 2)
            ms.append(d // 2)
    return np.array(coef), np.array(ks, dtype=np.float64), np.array(ms, dtype=np.float64)


def coded_error_prob(ber: ArrayLike, code: tuple[int, int]) -> FloatArray:
    """Union bound ``min(1, sum_d a_d P_d)`` on the decoded bit error probability for raw BER ``ber``."""
    rho = np.asarray(ber, dtype=np.float64)
    coef, ks, ms = _union_terms(code)
    with np.errstate(divide="ignore"):
        log_rho = np.log(rho)
        log_q = np.log1p(-rho)
    total = np.zeros_like(rho)
    for c, k, m in zip(coef, ks, ms, strict=True):
        total += c * np.exp(k * log_rho + m * log_q)
    return np.minimum(total, 1.0)


def per_from_bit_error(p_bit: ArrayLike, length_bytes: ArrayLike) -> FloatArray:
    """Frame error rate ``1 - (1 - p)^(8 len)`` (computed stably), broadcast over p and length."""
    p = np.clip(np.asarray(p_bit, dtype=np.float64), 0.0, 1.0)
    bits = 8.0 * np.asarray(length_bytes, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return -np.expm1(bits * np.log1p(-p))


@dataclass(frozen=True)
class Rate:
    """One 802.11 rate: Mbit/s, PHY ("dsss" or "ofdm"), constellation size M, code rate, data bits/symbol."""

    mbit_s: float
    phy: str
    m: int
    code: tuple[int, int] | None
    n_dbps: int


def _ofdm(mbit_s: float, m: int, code: tuple[int, int]) -> Rate:
    return Rate(mbit_s, "ofdm", m, code, round(mbit_s * 4))


_DSSS = (Rate(1.0, "dsss", 2, None, 0), Rate(2.0, "dsss", 4, None, 0))
_CCK = (Rate(5.5, "dsss", 16, None, 0), Rate(11.0, "dsss", 256, None, 0))
_OFDM_AG = (
    _ofdm(6, 2, (1, 2)),
    _ofdm(9, 2, (3, 4)),
    _ofdm(12, 4, (1, 2)),
    _ofdm(18, 4, (3, 4)),
    _ofdm(24, 16, (1, 2)),
    _ofdm(36, 16, (3, 4)),
    _ofdm(48, 64, (2, 3)),
    _ofdm(54, 64, (3, 4)),
)
# 802.11n HT MCS 0-7, one spatial stream, 20 MHz, 800 ns guard interval.
_HT20 = tuple(
    Rate(r, "ofdm", m, c, nd)
    for r, m, c, nd in (
        (6.5, 2, (1, 2), 26),
        (13.0, 4, (1, 2), 52),
        (19.5, 4, (3, 4), 78),
        (26.0, 16, (1, 2), 104),
        (39.0, 16, (3, 4), 156),
        (52.0, 64, (2, 3), 208),
        (58.5, 64, (3, 4), 234),
        (65.0, 64, (5, 6), 260),
    )
)

RATE_TABLES: dict[str, tuple[Rate, ...]] = {
    "b": _DSSS + _CCK,
    "g": tuple(sorted(_DSSS + _CCK + _OFDM_AG, key=lambda r: r.mbit_s)),
    "a": _OFDM_AG,
    "n": _HT20,
}
"""802.11 rate sets per mode, sorted by rate."""


def rate_table(mode: str) -> tuple[Rate, ...]:
    """Rates of an 802.11 mode ("b", "g", "a", "n"); ValueError for unknown modes."""
    if mode not in RATE_TABLES:
        raise ValueError(f"unknown 802.11 mode {mode!r}; choose one of {MODES}")
    return RATE_TABLES[mode]


def rates_mbit_s(mode: str) -> FloatArray:
    """Data rates (Mbit/s) of ``mode``, shape (R,)."""
    return np.array([r.mbit_s for r in rate_table(mode)])


def find_rate(mode: str, mbit_s: float) -> Rate:
    """The :class:`Rate` of ``mode`` with the given data rate; ValueError if the mode has no such rate."""
    for r in rate_table(mode):
        if abs(r.mbit_s - mbit_s) < 1e-9:
            return r
    raise ValueError(f"802.11{mode} has no {mbit_s} Mbit/s rate; rates: {rates_mbit_s(mode).tolist()}")


def rate_ber(rate: Rate, snr_db: ArrayLike) -> FloatArray:
    """Raw (for OFDM: decoded union-bound) bit error probability of ``rate`` at ``snr_db`` (any shape)."""
    if rate.phy == "dsss":
        return dsss_ber(rate.mbit_s, snr_db)
    raw = bpsk_ber(snr_db) if rate.m == 2 else qam_ber(rate.m, snr_db)
    assert rate.code is not None
    return coded_error_prob(raw, rate.code)


def packet_error_rate(snr_db: ArrayLike, mode: str = "g", length_bytes: ArrayLike = 1500) -> FloatArray:
    """PER of every rate of ``mode`` (analytic), shape ``broadcast(snr_db, length_bytes).shape + (R,)``.

    Monotone non-increasing in SNR and non-decreasing in frame length; exactly 1 at very low SNR and
    exactly 0 at very high SNR.
    """
    snr = np.asarray(snr_db, dtype=np.float64)
    length = np.asarray(length_bytes, dtype=np.float64)
    if np.any(length < 0):
        raise ValueError("frame length must be >= 0 bytes")
    cols = [per_from_bit_error(rate_ber(r, snr), length) for r in rate_table(mode)]
    return np.stack(np.broadcast_arrays(*cols), axis=-1)


def per_at_rate(
    snr_db: ArrayLike, rate_mbit_s: float, mode: str = "g", length_bytes: ArrayLike = 1500
) -> FloatArray:
    """Analytic PER at one data rate of ``mode``, broadcast shape of snr_db and length_bytes."""
    return per_from_bit_error(rate_ber(find_rate(mode, rate_mbit_s), snr_db), length_bytes)


def select_rate(
    per: ArrayLike, rates: ArrayLike, max_per: float = 0.9
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Best-goodput rate: argmax over the last axis of ``rate * (1 - PER)``.

    per: (..., R) PER per rate; rates: (R,) Mbit/s. Links whose best choice still has PER > max_per get
    index -1 and rate 0. Returns (index (...), rate_mbit_s (...), per_at_selected (...)); for index -1
    the PER of the lowest rate is reported.
    """
    p = np.asarray(per, dtype=np.float64)
    r = np.asarray(rates, dtype=np.float64)
    goodput = r * (1.0 - p)
    idx = np.argmax(goodput, axis=-1)
    p_sel = np.take_along_axis(p, idx[..., None], axis=-1)[..., 0]
    ok = p_sel <= max_per
    lowest = int(np.argmin(r))
    p_out = np.where(ok, p_sel, p[..., lowest])
    return np.where(ok, idx, -1), np.where(ok, r[idx], 0.0), p_out


@dataclass(frozen=True)
class PerTable:
    """PER and best-goodput rate precomputed on a fine SNR grid for one (mode, frame length).

    The hot path of :func:`skyemu.net.channel.compute_links`: a lookup is one rounding and three gathers
    per link. Grid step ``step_db`` (default 0.01 dB, nearest point); below the grid PER = 1, above PER = 0.

    Attributes: rates (R,) Mbit/s; per (S, R) PER per grid row and rate; best (S,) selected rate index
    (-1 none); best_rate (S,) its rate (0 if none); best_per (S,) PER at the selected rate (at the lowest
    rate if none).
    """

    mode: str
    length_bytes: int
    snr_min_db: float
    step_db: float
    rates: FloatArray
    per: FloatArray
    best: IntArray
    best_rate: FloatArray
    best_per: FloatArray

    def index(self, snr_db: ArrayLike) -> IntArray:
        """Grid row of each SNR (any shape), clipped to the table (NaN -> first row)."""
        pos = np.asarray(snr_db, dtype=np.float64) - self.snr_min_db
        pos *= 1.0 / self.step_db
        pos += 0.5
        np.fmax(pos, 0.0, out=pos)  # fmax / fmin also map NaN to the bound
        np.fmin(pos, len(self.best) - 1, out=pos)
        return pos.astype(np.intp)

    def lookup(self, snr_db: ArrayLike) -> tuple[IntArray, FloatArray, FloatArray]:
        """(rate index or -1, rate Mbit/s (0 if none), PER at that rate) for SNR (dB) of any shape."""
        row = self.index(snr_db)
        return self.best.take(row), self.best_rate.take(row), self.best_per.take(row)


@functools.lru_cache(maxsize=32)
def per_table(
    mode: str = "g",
    length_bytes: int = 1500,
    max_per: float = 0.9,
    snr_min_db: float = -25.0,
    snr_max_db: float = 50.0,
    step_db: float = 0.01,
) -> PerTable:
    """Cached :class:`PerTable` for ``mode`` and frame length (bytes)."""
    snr = np.arange(snr_min_db, snr_max_db + step_db / 2, step_db)
    per = packet_error_rate(snr, mode, length_bytes)
    per[0, :] = 1.0  # the grid ends are the clamped regions
    per[-1, :] = np.where(per[-1, :] < 1e-12, 0.0, per[-1, :])
    rates = rates_mbit_s(mode)
    best, best_rate, best_per = select_rate(per, rates, max_per)
    return PerTable(mode, int(length_bytes), snr_min_db, step_db, rates, per, best, best_rate, best_per)
