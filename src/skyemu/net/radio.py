"""Radio parameters of a set of nodes, 802.11 channel numbers, noise and dB helpers.

Pure NumPy + stdlib; imports nothing else from skyemu.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

SPEED_OF_LIGHT_M_S = 299_792_458.0
"""c in m/s (exact, SI). Mininet-WiFi and wmediumd use the same value."""

MODES = ("b", "g", "a", "n")
"""Supported 802.11 modes (rate sets): b DSSS/CCK, g ERP (DSSS + OFDM), a OFDM 5 GHz, n HT MCS 0-7."""

DEFAULT_NOISE_DBM = -91.0
"""Noise floor used by Mininet-WiFi (`noise_th`) and wmediumd (`NOISE_LEVEL`)."""

DEFAULT_CCA_DBM = -90.0
"""Clear-channel-assessment threshold of Mininet-WiFi / wmediumd (`CCA_THRESHOLD`)."""

FloatArray = NDArray[np.float64]


def db_to_mw(dbm: ArrayLike) -> FloatArray:
    """Convert power in dBm (any shape) to milliwatts (same shape)."""
    return np.power(10.0, np.asarray(dbm, dtype=np.float64) / 10.0)


def mw_to_db(mw: ArrayLike) -> FloatArray:
    """Convert power in milliwatts (any shape) to dBm; 0 mW gives -inf."""
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(np.asarray(mw, dtype=np.float64))


def thermal_noise_dbm(bandwidth_hz: float = 20e6, noise_figure_db: float = 7.0) -> float:
    """Thermal noise power N = -174 dBm/Hz + 10 log10(B) + NF (dBm).

    20 MHz and NF 7 dB (the ns-3 default) give -94.0 dBm; NF 4 dB (EMANE) gives -97.0 dBm.
    """
    if bandwidth_hz <= 0:
        raise ValueError(f"bandwidth_hz must be > 0, got {bandwidth_hz}")
    return -174.0 + 10.0 * np.log10(bandwidth_hz) + noise_figure_db


def channel_to_freq_hz(channel: ArrayLike, band: str | None = None) -> FloatArray:
    """Centre frequency (Hz) of 802.11 channel numbers (any shape).

    band: ``"2.4"`` (channels 1-14: 2407 + 5n MHz, channel 14 = 2484 MHz), ``"5"`` (channels 32-177:
    5000 + 5n MHz) or None to infer (channels <= 14 are 2.4 GHz). Channel 1 -> 2.412 GHz, 36 -> 5.180 GHz.
    Raises ValueError for channels that do not exist in the band.
    """
    ch = np.asarray(channel)
    if not np.issubdtype(ch.dtype, np.integer):
        if not np.all(np.equal(np.mod(ch, 1), 0)):
            raise ValueError(f"802.11 channel numbers must be integers, got {channel!r}")
        ch = ch.astype(np.int64)
    if band is None:
        is24 = ch <= 14
    elif band in ("2.4", "2.4GHz", "2g"):
        is24 = np.ones(ch.shape, dtype=bool)
    elif band in ("5", "5GHz", "5g"):
        is24 = np.zeros(ch.shape, dtype=bool)
    else:
        raise ValueError(f"unknown band {band!r}; use '2.4' or '5'")
    bad24 = is24 & ((ch < 1) | (ch > 14))
    bad5 = ~is24 & ((ch < 32) | (ch > 177))
    if np.any(bad24 | bad5):
        raise ValueError(f"invalid 802.11 channel(s) {ch[bad24 | bad5].tolist()} for band {band or 'auto'}")
    mhz = np.where(is24, np.where(ch == 14, 2484.0, 2407.0 + 5.0 * ch), 5000.0 + 5.0 * ch)
    return mhz * 1e6


def wavelength_m(freq_hz: ArrayLike) -> FloatArray:
    """Wavelength lambda = c / f (m) for carrier frequencies in Hz (any shape)."""
    f = np.asarray(freq_hz, dtype=np.float64)
    if np.any(f <= 0):
        raise ValueError("frequency must be > 0 Hz")
    return SPEED_OF_LIGHT_M_S / f


def _as_node_array(value: ArrayLike, n: int, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"Radio.{name} must be a scalar or have shape ({n},), got {arr.shape}")
    return arr.copy()


@dataclass(frozen=True, eq=False)
class Radio:
    """Radio parameters of a set of N nodes, stored as arrays of shape (N,).

    Scalars are broadcast to all nodes. ``n`` defaults to the length of the first array argument (1 if all
    are scalars). The 802.11 ``mode`` (rate set) is shared by the node set.

    Attributes:
        tx_power_dbm: transmit power (dBm), default 14 (Mininet-WiFi).
        gain_dbi: antenna gain (dBi), used for both transmit and receive, default 5 (Mininet-WiFi).
        height_offset_m: antenna height above the node position (m), default 0.
        freq_hz: carrier frequency (Hz), default 2.412 GHz (channel 1).
        noise_dbm: receiver noise floor (dBm), default -91 (Mininet-WiFi / wmediumd).
        cca_dbm: clear-channel-assessment threshold (dBm), default -90.
        mode: 802.11 mode, one of ``"b"``, ``"g"``, ``"a"``, ``"n"``; default ``"g"``.
    """

    tx_power_dbm: FloatArray = 14.0  # type: ignore[assignment]  # any ArrayLike; (n,) after init
    gain_dbi: FloatArray = 5.0  # type: ignore[assignment]  # any ArrayLike; (n,) after init
    height_offset_m: FloatArray = 0.0  # type: ignore[assignment]  # any ArrayLike; (n,) after init
    freq_hz: FloatArray = 2.412e9  # type: ignore[assignment]  # any ArrayLike; (n,) after init
    noise_dbm: FloatArray = DEFAULT_NOISE_DBM  # type: ignore[assignment]  # any ArrayLike; (n,) after init
    cca_dbm: FloatArray = DEFAULT_CCA_DBM  # type: ignore[assignment]  # any ArrayLike; (n,) after init
    mode: str = "g"
    n: int | None = field(default=None)

    def __post_init__(self) -> None:
        names = ("tx_power_dbm", "gain_dbi", "height_offset_m", "freq_hz", "noise_dbm", "cca_dbm")
        n = self.n
        if n is None:
            sizes = [np.size(getattr(self, k)) for k in names if np.ndim(getattr(self, k)) > 0]
            n = sizes[0] if sizes else 1
        if n < 0:
            raise ValueError(f"Radio.n must be >= 0, got {n}")
        object.__setattr__(self, "n", int(n))
        for k in names:
            object.__setattr__(self, k, _as_node_array(getattr(self, k), n, k))
        if self.mode not in MODES:
            raise ValueError(f"unknown 802.11 mode {self.mode!r}; choose one of {MODES}")
        if np.any(self.freq_hz <= 0):
            raise ValueError("Radio.freq_hz must be > 0")

    @classmethod
    def from_channel(cls, n: int, channel: int = 1, band: str | None = None, **kwargs: object) -> Radio:
        """Radio set of ``n`` nodes on 802.11 ``channel`` (see :func:`channel_to_freq_hz`)."""
        freq = float(channel_to_freq_hz(channel, band))
        return cls(n=n, freq_hz=freq, **kwargs)  # type: ignore[arg-type]

    def __len__(self) -> int:
        return int(self.n)  # type: ignore[arg-type]
