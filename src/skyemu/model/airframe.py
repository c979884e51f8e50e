"""Airframe and battery parameters of multirotors, derived from a drone's ``playerFeatures``.

Conventions: quad-X, body frame FLU, rotors numbered FL, FR, BL, BR at (±a, ±a, 0) with a = arm/√2.
FL and BR spin clockwise seen from above (PX4), so their reaction torque on the body is +z (σ = +1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skyemu.scenario.schema import Battery, DroneFeatures

N_ROTORS = 4
#: Rotor positions in units of ``a`` (arm/√2), rows FL, FR, BL, BR, columns x, y.
ROTOR_XY = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])
RHO_SEA_LEVEL = 1.225  #: kg/m³


@dataclass(frozen=True)
class Airframe:
    """Constant parameters of one multirotor (SI units)."""

    mass: float  #: kg, unladen
    arm: float  #: m, centre to rotor axis
    rotor_radius: float  #: m
    inertia: tuple[float, float, float]  #: kg·m², principal Ixx, Iyy, Izz (body FLU)
    half_size: tuple[float, float, float]  #: m, collision box of the body (x, y, z)
    kf: float  #: N/(rad/s)², thrust coefficient per rotor
    km: float  #: N·m/(rad/s)², drag-torque coefficient per rotor
    omega_max: float  #: rad/s
    tau_motor: float  #: s
    max_thrust: float  #: N, all rotors at omega_max
    max_tilt: float  #: rad
    max_speed: float  #: m/s (inf when unlimited)
    max_climb: float  #: m/s
    max_descent: float  #: m/s
    max_yaw_rate: float  #: rad/s
    ceiling: float  #: m, absolute altitude ceiling (inf when none)
    drag_quad: float  #: N/(m/s)², ½ρ·Cd·A
    drag_lin: float  #: N/(m/s)


def airframe(f: DroneFeatures, rho: float = RHO_SEA_LEVEL) -> Airframe:
    """Derive an :class:`Airframe` from the original keys (and skyemu's optional ones).

    Sizes scale with mass like real airframes: arm = 0.195·m^(1/3) m (Holybro X500, 2 kg: 0.246 m; 14 kg:
    0.47 m), rotor radius = 0.67·arm, drag area Cd·A = 0.017·m^(2/3) m². ``kf`` is such that all rotors at
    ``propellerMaxRPM`` give ``maxThrust``: kf = T_max / (4·ω_max²).
    """
    m = f.unladenWeight
    arm = f.armLength if f.armLength is not None else 0.195 * m ** (1 / 3)
    radius = f.rotorRadius if f.rotorRadius is not None else 0.67 * arm
    omega_max = f.propellerMaxRPM * 2 * math.pi / 60
    t_max = f.max_thrust()
    kf = t_max / (N_ROTORS * omega_max**2)
    # Inertia: 60 % of the mass in a central box, 40 % in four motors at the rotor hubs.
    hx = hy = 0.35 * arm
    hz = 0.12 * arm
    m_body, m_motor = 0.6 * m, 0.1 * m
    a = arm / math.sqrt(2)
    ixx = m_body * (hy**2 + hz**2) / 3 + 4 * m_motor * a**2
    izz = m_body * (hx**2 + hy**2) / 3 + 4 * m_motor * arm**2
    cd_area = f.dragArea if f.dragArea is not None else 0.017 * m ** (2 / 3)
    return Airframe(
        mass=m,
        arm=arm,
        rotor_radius=radius,
        inertia=(ixx, ixx, izz),
        half_size=(hx, hy, hz),
        kf=kf,
        km=kf * f.torqueToThrust,
        omega_max=omega_max,
        tau_motor=f.motorTimeConstant,
        max_thrust=t_max,
        max_tilt=math.radians(f.maximumTiltAngle),
        max_speed=f.maxSpeedManufacturer if f.maxSpeedManufacturer is not None else math.inf,
        max_climb=min(f.maxClimbRate, f.maxSpeedManufacturer or math.inf),
        max_descent=min(f.maxDescentRate, f.maxSpeedManufacturer or math.inf),
        max_yaw_rate=math.radians(f.maxYawRate),
        ceiling=f.maxAltitude if f.maxAltitude is not None else math.inf,
        drag_quad=0.5 * rho * cd_area,
        drag_lin=f.linearDrag if f.linearDrag is not None else 0.01 * m,
    )


@dataclass(frozen=True)
class BatteryParams:
    """Battery and power-model constants of one vehicle.

    Electrical power: P = Σ_i T_i^{3/2} / √(2ρA) / η + P_avionics (momentum theory per rotor, A = πR²).
    """

    energy_j: float  #: J, capacity = maxBatteryCapacity · batteryVoltage
    start_soc: float  #: 0..1
    cutoff_soc: float  #: 0..1, motors stop at or below
    efficiency: float  #: η, dimensionless (calibrated: may exceed 1, see :func:`energy_report`)
    avionics_w: float  #: W
    induced_coef: float  #: 1/√(2ρA), (W per N^{3/2}) per rotor
    cells: int  #: series cells
    r_internal: float  #: Ω, whole pack
    v_nominal: float  #: V


def hover_ideal_power(af: Airframe, g: float, rho: float, mass: float | None = None) -> float:
    """Ideal induced hover power (momentum theory, all rotors), W, for ``mass`` (default unladen)."""
    t = (af.mass if mass is None else mass) * g / N_ROTORS
    return N_ROTORS * t**1.5 / math.sqrt(2 * rho * math.pi * af.rotor_radius**2)


def battery_params(f: DroneFeatures, af: Airframe, battery: Battery, g: float, rho: float) -> BatteryParams:
    """Battery constants; in ``calibrated`` mode η makes unladen hover last ``approxMaxFlightTime``."""
    energy_j = f.maxBatteryCapacity / 1000.0 * f.batteryVoltage * 3600.0
    p_ideal = hover_ideal_power(af, g, rho)
    if battery.model == "calibrated":
        p_hover = energy_j / (f.approxMaxFlightTime * 60.0)  # W, electrical, to last the declared time
        eta = p_ideal / (p_hover - f.avionicsPower)
    else:
        eta = battery.efficiency
    cells = max(1, round(f.batteryVoltage / battery.cellVoltage))
    return BatteryParams(
        energy_j=energy_j,
        start_soc=f.batteryStartPercentage / 100.0,
        cutoff_soc=battery.cutoffPercent / 100.0,
        efficiency=eta,
        avionics_w=f.avionicsPower,
        induced_coef=1.0 / math.sqrt(2 * rho * math.pi * af.rotor_radius**2),
        cells=cells,
        r_internal=battery.internalResistance * cells,
        v_nominal=f.batteryVoltage,
    )


@dataclass(frozen=True)
class EnergyReport:
    """How the declared endurance compares with physics."""

    hover_electrical_w: float  #: W needed to last approxMaxFlightTime
    hover_ideal_w: float  #: W, momentum theory
    implied_efficiency: float  #: ideal / (electrical − avionics)
    physical_endurance_min: float  #: min, at the physical efficiency of ``Battery.efficiency``


def energy_report(f: DroneFeatures, af: Airframe, battery: Battery, g: float, rho: float) -> EnergyReport:
    """Compare the declared endurance with what momentum theory gives (for warnings)."""
    energy_j = f.maxBatteryCapacity / 1000.0 * f.batteryVoltage * 3600.0
    p_el = energy_j / (f.approxMaxFlightTime * 60.0)
    p_ideal = hover_ideal_power(af, g, rho)
    p_phys = p_ideal / battery.efficiency + f.avionicsPower
    return EnergyReport(
        hover_electrical_w=p_el,
        hover_ideal_w=p_ideal,
        implied_efficiency=p_ideal / (p_el - f.avionicsPower) if p_el > f.avionicsPower else math.inf,
        physical_endurance_min=energy_j / p_phys / 60.0,
    )
