"""The ``navigation`` scenario section: IMU, GNSS, barometer and magnetometer parameters (pydantic v2).

Defaults are those of common autopilot hardware, with sources:

* IMU — ADIS16448 as simulated by PX4 SITL's Gazebo IMU plugin (rotors_simulator ``gazebo_imu_plugin.h``:
  gyro noise density 2·35/3600 °/s/√Hz = 3.39e-4 rad/s/√Hz, gyro bias random walk 2·4/3600 °/s²/√Hz =
  3.88e-5 rad/s²/√Hz, accelerometer noise density 2·2.0e-3 = 4.0e-3 m/s²/√Hz, accelerometer bias random
  walk 2·3.0e-3 = 6.0e-3 m/s³/√Hz, turn-on bias σ 0.5 °/s and 20 mg);
* GNSS — u-blox NEO-M8N datasheet (UBX-15031086): horizontal accuracy 2.5 m CEP (σ per axis = CEP / 1.1774
  = 2.1 m), velocity accuracy 0.05 m/s; 5 Hz navigation rate (PX4 SITL's GPS rate); the position error is a
  first-order Gauss–Markov process (correlation time 60 s), the velocity error white;
* barometer — TE MS5611-01BA03 datasheet: resolution 0.012 mbar RMS at OSR 4096 (σ = 1.2 Pa), 50 Hz;
* magnetometer — noise density 0.4 mGauss/√Hz and bias random walk 6.4 µGauss/√Hz/s of PX4 SITL's Gazebo
  magnetometer plugin; Earth field ≈ WMM at PX4 SITL's default home (Zurich): north 0.215, east 0.011,
  down 0.430 gauss (set ``earthField`` for another place).

``groups.<group>`` overrides any key for one player group (per-drone parameters).
Imports pydantic only. Lives in the scenario package (which owns the schema and sits below the sensors);
:mod:`skyemu.sensors.navconfig` re-exports it.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PosF = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True, populate_by_name=True)


class Imu(_Strict):
    """Accelerometer + gyroscope: white noise densities, bias random walks, turn-on bias σ."""

    rate: PosF = 250.0  # Hz (at most the physics rate)
    accelNoise: NonNeg = 4.0e-3  # m/s²/√Hz
    accelBiasWalk: NonNeg = 6.0e-3  # m/s³/√Hz
    accelBiasInit: NonNeg = 0.196  # m/s², σ of the turn-on bias
    gyroNoise: NonNeg = 3.39e-4  # rad/s/√Hz
    gyroBiasWalk: NonNeg = 3.88e-5  # rad/s²/√Hz
    gyroBiasInit: NonNeg = 8.7e-3  # rad/s, σ of the turn-on bias


class Gnss(_Strict):
    """Receiver: position error (Gauss–Markov), velocity noise, rate; ``skyBlocking`` loses the fix when a
    building stands right above the antenna (a ray cast straight up)."""

    rate: PosF = 5.0  # Hz
    horizontalSigma: NonNeg = 2.1  # m, stationary σ per horizontal axis
    verticalSigma: NonNeg = 3.5  # m, stationary σ (GNSS vertical error ≈ 1.7 × horizontal)
    correlationTime: PosF = 60.0  # s
    velocitySigma: NonNeg = 0.05  # m/s per axis, white
    satellites: Annotated[int, Field(ge=0, le=64)] = 14
    skyBlocking: bool = True


class Barometer(_Strict):
    """Static pressure from the ISA atmosphere at the true MSL altitude, plus noise and a bias walk."""

    rate: PosF = 50.0  # Hz
    noise: NonNeg = 1.2  # Pa, σ per sample
    biasWalk: NonNeg = 0.1  # Pa/√s
    seaLevelPressure: PosF = 101325.0  # Pa
    seaLevelTemperature: float = 15.0  # °C


class Magnetometer(_Strict):
    """Earth field rotated into the body frame, plus white noise and a bias random walk (gauss)."""

    rate: PosF = 100.0  # Hz
    noise: NonNeg = 4.0e-4  # gauss/√Hz
    biasWalk: NonNeg = 6.4e-6  # gauss/s/√Hz
    earthField: tuple[float, float, float] = (0.215, 0.011, 0.430)  # gauss, NED


class NavGroup(_Strict):
    """Per-group overrides (only the keys given replace the section's)."""

    imu: dict[str, float] = Field(default_factory=dict)
    gnss: dict[str, float | bool | int] = Field(default_factory=dict)
    barometer: dict[str, float] = Field(default_factory=dict)
    magnetometer: dict[str, float | tuple[float, float, float]] = Field(default_factory=dict)


class Navigation(_Strict):
    """The ``navigation`` section. ``record`` writes ``imu.parquet`` (IMU, magnetometer and barometer at
    ``recordRate``) and ``gnss.parquet`` (every GNSS solution)."""

    enabled: bool = True
    record: bool = True
    recordRate: PosF = 50.0  # Hz of imu.parquet rows per drone
    imu: Imu = Field(default_factory=Imu)
    gnss: Gnss = Field(default_factory=Gnss)
    barometer: Barometer = Field(default_factory=Barometer)
    magnetometer: Magnetometer = Field(default_factory=Magnetometer)
    groups: dict[str, NavGroup] = Field(default_factory=dict)
