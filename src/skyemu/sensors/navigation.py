"""Navigation sensors, batched over drones: IMU (accelerometer + gyroscope), GNSS, barometer, magnetometer.

Noise models (parameters and their hardware sources in :mod:`skyemu.sensors.navconfig`):

* IMU, at ``imu.rate`` (f = rate, Δt = 1/f): ``y = truth + b + n``, white ``n ~ N(0, N²·f)`` (N the noise
  density) and bias random walk ``b += K·√Δt·w`` (K the random-walk density), turn-on bias ``b₀ ~ N(0, σ₀²)``.
  Truth: specific force ``Rᵀ(a_w − g_w)`` from MuJoCo's ``qacc`` (m/s²) and body rates ``omega_b`` (rad/s),
  both body FLU (x forward, y left, z up; at rest the accelerometer reads +g on z).
* GNSS, at ``gnss.rate``: position error per ENU axis a first-order Gauss–Markov process (stationary σ,
  correlation time τ; exact discretisation ``e ← φe + σ√(1−φ²)·w``, ``φ = e^(−Δt/τ)``), white velocity noise;
  with ``skyBlocking`` the fix is lost while a building stands over the antenna.
* Barometer: ISA pressure at the true MSL altitude (troposphere, lapse 6.5 K/km) + white noise + bias walk.
* Magnetometer: the Earth field (NED gauss) rotated into the body, + white noise + bias random walk.

All randomness comes from one ``numpy.random.Generator`` (a child of the run's seed tree). Outputs are arrays
over drones refreshed by :meth:`NavSensors.step_imu` / ``step_gnss`` / ``step_baro`` / ``step_mag``.
The run extension (:class:`NavigationExtension`) fills the ``navigation`` slot of the tick and writes
``imu.parquet`` and ``gnss.parquet``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from skyemu.ext.base import Extension, register_extension
from skyemu.scenario.navigation import Navigation

if TYPE_CHECKING:
    from skyemu.model.geodetic import GeoFrame
    from skyemu.sim.simulation import Simulation

ISA_T0 = 288.15  #: K
ISA_LAPSE = 0.0065  #: K/m
ISA_EXP = 5.25588  #: g·M / (R·L)


def quat_matrices(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (D, 3, 3) body→world of scalar-first quaternions ``quat`` (D, 4)."""
    q = np.asarray(quat, dtype=float)
    n = np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = (q / np.where(n > 0, n, 1.0)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=1,
    )


def isa_pressure(alt_msl: np.ndarray, p0: float = 101325.0, t0_c: float = 15.0) -> np.ndarray:
    """ISA static pressure (Pa) at altitude ``alt_msl`` (m), sea-level pressure ``p0`` and temperature."""
    t0 = t0_c + 273.15
    return p0 * np.power(np.clip(1.0 - ISA_LAPSE * np.asarray(alt_msl) / t0, 1e-6, None), ISA_EXP)


def pressure_altitude(p: np.ndarray, p0: float = 101325.0, t0_c: float = 15.0) -> np.ndarray:
    """Inverse of :func:`isa_pressure`: altitude (m MSL) of static pressure ``p`` (Pa)."""
    t0 = t0_c + 273.15
    return t0 / ISA_LAPSE * (1.0 - np.power(np.asarray(p) / p0, 1.0 / ISA_EXP))


def _param(cfg: Navigation, groups: list[str], sensor: str, key: str) -> np.ndarray:
    """(D,) or (D, k) array of one parameter per drone (group overrides applied)."""
    base = getattr(getattr(cfg, sensor), key)
    vals = []
    for g in groups:
        ov = cfg.groups.get(g)
        vals.append(getattr(ov, sensor).get(key, base) if ov is not None else base)
    return np.asarray(vals, dtype=float)


class NavSensors:
    """The navigation sensors of D drones.

    Args:
        cfg: the ``navigation`` section; groups: (D,) player group of each drone (for overrides).
        frame: the run's geodetic frame; rng: random generator.
        buildings: (B, 5) boxes ``cx, cy, half_x, half_y, height`` and (B,) yaw (rad) for sky blocking, or
            None.

    Outputs (refreshed by the step methods): ``accel_b`` (D, 3) m/s², ``gyro_b`` (D, 3) rad/s (FLU);
    ``gnss_lat``/``gnss_lon`` (D,) deg, ``gnss_alt`` (D,) m MSL, ``gnss_vel_w`` (D, 3) m/s ENU, ``gnss_fix``
    (D,) 0 none / 3 3-D, ``gnss_sats`` (D,), ``gnss_time`` (D,) s of the last solution; ``baro_pa`` (D,) Pa,
    ``baro_temp_c`` (D,) °C, ``baro_alt`` (D,) m (pressure altitude); ``mag_b`` (D, 3) gauss (FLU).
    """

    def __init__(
        self,
        cfg: Navigation,
        groups: list[str],
        frame: GeoFrame,
        rng: np.random.Generator,
        buildings: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        d = len(groups)
        self.cfg = cfg
        self.n = d
        self.frame = frame
        self.rng = rng
        self.buildings = buildings if buildings is not None and len(buildings[0]) else None
        p = lambda s, k: _param(cfg, groups, s, k)  # noqa: E731
        self.accel_noise, self.accel_walk = p("imu", "accelNoise"), p("imu", "accelBiasWalk")
        self.gyro_noise, self.gyro_walk = p("imu", "gyroNoise"), p("imu", "gyroBiasWalk")
        self.gnss_h, self.gnss_v = p("gnss", "horizontalSigma"), p("gnss", "verticalSigma")
        self.gnss_tau, self.gnss_vel = p("gnss", "correlationTime"), p("gnss", "velocitySigma")
        self.gnss_sat_n = p("gnss", "satellites").astype(np.int32)
        self.baro_noise, self.baro_walk = p("barometer", "noise"), p("barometer", "biasWalk")
        self.mag_noise, self.mag_walk = p("magnetometer", "noise"), p("magnetometer", "biasWalk")
        self.mag_field = p("magnetometer", "earthField").reshape(d, 3)
        self.accel_bias = rng.standard_normal((d, 3)) * p("imu", "accelBiasInit")[:, None]
        self.gyro_bias = rng.standard_normal((d, 3)) * p("imu", "gyroBiasInit")[:, None]
        sig = np.stack([self.gnss_h, self.gnss_h, self.gnss_v], axis=1)
        self.gnss_err = rng.standard_normal((d, 3)) * sig
        self.baro_bias = np.zeros(d)
        self.mag_bias = np.zeros((d, 3))
        self.accel_b = np.zeros((d, 3))
        self.gyro_b = np.zeros((d, 3))
        self.gnss_lat = np.zeros(d)
        self.gnss_lon = np.zeros(d)
        self.gnss_alt = np.zeros(d)
        self.gnss_vel_w = np.zeros((d, 3))
        self.gnss_fix = np.zeros(d, dtype=np.int32)
        self.gnss_sats = np.zeros(d, dtype=np.int32)
        self.gnss_time = np.full(d, -1.0)
        self.baro_pa = np.full(d, cfg.barometer.seaLevelPressure)
        self.baro_temp_c = np.full(d, cfg.barometer.seaLevelTemperature)
        self.baro_alt = np.zeros(d)
        self.mag_b = np.zeros((d, 3))

    # ----------------------------------------------------------------------------------------- IMU
    def step_imu(
        self, dt: float, acc_w: np.ndarray, quat_w: np.ndarray, omega_b: np.ndarray, g: float
    ) -> None:
        """One IMU sample from the true world acceleration ``acc_w`` (D, 3) m/s², attitude ``quat_w`` and body
        rates ``omega_b`` (D, 3) rad/s; sample period ``dt`` (s)."""
        d = self.n
        r = quat_matrices(quat_w)
        f_w = np.asarray(acc_w, dtype=float) + np.array([0.0, 0.0, g])
        f_b = np.einsum("dji,dj->di", r, f_w)  # Rᵀ f
        sq = np.sqrt(dt)
        self.accel_bias += self.rng.standard_normal((d, 3)) * (self.accel_walk * sq)[:, None]
        self.gyro_bias += self.rng.standard_normal((d, 3)) * (self.gyro_walk * sq)[:, None]
        wa = self.rng.standard_normal((d, 3)) * (self.accel_noise / sq)[:, None]
        wg = self.rng.standard_normal((d, 3)) * (self.gyro_noise / sq)[:, None]
        self.accel_b[:] = f_b + self.accel_bias + wa
        self.gyro_b[:] = np.asarray(omega_b) + self.gyro_bias + wg

    # ---------------------------------------------------------------------------------------- GNSS
    def step_gnss(self, t: float, dt: float, pos_w: np.ndarray, vel_w: np.ndarray) -> None:
        """One GNSS solution at time ``t`` (s) from true ENU position / velocity; period ``dt`` (s)."""
        d = self.n
        phi = np.exp(-dt / self.gnss_tau)
        sig = np.stack([self.gnss_h, self.gnss_h, self.gnss_v], axis=1)
        self.gnss_err = phi[:, None] * self.gnss_err + sig * np.sqrt(1.0 - phi * phi)[:, None] * (
            self.rng.standard_normal((d, 3))
        )
        meas = np.asarray(pos_w) + self.gnss_err
        lat, lon, alt = self.frame.to_geodetic(meas)
        vel = np.asarray(vel_w) + self.rng.standard_normal((d, 3)) * self.gnss_vel[:, None]
        sky = self.sky_visible(pos_w) if self.cfg.gnss.skyBlocking else np.ones(d, dtype=np.bool_)
        self.gnss_fix[:] = np.where(sky, 3, 0)
        self.gnss_sats[:] = np.where(sky, self.gnss_sat_n, 0)
        keep = ~sky  # no fix: the receiver holds its last solution
        self.gnss_lat[:] = np.where(keep, self.gnss_lat, lat)
        self.gnss_lon[:] = np.where(keep, self.gnss_lon, lon)
        self.gnss_alt[:] = np.where(keep, self.gnss_alt, alt)
        self.gnss_vel_w[:] = np.where(keep[:, None], self.gnss_vel_w, vel)
        self.gnss_time[:] = np.where(keep, self.gnss_time, t)

    def sky_visible(self, pos_w: np.ndarray) -> np.ndarray:
        """(D,) bool: no building stands over the antenna (the vertical ray up is free)."""
        p = np.asarray(pos_w)
        if self.buildings is None:
            return np.ones(len(p), dtype=np.bool_)
        box, yaw = self.buildings
        dx = p[:, 0:1] - box[None, :, 0]
        dy = p[:, 1:2] - box[None, :, 1]
        c, s = np.cos(yaw)[None, :], np.sin(yaw)[None, :]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        over = (
            (np.abs(lx) <= box[None, :, 2]) & (np.abs(ly) <= box[None, :, 3]) & (p[:, 2:3] < box[None, :, 4])
        )
        return np.asarray(~over.any(axis=1))

    # ------------------------------------------------------------------------------------ barometer
    def step_baro(self, dt: float, alt_msl: np.ndarray) -> None:
        """One barometer sample at true MSL altitude ``alt_msl`` (D,) m; period ``dt`` (s)."""
        b = self.cfg.barometer
        self.baro_bias += self.rng.standard_normal(self.n) * self.baro_walk * np.sqrt(dt)
        p = isa_pressure(alt_msl, b.seaLevelPressure, b.seaLevelTemperature)
        self.baro_pa[:] = p + self.baro_bias + self.rng.standard_normal(self.n) * self.baro_noise
        self.baro_temp_c[:] = b.seaLevelTemperature - ISA_LAPSE * np.asarray(alt_msl)
        self.baro_alt[:] = pressure_altitude(self.baro_pa, b.seaLevelPressure, b.seaLevelTemperature)

    # --------------------------------------------------------------------------------- magnetometer
    def step_mag(self, dt: float, quat_w: np.ndarray) -> None:
        """One magnetometer sample at attitude ``quat_w`` (D, 4); period ``dt`` (s)."""
        d = self.n
        f = self.mag_field  # NED
        f_w = np.stack([f[:, 1], f[:, 0], -f[:, 2]], axis=1)  # ENU
        f_b = np.einsum("dji,dj->di", quat_matrices(quat_w), f_w)
        sq = np.sqrt(dt)
        self.mag_bias += self.rng.standard_normal((d, 3)) * (self.mag_walk * sq)[:, None]
        self.mag_b[:] = (
            f_b + self.mag_bias + self.rng.standard_normal((d, 3)) * (self.mag_noise / sq)[:, None]
        )


# --------------------------------------------------------------------------------------- recording
class _Table:
    """Buffered Parquet writer of (D,)-column rows, flushed every ``rows`` rows."""

    def __init__(self, path: Path, rows: int) -> None:
        self.path = path
        self.rows = rows
        self.parts: dict[str, list[np.ndarray]] = {}
        self.k = 0
        self.writer: pq.ParquetWriter | None = None

    def add(self, cols: dict[str, np.ndarray]) -> None:
        for k, v in cols.items():
            self.parts.setdefault(k, []).append(np.asarray(v))
        self.k += len(next(iter(cols.values())))
        if self.k >= self.rows:
            self.flush()

    def flush(self) -> None:
        if not self.k:
            return
        table = pa.table({k: pa.array(np.concatenate(v)) for k, v in self.parts.items()})
        if self.writer is None:
            self.writer = pq.ParquetWriter(self.path, table.schema, compression="zstd")
        self.writer.write_table(table)
        self.parts = {}
        self.k = 0

    def close(self) -> None:
        self.flush()
        if self.writer is not None:
            self.writer.close()
            self.writer = None


# --------------------------------------------------------------------------------------- extension
class NavigationExtension(Extension):
    """Fills the ``navigation`` slot of the tick (IMU, GNSS, barometer and magnetometer, each at its rate,
    then the recorder at ``recordRate``; after ``battery`` and the guard) and records
    ``imu.parquet`` (t, vehicle, ax..az m/s², gx..gz rad/s, mx..mz gauss (body FLU), pressure_pa, temp_c,
    baro_alt_m) and ``gnss.parquet`` (t, vehicle, lat, lon, alt_msl, vn, ve, vd m/s, fix, satellites).
    :attr:`sensors` is the :class:`NavSensors`."""

    name = "navigation"

    def __init__(self, sim: Simulation, cfg: Navigation) -> None:
        super().__init__(sim)
        from skyemu.model.geodetic import frame_of

        model = sim.model
        nd = model.n_drones
        self.cfg = cfg
        self.frame = frame_of(sim.scenario)
        groups = [model.player(i).group for i in range(nd)]
        rng = sim.rng("navigation")  # the run's seed table (skyemu.sim.seeds)
        bl = model.buildings
        boxes = (
            (
                np.array(
                    [[b.center[0], b.center[1], b.size[0] / 2, b.size[1] / 2, b.size[2]] for b in bl], float
                ),
                np.radians([b.yaw_deg for b in bl]),
            )
            if bl
            else None
        )
        self.sensors = NavSensors(cfg, groups, self.frame, rng, boxes)
        self.names = np.array(model.names[:nd])
        rate_max = 1.0 / sim.dt
        every = {
            "imu": sim.every(min(cfg.imu.rate, rate_max)),
            "gnss": sim.every(min(cfg.gnss.rate, rate_max)),
            "baro": sim.every(min(cfg.barometer.rate, rate_max)),
            "mag": sim.every(min(cfg.magnetometer.rate, rate_max)),
        }
        self.dt_imu, self.dt_gnss, self.dt_baro, self.dt_mag = (every[k] * sim.dt for k in every)
        self.imu_table: _Table | None = None
        self.gnss_table: _Table | None = None
        #: (period in physics steps, sampler), run in this order within the ``navigation`` slot
        self._due: list[tuple[int, Any]] = [
            (every["imu"], self._imu),
            (every["gnss"], self._gnss),
            (every["baro"], self._baro),
            (every["mag"], self._mag),
        ]
        if cfg.record and sim.run_dir is not None and nd:
            self._due.append((sim.every(min(cfg.recordRate, rate_max)), self._record))
            self.imu_table = _Table(sim.run_dir / "imu.parquet", max(nd, int(5 * cfg.recordRate) * nd))
            self.gnss_table = _Table(sim.run_dir / "gnss.parquet", max(nd, int(5 * cfg.gnss.rate) * nd))
        self.samples = {"imu": 0, "gnss": 0, "baro": 0, "mag": 0}
        sim.fill("navigation", self._step)  # every step; each sensor samples at its own rate

    def _step(self) -> None:
        k = self.sim.k
        for every, fn in self._due:
            if k % every == 0:
                fn()

    def _acc_w(self) -> np.ndarray:
        return self.sim.state.acc_w()  # qacc, with sleeping (resting) drones at 0

    def _imu(self) -> None:
        st = self.sim.state
        self.sensors.step_imu(self.dt_imu, self._acc_w(), st.quat_w, st.omega_b, self.sim.g)
        self.samples["imu"] += 1

    def _gnss(self) -> None:
        st = self.sim.state
        s = self.sensors
        s.step_gnss(self.sim.t, self.dt_gnss, st.pos_w, st.vel_w)
        self.samples["gnss"] += 1
        if self.gnss_table is not None:
            nd = s.n
            self.gnss_table.add(
                {
                    "t": np.full(nd, self.sim.t),
                    "vehicle": self.names,
                    "lat": s.gnss_lat.copy(),
                    "lon": s.gnss_lon.copy(),
                    "alt_msl": s.gnss_alt.copy(),
                    "vn": s.gnss_vel_w[:, 1].copy(),
                    "ve": s.gnss_vel_w[:, 0].copy(),
                    "vd": -s.gnss_vel_w[:, 2],
                    "fix": s.gnss_fix.copy(),
                    "satellites": s.gnss_sats.copy(),
                }
            )

    def _baro(self) -> None:
        _, _, alt = self.frame.to_geodetic(self.sim.state.pos_w)
        self.sensors.step_baro(self.dt_baro, alt)
        self.samples["baro"] += 1

    def _mag(self) -> None:
        self.sensors.step_mag(self.dt_mag, self.sim.state.quat_w)
        self.samples["mag"] += 1

    def _record(self) -> None:
        assert self.imu_table is not None
        s = self.sensors
        nd = s.n
        a, g, m = s.accel_b, s.gyro_b, s.mag_b
        self.imu_table.add(
            {
                "t": np.full(nd, self.sim.t),
                "vehicle": self.names,
                "ax": a[:, 0].copy(),
                "ay": a[:, 1].copy(),
                "az": a[:, 2].copy(),
                "gx": g[:, 0].copy(),
                "gy": g[:, 1].copy(),
                "gz": g[:, 2].copy(),
                "mx": m[:, 0].copy(),
                "my": m[:, 1].copy(),
                "mz": m[:, 2].copy(),
                "pressure_pa": s.baro_pa.copy(),
                "temp_c": s.baro_temp_c.copy(),
                "baro_alt_m": s.baro_alt.copy(),
            }
        )

    def summary(self) -> dict[str, Any]:
        return {"samples": dict(self.samples), "gnss_no_fix_now": int((self.sensors.gnss_fix == 0).sum())}

    def close(self) -> None:
        for t in (self.imu_table, self.gnss_table):
            if t is not None:
                t.close()


def navigation_of(sim: Simulation) -> NavigationExtension | None:
    """The navigation-sensor extension of ``sim`` (None when the run has none)."""
    return sim.extension(NavigationExtension)


@register_extension
def _factory(sim: Simulation) -> NavigationExtension | None:
    from skyemu.scenario.interop import mavlink_requested

    cfg = getattr(sim.scenario, "navigation", None)
    if cfg is None:
        if not mavlink_requested(sim.options, sim.scenario):
            return None
        cfg = Navigation()
    if not cfg.enabled or sim.model.n_drones == 0:
        return None
    return NavigationExtension(sim, cfg)
