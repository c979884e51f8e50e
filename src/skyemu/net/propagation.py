"""Propagation (path-loss) models, vectorised over arrays of distances; a registry and a config.

Every model takes distances ``d_m`` (any shape, typically (N, M) for all node pairs) and a carrier
``freq_hz`` (broadcastable to ``d_m``) and returns the path loss in dB (same broadcast shape). Model names
follow Mininet-WiFi's spelling: ``friis``, ``logDistance``, ``logNormalShadowing``, ``ITU``,
``twoRayGround``, plus ``airToGround`` (Al-Hourani et al. 2014). Formulas and defaults:
``/work/shared/reference/channel-models.md`` §2.

Pure NumPy + stdlib; imports nothing else from skyemu.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .radio import SPEED_OF_LIGHT_M_S

FloatArray = NDArray[np.float64]

NS3_REFERENCE_LOSS_DB = 46.6777
"""ns-3 ``LogDistancePropagationLossModel::ReferenceLoss``: Friis at 1 m and 5.15 GHz computed by ns-3 with
c = 3e8 m/s. With the exact c (used here) Friis gives 46.684 dB; pass ``ref_loss_db=NS3_REFERENCE_LOSS_DB`` to
reproduce ns-3 to the last digit."""


def _arr(x: ArrayLike) -> FloatArray:
    return np.asarray(x, dtype=np.float64)


def _check_freq(freq_hz: ArrayLike) -> FloatArray:
    f = _arr(freq_hz)
    if np.any(f <= 0):
        raise ValueError("freq_hz must be > 0")
    return f


def friis(
    d_m: ArrayLike, freq_hz: ArrayLike, *, system_loss: float = 1.0, min_distance_m: float = 0.1
) -> FloatArray:
    """Free-space loss ``20 log10(4 pi d / lambda) + 10 log10(L)`` (dB).

    d_m: distances (m), any shape; clamped to ``min_distance_m`` (Mininet-WiFi replaces 0 by 0.1 m).
    freq_hz: carrier (Hz), broadcastable. system_loss: linear L >= 1. 1 m at 2.412 GHz -> 40.095 dB.
    """
    f = _check_freq(freq_hz)
    d = np.maximum(_arr(d_m), min_distance_m)
    return 20.0 * np.log10(4.0 * np.pi * d * f / SPEED_OF_LIGHT_M_S) + 10.0 * np.log10(system_loss)


def logDistance(
    d_m: ArrayLike,
    freq_hz: ArrayLike,
    *,
    exp: float = 3.0,
    ref_distance_m: float = 1.0,
    ref_loss_db: float | None = None,
    system_loss: float = 1.0,
) -> FloatArray:
    """Log-distance loss ``PL(d0) + 10 n log10(d / d0)`` for d > d0, ``PL(d0)`` for d <= d0 (dB).

    ref_loss_db: PL(d0); None -> Friis at d0 and ``freq_hz`` (as ns-3 and Mininet-WiFi). exp: exponent n
    (default 3 as Mininet-WiFi and ns-3). d_m any shape; result has the broadcast shape of d_m and freq_hz.
    """
    if exp <= 0:
        raise ValueError(f"path-loss exponent must be > 0, got {exp}")
    if ref_distance_m <= 0:
        raise ValueError(f"ref_distance_m must be > 0, got {ref_distance_m}")
    pl0 = friis(ref_distance_m, freq_hz, system_loss=system_loss) if ref_loss_db is None else ref_loss_db
    out = np.log10(np.maximum(_arr(d_m), ref_distance_m))
    out *= 10.0 * exp
    return out + (pl0 - 10.0 * exp * np.log10(ref_distance_m))


def logNormalShadowing(
    d_m: ArrayLike,
    freq_hz: ArrayLike,
    *,
    shadowing_db: ArrayLike = 0.0,
    exp: float = 3.0,
    ref_distance_m: float = 1.0,
    ref_loss_db: float | None = None,
    system_loss: float = 1.0,
) -> FloatArray:
    """Log-distance loss plus a shadowing term X_sigma (dB): ``logDistance(d) + shadowing_db``.

    shadowing_db: the per-link shadowing value, broadcastable to d_m. It is *not* drawn here: use
    :class:`ShadowingField` (spatially correlated, seeded, constant while nodes do not move) so that the
    value is never a fresh draw per packet. Default 0 gives the median loss.
    """
    base = logDistance(
        d_m, freq_hz, exp=exp, ref_distance_m=ref_distance_m, ref_loss_db=ref_loss_db, system_loss=system_loss
    )
    return base + _arr(shadowing_db)


ITU_BREAK_M = 16.0
"""Distance where Mininet-WiFi's ITU model switches the power-loss coefficient from 28 to 38."""


def ITU(
    d_m: ArrayLike,
    freq_hz: ArrayLike,
    *,
    n_floors: int = 0,
    floor_loss_db: float = 0.0,
    power_loss_coeff: float = 0.0,
    continuous: bool = False,
    min_distance_m: float = 0.1,
) -> FloatArray:
    """ITU-R P.1238 indoor loss as Mininet-WiFi / wmediumd implement it (dB).

    ``PL = 20 log10(f_MHz) + N log10(d) + floor_loss_db * n_floors - 28`` with N = 28 for d <= 16 m and 38
    beyond (Chrysikos et al., "Site-Specific Validation of ITU Indoor Path Loss Model at 2.4 GHz"), or
    N = ``power_loss_coeff`` when non-zero (Mininet-WiFi's ``pL``). Mininet-WiFi's names: ``lF`` =
    floor_loss_db, ``nFloors`` = n_floors. The original jumps by 13 dB at 16 m; ``continuous=True`` instead
    uses N = 38 only for the distance beyond 16 m (a breakpoint model, no jump).
    """
    f_mhz = _check_freq(freq_hz) / 1e6
    d = np.maximum(_arr(d_m), min_distance_m)
    base = 20.0 * np.log10(f_mhz) + floor_loss_db * n_floors - 28.0
    if power_loss_coeff != 0:
        return base + power_loss_coeff * np.log10(d)
    if continuous:
        far = 28.0 * np.log10(ITU_BREAK_M) + 38.0 * np.log10(np.maximum(d, ITU_BREAK_M) / ITU_BREAK_M)
        return base + np.where(d > ITU_BREAK_M, far, 28.0 * np.log10(d))
    return base + np.where(d > ITU_BREAK_M, 38.0, 28.0) * np.log10(d)


def two_ray_crossover_m(freq_hz: ArrayLike, h_tx_m: ArrayLike, h_rx_m: ArrayLike) -> FloatArray:
    """Two-ray cross-over distance ``d_c = 4 pi h_t h_r / lambda`` (m), broadcast shape of the inputs.

    2.412 GHz: 101.1 m for 1 m / 1 m antennas, 227.5 m for 1.5 / 1.5 m, 4550 m for 30 / 1.5 m.
    """
    lam = SPEED_OF_LIGHT_M_S / _check_freq(freq_hz)
    return 4.0 * np.pi * _arr(h_tx_m) * _arr(h_rx_m) / lam


def twoRayGround(
    d_m: ArrayLike,
    freq_hz: ArrayLike,
    *,
    h_tx_m: ArrayLike = 1.0,
    h_rx_m: ArrayLike = 1.0,
    system_loss: float = 1.0,
    min_distance_m: float = 0.5,
    min_height_m: float = 1.0,
) -> FloatArray:
    """Two-ray ground reflection loss with the real carrier and cross-over distance (dB).

    ``d <= d_c``: Friis; ``d > d_c``: ``40 log10(d) - 20 log10(h_t h_r) + 10 log10(L)``, continuous at
    ``d_c = 4 pi h_t h_r / lambda``. h_tx_m, h_rx_m: antenna heights above ground (m), broadcastable to d_m,
    clamped to ``min_height_m`` (EMANE clamps altitudes to >= 1 m); d clamped to ``min_distance_m`` (ns-3
    ``MinDistance`` 0.5 m). Unlike Mininet-WiFi/wmediumd this uses f (not the 20 MHz channel width), no
    /1000 in d_c, and a loss in dB (reference §9).
    """
    f = _check_freq(freq_hz)
    d = np.maximum(_arr(d_m), min_distance_m)
    ht = np.maximum(_arr(h_tx_m), min_height_m)
    hr = np.maximum(_arr(h_rx_m), min_height_m)
    dc = two_ray_crossover_m(f, ht, hr)
    fs = friis(d, f, system_loss=system_loss, min_distance_m=min_distance_m)
    tr = 40.0 * np.log10(d) - 20.0 * np.log10(ht * hr) + 10.0 * np.log10(system_loss)
    return np.where(d <= dc, fs, tr)


@dataclass(frozen=True)
class AirToGroundEnv:
    """Al-Hourani S-curve parameters (a, b) and mean excess losses (dB) of one environment."""

    a: float
    b: float
    eta_los_db: float
    eta_nlos_db: float


AIR_TO_GROUND_ENVIRONMENTS: dict[str, AirToGroundEnv] = {
    # A. Al-Hourani, S. Kandeepan, S. Lardner, "Optimal LAP Altitude for Maximum Coverage", IEEE Wireless
    # Communications Letters 3(6), 2014 (fitted at 2 GHz; elevation angle in degrees).
    "suburban": AirToGroundEnv(a=4.88, b=0.43, eta_los_db=0.1, eta_nlos_db=21.0),
    "urban": AirToGroundEnv(a=9.61, b=0.16, eta_los_db=1.0, eta_nlos_db=20.0),
    "dense-urban": AirToGroundEnv(a=12.08, b=0.11, eta_los_db=1.6, eta_nlos_db=23.0),
    "highrise": AirToGroundEnv(a=27.23, b=0.08, eta_los_db=2.3, eta_nlos_db=34.0),
}


def air_to_ground_env(environment: str) -> AirToGroundEnv:
    """Preset by name: ``suburban``, ``urban``, ``dense-urban`` (``denseurban``), ``highrise``."""
    key = environment.lower().replace("_", "-").replace(" ", "-")
    key = {"denseurban": "dense-urban", "highrise-urban": "highrise", "high-rise": "highrise"}.get(key, key)
    if key not in AIR_TO_GROUND_ENVIRONMENTS:
        known = list(AIR_TO_GROUND_ENVIRONMENTS)
        raise ValueError(f"unknown airToGround environment {environment!r}; choose one of {known}")
    return AIR_TO_GROUND_ENVIRONMENTS[key]


def elevation_angle_deg(d_m: ArrayLike, height_m: ArrayLike) -> FloatArray:
    """Elevation angle (deg) of a link of 3-D length d_m whose aerial end is height_m above the ground end."""
    d = np.maximum(_arr(d_m), 1e-9)
    return np.degrees(np.arcsin(np.clip(np.abs(_arr(height_m)) / d, 0.0, 1.0)))


def los_probability(elevation: ArrayLike, environment: str = "urban") -> FloatArray:
    """Al-Hourani LoS probability ``1 / (1 + a exp(-b (theta - a)))``, theta = elevation in degrees.

    Increasing in elevation; e.g. urban: 0.02 at 0 deg, 0.9999 at 90 deg.
    """
    env = air_to_ground_env(environment)
    theta = _arr(elevation)
    return 1.0 / (1.0 + env.a * np.exp(-env.b * (theta - env.a)))


def airToGround(
    d_m: ArrayLike,
    freq_hz: ArrayLike,
    *,
    elevation_deg: ArrayLike | None = None,
    height_m: ArrayLike | None = None,
    environment: str = "urban",
    los: ArrayLike | None = None,
    min_distance_m: float = 0.1,
) -> FloatArray:
    """UAV air-to-ground loss (Al-Hourani 2014): free space plus an elevation-dependent excess loss (dB).

    ``PL_LoS = FSPL + eta_LoS``, ``PL_NLoS = FSPL + eta_NLoS``. With ``los=None`` the mean
    ``FSPL + P_LoS eta_LoS + (1 - P_LoS) eta_NLoS``; with a boolean ``los`` array (e.g. from ray casts
    against buildings) the matching branch. Give the geometry as ``elevation_deg`` (deg) or ``height_m``
    (height of the aerial end above the ground end, m); both broadcastable to d_m.
    """
    if elevation_deg is None:
        if height_m is None:
            raise ValueError("airToGround needs elevation_deg or height_m")
        elevation_deg = elevation_angle_deg(d_m, height_m)
    env = air_to_ground_env(environment)
    fs = friis(d_m, freq_hz, min_distance_m=min_distance_m)
    if los is None:
        p = los_probability(elevation_deg, environment)
        return fs + p * env.eta_los_db + (1.0 - p) * env.eta_nlos_db
    return fs + np.where(np.asarray(los, dtype=bool), env.eta_los_db, env.eta_nlos_db)


PathLossFn = Callable[..., FloatArray]

PROPAGATION_MODELS: dict[str, PathLossFn] = {
    "friis": friis,
    "logDistance": logDistance,
    "logNormalShadowing": logNormalShadowing,
    "ITU": ITU,
    "twoRayGround": twoRayGround,
    "airToGround": airToGround,
}
"""Registry of path-loss models by (Mininet-WiFi style) name."""


def model_parameters(model: str) -> tuple[str, ...]:
    """Names of the keyword parameters accepted by ``model``."""
    fn = get_model(model)
    return tuple(p.name for p in inspect.signature(fn).parameters.values() if p.kind is p.KEYWORD_ONLY)


def get_model(model: str) -> PathLossFn:
    """The path-loss function registered as ``model``; ValueError listing the known names otherwise."""
    try:
        return PROPAGATION_MODELS[model]
    except KeyError:
        raise ValueError(
            f"unknown propagation model {model!r}; known: {sorted(PROPAGATION_MODELS)}"
        ) from None


def path_loss_db(model: str, d_m: ArrayLike, freq_hz: ArrayLike, **params: Any) -> FloatArray:
    """Dispatch: path loss (dB) of ``model`` for distances ``d_m`` (any shape) at ``freq_hz``.

    ``params`` are the model's keyword parameters (see :func:`model_parameters`); unknown ones raise
    ValueError.
    """
    fn = get_model(model)
    unknown = set(params) - set(model_parameters(model))
    if unknown:
        takes = model_parameters(model)
        raise ValueError(f"model {model!r} does not take parameter(s) {sorted(unknown)}; it takes {takes}")
    return fn(d_m, freq_hz, **params)


@dataclass(frozen=True)
class PropagationConfig:
    """Channel configuration shared by a simulation: model, its parameters, building losses.

    Attributes (units): model name; exp (-); ref_distance_m; ref_loss_db (None = Friis at d0);
    system_loss (linear); min_distance_m; sigma_db and decorrelation_m of the shadowing field;
    n_floors, floor_loss_db, power_loss_coeff, itu_continuous (ITU); min_height_m (twoRayGround);
    environment (airToGround); nlos_extra_db: extra loss of a blocked link for models without an NLoS
    branch; wall_loss_db: loss per building wall crossed.
    """

    model: str = "logDistance"
    exp: float = 3.0
    ref_distance_m: float = 1.0
    ref_loss_db: float | None = None
    system_loss: float = 1.0
    min_distance_m: float = 0.1
    sigma_db: float = 2.0
    decorrelation_m: float = 50.0
    n_floors: int = 0
    floor_loss_db: float = 0.0
    power_loss_coeff: float = 0.0
    itu_continuous: bool = False
    min_height_m: float = 1.0
    environment: str = "urban"
    nlos_extra_db: float = 0.0
    # Per-wall penetration loss. 3GPP TR 38.901 §7.4.3.1 (Table 7.4.3-1) gives 5 + 4 f_GHz dB for concrete
    # (14.6 dB at 2.4 GHz) and 2 + 0.2 f_GHz dB for standard glass (2.5 dB); ITU-R P.2109 gives median
    # building-entry losses of the same order for traditional buildings. 10 dB sits between the two.
    wall_loss_db: float = 10.0
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        get_model(self.model)
        if self.exp <= 0:
            raise ValueError(f"exp must be > 0, got {self.exp}")
        if self.system_loss < 1:
            raise ValueError(f"system_loss is linear and must be >= 1, got {self.system_loss}")
        if self.sigma_db < 0 or self.decorrelation_m <= 0:
            raise ValueError("sigma_db must be >= 0 and decorrelation_m > 0")
        if self.wall_loss_db < 0 or self.nlos_extra_db < 0:
            raise ValueError("wall_loss_db and nlos_extra_db must be >= 0")
        if self.model == "airToGround":
            air_to_ground_env(self.environment)

    def model_params(self) -> dict[str, Any]:
        """Keyword parameters for :func:`path_loss_db` of ``self.model`` (geometry-free ones only)."""
        common: dict[str, dict[str, Any]] = {
            "friis": {"system_loss": self.system_loss, "min_distance_m": self.min_distance_m},
            "logDistance": {
                "exp": self.exp,
                "ref_distance_m": self.ref_distance_m,
                "ref_loss_db": self.ref_loss_db,
                "system_loss": self.system_loss,
            },
            "ITU": {
                "n_floors": self.n_floors,
                "floor_loss_db": self.floor_loss_db,
                "power_loss_coeff": self.power_loss_coeff,
                "continuous": self.itu_continuous,
                "min_distance_m": self.min_distance_m,
            },
            "twoRayGround": {"system_loss": self.system_loss, "min_height_m": self.min_height_m},
            "airToGround": {"environment": self.environment, "min_distance_m": self.min_distance_m},
        }
        common["logNormalShadowing"] = dict(common["logDistance"])
        return {**common[self.model], **self.extra}


class ShadowingField:
    """Seeded, spatially correlated log-normal shadowing value per link (dB), shape (N, M).

    Gudmundson's exponential model (M. Gudmundson, "Correlation model for shadow fading in mobile radio
    systems", Electronics Letters 27(23), 1991): when the ends of link (i, j) have moved by
    ``delta = |a_i - a_i'| + |b_j - b_j'|`` metres since the last update, the value evolves as a first-order
    autoregressive process ``X <- rho X + sigma sqrt(1 - rho^2) W`` with ``rho = exp(-delta / d_corr)`` and
    W ~ N(0, 1). Hence X ~ N(0, sigma^2) at all times, corr(X_t, X_t') = exp(-distance moved / d_corr), and
    X is constant while nodes stand still: never a fresh draw per packet. The same seed and the same
    trajectory give the same values. With ``pos_b=None`` (all pairs of one set) the field is reciprocal,
    X[i, j] = X[j, i].
    """

    def __init__(
        self,
        sigma_db: float = 2.0,
        decorrelation_m: float = 50.0,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        if sigma_db < 0 or decorrelation_m <= 0:
            raise ValueError("sigma_db must be >= 0 and decorrelation_m > 0")
        self.sigma_db = float(sigma_db)
        self.decorrelation_m = float(decorrelation_m)
        self._rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._pos_a: FloatArray | None = None
        self._pos_b: FloatArray | None = None
        self._x: FloatArray | None = None
        self._symmetric = False

    @property
    def value_db(self) -> FloatArray | None:
        """Current per-link shadowing (dB), shape (N, M), or None before the first update."""
        return self._x

    def _innovation(self, shape: tuple[int, int]) -> FloatArray:
        w = self._rng.standard_normal(shape)
        if self._symmetric:
            upper = np.triu(w, 1)
            w = upper + upper.T + np.diag(np.diag(w))
        return w

    def update(self, pos_a: ArrayLike, pos_b: ArrayLike | None = None) -> FloatArray:
        """Advance the field to new positions pos_a (N, 3) and pos_b (M, 3) (m); returns X (N, M) in dB.

        pos_b=None means all pairs among pos_a (reciprocal field). A change of N or M restarts the field.
        """
        a = np.asarray(pos_a, dtype=np.float64).reshape(-1, 3)
        symmetric = pos_b is None
        b = a if symmetric else np.asarray(pos_b, dtype=np.float64).reshape(-1, 3)
        shape = (a.shape[0], b.shape[0])
        if self._x is None or self._x.shape != shape or self._symmetric != symmetric:
            self._symmetric = symmetric
            self._x = self.sigma_db * self._innovation(shape)
        else:
            assert self._pos_a is not None and self._pos_b is not None
            move_a = np.linalg.norm(a - self._pos_a, axis=1)
            move_b = np.linalg.norm(b - self._pos_b, axis=1)
            rho = np.exp(-(move_a[:, None] + move_b[None, :]) / self.decorrelation_m)
            self._x = rho * self._x + self.sigma_db * np.sqrt(1.0 - rho * rho) * self._innovation(shape)
        self._pos_a, self._pos_b = a.copy(), b.copy()
        assert self._x is not None
        return self._x
