"""Link-budget calculator over the channel model (backs ``skyemu net link``).

Pure NumPy + stdlib; imports nothing else from skyemu (only its sibling modules).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .channel import (
    coverage_radius_m,
    mininet_range_m,
    mininet_rssi_dbm,
    path_loss_db,
)
from .per import packet_error_rate, rates_mbit_s, select_rate
from .propagation import PROPAGATION_MODELS, model_parameters
from .radio import MODES

COMPAT_MODES = ("mininet-wifi",)
FRAME_BYTES = 1500

# Mininet-WiFi spellings accepted as aliases of our parameter names.
_ALIASES = {
    "sL": "system_loss",
    "lF": "floor_loss_db",
    "pL": "power_loss_coeff",
    "nFloors": "n_floors",
    "gRandom": "shadowing_db",
}
# link-budget level parameters that are not model parameters
_OWN = ("mode", "frame_bytes")


def _as_distances(distances_m: Any) -> list[float]:
    try:
        return [float(d) for d in distances_m]
    except (TypeError, ValueError):
        raise ValueError(f"distances must be numbers in metres, got {distances_m!r}") from None


def _validate(
    model: str, distances: list[float], compat: str | None, freq_ghz: float, exp: float | None
) -> None:
    if model not in PROPAGATION_MODELS:
        raise ValueError(f"unknown propagation model {model!r}; known: {sorted(PROPAGATION_MODELS)}")
    if compat is not None and compat not in COMPAT_MODES:
        raise ValueError(f"unknown compat mode {compat!r}; supported: {list(COMPAT_MODES)}")
    if not distances:
        raise ValueError("give at least one distance")
    bad = [d for d in distances if not (math.isfinite(d) and d >= 0)]
    if bad:
        raise ValueError(f"distances must be finite and >= 0 m, got {bad}")
    if not (math.isfinite(freq_ghz) and freq_ghz > 0):
        raise ValueError(f"freq_ghz must be > 0, got {freq_ghz}")
    if exp is not None:
        if model not in ("logDistance", "logNormalShadowing"):
            raise ValueError(f"exp applies to logDistance and logNormalShadowing, not {model!r}")
        if not (math.isfinite(exp) and exp > 0):
            raise ValueError(f"exp must be > 0, got {exp}")


def _split_params(model: str, other: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Separate model keyword parameters from link-budget options; reject unknown names."""
    params = {_ALIASES.get(k, k): v for k, v in other.items()}
    accepted = set(model_parameters(model)) | set(_OWN)
    unknown = sorted(set(params) - accepted)
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {unknown} for model {model!r}; accepted: {sorted(accepted)}"
            f" (Mininet-WiFi aliases: {sorted(_ALIASES)})"
        )
    own = {k: params.pop(k) for k in list(params) if k in _OWN}
    return params, own


def _native_params(model: str, exp: float | None, params: dict[str, Any]) -> dict[str, Any]:
    p = dict(params)
    if exp is not None:
        p["exp"] = exp
    if model == "twoRayGround":  # Mininet-WiFi antennaHeight default: 1 m
        p.setdefault("h_tx_m", 1.0)
        p.setdefault("h_rx_m", 1.0)
    if model == "airToGround" and "elevation_deg" not in p:
        p.setdefault("height_m", 100.0)  # aerial end 100 m above the ground end
    return p


def _compat_kwargs(
    model: str, exp: float | None, params: dict[str, Any], own: dict[str, Any]
) -> dict[str, Any]:
    names = {
        "system_loss": "sL",
        "floor_loss_db": "lF",
        "power_loss_coeff": "pL",
        "n_floors": "nFloors",
        "shadowing_db": "gRandom",
        "h_tx_m": "ht",
        "h_rx_m": "hr",
    }
    kw: dict[str, Any] = {}
    for k, v in {**params, **own}.items():
        if k in names:
            kw[names[k]] = v
        elif k not in ("mode", "frame_bytes"):
            raise ValueError(f"parameter {k!r} is not supported with compat='mininet-wifi'")
    if exp is not None:
        kw["exp"] = exp
    return kw


def link_budget(
    model: str,
    distances_m: list[float],
    exp: float | None = None,
    txpower_dbm: float = 14.0,
    gain_dbi: float = 5.0,
    freq_ghz: float = 2.412,
    noise_dbm: float = -91.0,
    compat: str | None = None,
    **other: Any,
) -> dict[str, Any]:
    """RSSI, SNR, PER and best rate at each distance, plus the coverage radius.

    Both ends use ``gain_dbi`` (Mininet-WiFi defaults: 14 dBm, 5 dBi, 2.412 GHz, noise -91 dBm, exp 3,
    mode g). ``other``: model parameters (e.g. ``environment`` and ``height_m`` (default 100 m) for
    airToGround, ``h_tx_m``/``h_rx_m`` (default 1 m) for twoRayGround, ``n_floors``, ``shadowing_db``;
    Mininet-WiFi aliases ``sL``, ``lF``, ``pL``, ``nFloors``, ``gRandom``), ``mode`` (802.11 rate set,
    default "g") and ``frame_bytes`` (default 1500). ``compat="mininet-wifi"`` reproduces Mininet-WiFi's
    integer-truncated RSSI and its range (reported in whole metres, e.g. 314 for the defaults).

    Returns ``{"range_m": R, "rows": [{"distance_m", "rssi_dbm", "snr_db", "per", "rate_mbit_s"}, ...]}``
    where per is the PER of a ``frame_bytes`` frame at the selected (best-goodput) rate and rate_mbit_s is 0
    if no rate works (PER > 0.9 at every rate). Raises ValueError for unknown models, compat modes or
    parameters and for impossible values (negative distances, non-positive frequency or exponent).
    """
    distances = _as_distances(distances_m)
    _validate(model, distances, compat, freq_ghz, exp)
    params, own = _split_params(model, other)
    mode = own.get("mode", "g")
    if mode not in MODES:
        raise ValueError(f"unknown 802.11 mode {mode!r}; choose one of {MODES}")
    frame = int(own.get("frame_bytes", FRAME_BYTES))
    if frame <= 0:
        raise ValueError(f"frame_bytes must be > 0, got {frame}")
    d = np.asarray(distances, dtype=np.float64)
    freq_hz = freq_ghz * 1e9
    if compat == "mininet-wifi":
        if model == "airToGround":
            raise ValueError("compat='mininet-wifi' has no airToGround model")
        kw = _compat_kwargs(model, exp, params, own)
        rssi = mininet_rssi_dbm(model, d, txpower_dbm, gain_dbi, gain_dbi, freq_ghz, **kw)
        range_kw = {k: v for k, v in kw.items() if k not in ("pL", "hr")}
        radius = float(round(mininet_range_m(model, txpower_dbm, gain_dbi, freq_ghz, noise_dbm, **range_kw)))
    else:
        p = _native_params(model, exp, params)
        rssi = txpower_dbm + 2.0 * gain_dbi - path_loss_db(model, d, freq_hz, **p)
        radius = float(coverage_radius_m(model, txpower_dbm, gain_dbi, gain_dbi, noise_dbm, freq_hz, **p))
    snr = rssi - noise_dbm
    _, rate, per = select_rate(packet_error_rate(snr, mode, frame), rates_mbit_s(mode))
    rows = [
        {
            "distance_m": float(dist),
            "rssi_dbm": float(r),
            "snr_db": float(s),
            "per": float(pe),
            "rate_mbit_s": float(rt),
        }
        for dist, r, s, pe, rt in zip(d, rssi, snr, per, rate, strict=True)
    ]
    return {"range_m": radius, "rows": rows}
