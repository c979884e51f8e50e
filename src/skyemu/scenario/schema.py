"""Typed scenario schema (pydantic v2).

Two layers live in one file format:

* the original system's ``{"players": [...]}`` entries, every key of paper Listing 2 and of the original's
  ``ObjectData`` (camelCase, original units: kg, N, m/s, degrees, minutes, mAh, V, %), with the original
  defaults for missing keys. Unlike the original, an explicit 0 is a value, not "use the default";
* skyemu's own sections: ``name``, ``duration``, ``seed``, ``physics``, ``battery``, ``world``, ``spawn``,
  ``outputs`` (SI units; positions are ENU metres, z up; angles in degrees).

Unknown keys are errors everywhere (``extra="forbid"``). Cross-field rules (thrust vs weight, pads that
exist, script names) are checked in :mod:`skyemu.scenario.checks`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, model_validator

from skyemu.net.config import Network  # the `network` section (skyemu.net.config)
from skyemu.scenario.interop import GeoOrigin, Mavlink  # world.geoOrigin, the `mavlink` section
from skyemu.scenario.limits import (
    MAX_LIST,
    MAX_PLAYERS,
    MAX_VEHICLES,
    TIME_S,
    Offset3,
    Percent,
    Pos2,
    Pos3,
    Seed,
    Speed,
    Time,
    Yaw,
    integer,
    quantity,
)  # fmt: skip
from skyemu.scenario.navigation import Navigation  # the `navigation` section (IMU, GNSS, baro, mag)

G = 9.81  #: standard gravity used for thrust checks, m/s²
PAD_THICKNESS = 0.08  #: m

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
PosF = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
# physical ranges (skyemu.scenario.limits.quantity: finite, range and unit in the error message)
Horizontal = quantity(0, 1e4, "m", lo_open=True)  #: a horizontal size
Tall = quantity(0, 1000, "m", lo_open=True)  #: a height of a building, object or city block
Ground = quantity(1, 2e6, "m")  #: a side of the ground
Rate = quantity(0, 1e5, "Hz", lo_open=True)  #: a stage rate
WindSpeed = quantity(-100, 100, "m/s")  #: a component of the mean wind
Payload = quantity(0, 1000, "kg")  #: a package mass
Endurance = quantity(0.1, 1440, "min")  #: hover endurance
Altitude = quantity(0, 1e5, "m", lo_open=True)  #: a ceiling
Thrust = quantity(0, 1e6, "N", lo_open=True)  #: total thrust
Size3 = tuple[Horizontal, Horizontal, Tall]  #: (sx, sy, height) of a box, m


class Strict(BaseModel):
    """Base: unknown keys are errors; values are validated on assignment too; no float is inf or NaN."""

    model_config = ConfigDict(
        extra="forbid", validate_assignment=True, populate_by_name=True, allow_inf_nan=False
    )


# --------------------------------------------------------------------------------------------- players
FrameName = Literal["quadX", "quadPlus", "hexX", "octX"]
RotorXY = quantity(-20, 20, "m")  #: rotor position component, body frame
InertiaDiag = quantity(1e-9, 1e4, "kg·m²")
InertiaTerm = quantity(-1e4, 1e4, "kg·m²")
InertiaRow = tuple[InertiaTerm, InertiaTerm, InertiaTerm]
Inertia = tuple[InertiaDiag, InertiaDiag, InertiaDiag] | tuple[InertiaRow, InertiaRow, InertiaRow]


class RotorLayout(Strict):
    """Explicit rotor layout: positions (x, y) m in the body frame (x forward, y left) and spin directions
    (+1 clockwise seen from above, −1 counter-clockwise), one entry per rotor (3–8 rotors)."""

    positions: list[tuple[RotorXY, RotorXY]] = Field(min_length=3, max_length=8)
    spin: list[Literal[-1, 1]] = Field(min_length=3, max_length=8)

    @model_validator(mode="after")
    def _same_length(self) -> RotorLayout:
        if len(self.positions) != len(self.spin):
            raise ValueError(
                f"positions ({len(self.positions)}) and spin ({len(self.spin)}) need one entry per rotor"
            )
        return self


class DroneBattery(Strict):
    """Per-drone battery block (every key optional; unset keys come from the original keys and the scenario's
    ``battery`` section)."""

    model: Literal["calibrated", "physical"] | None = None
    efficiency: Annotated[float, Field(gt=0, le=1)] | None = None  # drive-train (motor × ESC) efficiency
    capacity: quantity(1, 1e7, "mAh") | None = None  # mAh (default maxBatteryCapacity)
    voltage: quantity(0.5, 1000, "V") | None = None  # V nominal (default batteryVoltage)
    cells: Annotated[int, Field(ge=1, le=24)] | None = None  # series cells (default voltage / cellVoltage)
    cellVoltage: quantity(0.5, 10, "V") | None = None  # V nominal per cell
    internalResistance: quantity(0, 10, "Ω") | None = None  # Ω per cell
    cutoffPercent: Annotated[float, Field(ge=0, lt=100)] | None = None


class DroneFeatures(Strict):
    """``playerFeatures`` of a drone (original keys first, then skyemu's optional airframe keys)."""

    unladenWeight: quantity(0.005, 1000, "kg") = 15.0  # kg
    approxMaxFlightTime: Endurance = 20.0  # min, hover endurance the battery is calibrated to
    maxBatteryCapacity: quantity(1, 1e7, "mAh") = 3000.0  # mAh
    batteryVoltage: quantity(0.5, 1000, "V") = 11.1  # V, nominal pack voltage
    batteryStartPercentage: Percent = 100.0  # %
    maxAltitude: Altitude | None = None  # m, absolute ceiling and cruise altitude; None = no ceiling
    maxThrust: Thrust | None = None  # N, all rotors at max RPM; None = 2·m·g (original default)
    maxSpeedManufacturer: Speed | None = None  # m/s; None = no limit beyond physics
    maximumTiltAngle: quantity(0, 90, "deg", lo_open=True, hi_open=True) = 30.0  # deg
    propellerMaxRPM: quantity(100, 200_000, "rpm") = 7000.0  # rpm
    # --- skyemu airframe extensions (derived from the mass when omitted) ---
    armLength: quantity(0.01, 20, "m") | None = None  # m, centre to rotor axis
    rotorRadius: quantity(0.005, 10, "m") | None = None  # m
    motorTimeConstant: quantity(1e-4, 10, "s") = 0.04  # s, first-order rotor-speed lag
    torqueToThrust: quantity(1e-4, 1, "m") = 0.016  # m, rotor drag torque / thrust (Gazebo momentConstant)
    dragArea: quantity(0, 100, "m²") | None = None  # m², Cd·A for quadratic drag
    linearDrag: quantity(0, 1e4, "N/(m/s)") | None = None  # N/(m/s)
    avionicsPower: quantity(0, 1e5, "W") = 5.0  # W, constant electrical load besides the rotors
    maxClimbRate: Speed = 6.0  # m/s
    maxDescentRate: Speed = 4.0  # m/s
    maxYawRate: quantity(0, 3600, "deg/s", lo_open=True) = 90.0  # deg/s
    # --- skyemu airframe description (issue 10; all optional, see docs/physics.md) ---
    inertia: Inertia | None = None  # kg·m², [Ixx, Iyy, Izz] or a 3×3 matrix (body FLU)
    kF: quantity(1e-14, 1.0, "N/(rad/s)²", lo_open=False) | None = (
        None  # N/(rad/s)², thrust coefficient per rotor (then maxThrust = n·kF·ω_max²)
    )
    kM: quantity(1e-16, 1.0, "N·m/(rad/s)²") | None = (
        None  # N·m/(rad/s)², drag-torque coefficient per rotor (default kF·torqueToThrust)
    )
    frame: FrameName | RotorLayout = "quadX"
    motorTimeConstantDown: quantity(1e-4, 10, "s") | None = (
        None  # s, lag when the rotor slows down (default: the same)
    )
    dragAreaZ: quantity(0, 100, "m²") | None = (
        None  # m², Cd·A for vertical quadratic drag (default: dragArea)
    )
    rotorDrag: quantity(0, 10, "N/((rad/s)·(m/s))") | None = (
        None  # N/((rad/s)·(m/s)), in-plane rotor (H-force) drag per rotor
    )
    rotorDragZ: quantity(0, 10, "N/((rad/s)·(m/s))") | None = (
        None  # N/((rad/s)·(m/s)), axial rotor drag per rotor (default 0)
    )
    bladeSolidity: Annotated[float, Field(gt=0, lt=1)] = 0.08  # rotor solidity s (profile power)
    profileDragCoefficient: Annotated[float, Field(gt=0, lt=0.2)] = 0.015  # blade section δ
    inducedPowerFactor: Annotated[float, Field(ge=0, lt=1)] = 0.15  # k in P_i·(1 + k)
    battery: DroneBattery | None = None  # per-drone battery block (overrides the scenario's)

    def mass(self) -> float:
        """Unladen mass, kg."""
        return self.unladenWeight

    def max_thrust(self) -> float:
        """Total thrust at max rotor speed, N (original default 2·m·g)."""
        return self.maxThrust if self.maxThrust is not None else 2.0 * self.unladenWeight * G


class CarFeatures(Strict):
    """``playerFeatures`` of a car/truck (original car keys)."""

    weight: quantity(1, 1e5, "kg") = 1500.0  # kg
    motorForce: quantity(0, 1e6, "N·m", lo_open=True) = 1500.0  # N·m wheel torque
    brakeForce: quantity(0, 1e6, "N·m", lo_open=True) = 3000.0  # N·m
    maxSteerAngle: quantity(0, 90, "deg", lo_open=True, hi_open=True) = 30.0  # deg
    approxMaxDrivingTime: quantity(0.1, 1e5, "min") = 180.0  # min
    maxBatteryCapacity: quantity(1, 1e9, "mAh") = 3000.0  # mAh
    batteryVoltage: quantity(0.5, 1000, "V") = 11.1  # V
    batteryStartPercentage: Percent = 100.0  # %
    maxSpeedAllowed: Speed | None = None  # m/s
    # --- skyemu extensions (kinematic bicycle model, roof pad) ---
    wheelBase: quantity(0.1, 50, "m") = 4.0  # m
    roofPad: bool = False  # a drone pad on the roof (the fourth scenario's truck)
    roofPadSize: quantity(0.1, 20, "m") = 2.0  # m, side of the square roof pad


class LidarFeatures(Strict):
    """``lidarFeatures`` (original §1.4) plus optional noise."""

    scriptName: str = "LidarSensor"
    lidarRange: quantity(0.1, 10_000, "m") = 50.0  # m
    numRaysHorizontal: integer(1, 8192) = 360
    numRaysVertical: integer(1, 256) = 1
    verticalFOV: quantity(0, 180, "deg") = 0.0  # deg
    pointsPerSecond: quantity(0, 1e7, "rays/s", lo_open=True) = 1.0  # rays/s
    rangeNoise: quantity(0, 100, "m") = 0.0  # m, Gaussian sigma (skyemu)
    dropout: quantity(0, 1, hi_open=True) = 0.0  # probability a ray returns nothing (skyemu)
    # --- skyemu mounting and outputs ---
    mount: Literal["body", "level"] = "body"  # body-fixed, or levelled (gimbal: follows the heading only)
    offset: Offset3 = (0.0, 0.0, 0.0)  # m, sensor position in the vehicle frame (x forward, y left, z up)
    sectors: integer(1, 360) = 8  # nearest distance per sector around the heading
    logRate: quantity(0, 1000, "scans/s") = 1.0  # scans/s per vehicle written to lidar.parquet (0 = none)


class DepthCameraFeatures(Strict):
    """``depthCameraFeatures`` (original §1.5) plus mounting tilt."""

    scriptName: str = "DepthCamera"
    nearClipPlane: quantity(1e-3, 1e4, "m") = 0.3  # m
    farClipPlane: quantity(1e-3, 1e5, "m") = 200.0  # m
    fieldOfView: quantity(0, 180, "deg", lo_open=True, hi_open=True) = 60.0  # deg, vertical
    pixelWidth: integer(1, 4096) = 256
    pixelHeight: integer(1, 4096) = 256
    tiltDeg: quantity(-90, 90, "deg") = 0.0  # deg, nose-down positive (skyemu)
    mount: Literal["body", "level"] = "body"  # body-fixed, or levelled (gimbal: follows the heading only)
    offset: Offset3 = (0.0, 0.0, 0.0)  # m, camera position in the vehicle frame (x forward, y left, z up)

    @model_validator(mode="after")
    def _clip_order(self) -> DepthCameraFeatures:
        if self.farClipPlane <= self.nearClipPlane:
            raise ValueError(
                f"farClipPlane ({self.farClipPlane} m) must be greater than nearClipPlane "
                f"({self.nearClipPlane} m)"
            )
        return self


class CommunicationFeatures(Strict):
    """``communicationFeatures``: only the script name in the original."""

    scriptName: str = "DroneCommunication"


class TargetMove(Strict):
    """One step of a :class:`ScriptedTarget` behaviour (ENU metres, seconds).

    ``do`` selects the primitive: ``takeoff`` (climb ``height`` m above the start), ``goto`` (``pos``),
    ``land`` (on pad ``pad``, or at ``pos``), ``wait`` (``duration`` s). ``at`` delays the start of the step
    to that simulation time. ``speed`` caps the target speed of the step.
    """

    do: Literal["takeoff", "goto", "land", "wait"]
    at: Time | None = None
    pos: Pos3 | None = None
    height: quantity(0, 1e5, "m", lo_open=True) | None = None
    pad: str | None = None
    duration: Time | None = None
    speed: Speed | None = None
    yaw_deg: Yaw | None = None

    @model_validator(mode="after")
    def _needs(self) -> TargetMove:
        need = {"takeoff": ("height",), "goto": ("pos",), "wait": ("duration",)}.get(self.do, ())
        for key in need:
            if getattr(self, key) is None:
                raise ValueError(f"'{self.do}' needs '{key}'")
        if self.do == "land" and self.pad is None and self.pos is None:
            raise ValueError("'land' needs 'pad' or 'pos'")
        return self


class ScriptedTargetParams(Strict):
    """Parameters of ``ScriptedTarget``: the list of moves, done in order."""

    moves: list[TargetMove] = Field(min_length=1, max_length=MAX_LIST)
    loop: bool = False


class CircleTargetParams(Strict):
    """Parameters of ``CircleTarget``: a horizontal circle around the start point."""

    radius: quantity(0, 1e5, "m", lo_open=True) = 20.0  # m
    speed: Speed = 5.0  # m/s along the circle
    altitude: quantity(0, 1e5, "m", lo_open=True) = 20.0  # m above the start point
    center: Pos2 | None = None  # ENU x, y; default = start + (radius, 0)


class PlayerBase(Strict):
    """Keys shared by every original ``ObjectData`` entry: a template for a group of identical vehicles."""

    prefabName: str = "prefabDrone1CameraLidar"
    group: Annotated[str, Field(min_length=1, max_length=8, pattern=r"^[A-Za-z0-9_]+$")] = "A"
    addTargetGameObject: bool = True
    dynamicScripts: list[str] = Field(default_factory=list)
    algorithmScripts: list[str] = Field(default_factory=list)
    otherInternalScripts: list[str] = Field(default_factory=list)
    lidarFeatures: LidarFeatures | None = None
    depthCameraFeatures: DepthCameraFeatures | None = None
    communicationFeatures: CommunicationFeatures | None = None
    #: parameters of behaviours by name, each validated by the model the behaviour registers
    #: (:func:`skyemu.scenario.scripts.register_params`), e.g. ``{"ScriptedTarget": {"moves": [...]}}``
    behaviorParams: dict[str, dict[str, Any]] = Field(default_factory=dict)

    def has_lidar(self) -> bool:
        """The prefab carries a LiDAR holder and the entry configures it (original rule)."""
        return "Lidar" in self.prefabName and self.lidarFeatures is not None

    def has_depth_camera(self) -> bool:
        """The prefab carries a depth-camera holder and the entry configures it."""
        return "Camera" in self.prefabName and self.depthCameraFeatures is not None

    def scripts(self) -> list[str]:
        """Every script name of the entry, in file order (canonical spelling)."""
        return [*self.dynamicScripts, *self.algorithmScripts, *self.otherInternalScripts]


class DronePlayer(PlayerBase):
    """A drone group (``"type": "Drone"``, the default)."""

    type: Literal["Drone"] = "Drone"
    #: airframe preset (``skyemu.scenario.airframes``, e.g. "crazyflie2"): its values fill every
    #: playerFeatures key the entry does not set
    airframe: str | None = None
    playerFeatures: DroneFeatures = Field(default_factory=DroneFeatures)

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, data: Any) -> Any:
        """Fill ``playerFeatures`` keys the entry does not set from the ``airframe`` preset."""
        if not isinstance(data, dict) or data.get("airframe") is None:
            return data
        from skyemu.scenario.airframes import preset_features  # data only (JSON files)

        name = data["airframe"]
        feats = preset_features(name)  # ValueError naming the known presets
        own = data.get("playerFeatures") or {}
        if not isinstance(own, dict):
            return data
        return {**data, "playerFeatures": {**feats, **own}}


class CarPlayer(PlayerBase):
    """A car/truck group (``"type": "Car"``)."""

    prefabName: str = "prefabTruckBlue"
    type: Literal["Car"]
    playerFeatures: CarFeatures = Field(default_factory=CarFeatures)

    def has_lidar(self) -> bool:
        """The truck carries a LiDAR when configured (fourth scenario)."""
        return self.lidarFeatures is not None

    def has_depth_camera(self) -> bool:
        """Cars carry no depth camera."""
        return False


def _player_tag(value: object) -> str:
    if isinstance(value, dict):
        tag = value.get("type", "Drone")
        return tag if isinstance(tag, str) else repr(tag)
    return str(getattr(value, "type", "Drone"))


Player = Annotated[
    Annotated[DronePlayer, Tag("Drone")] | Annotated[CarPlayer, Tag("Car")],
    Discriminator(_player_tag),
]
#: Tags pydantic inserts into error locations for :data:`Player`; dropped when printing JSON paths.
PLAYER_TAGS = ("Drone", "Car")


# ----------------------------------------------------------------------------------------------- world
class Building(Strict):
    """A box building standing on the ground: ``center`` (x, y) m, ``size`` (sx, sy, height) m."""

    name: str | None = None
    center: Pos2
    size: tuple[Horizontal, Horizontal, Tall]
    yaw_deg: Yaw = 0.0


class Tree(Strict):
    """A tree: trunk cylinder plus spherical crown, at ``pos`` (x, y)."""

    pos: Pos2
    height: quantity(0, 200, "m", lo_open=True) = 8.0  # m, top of the crown
    crownRadius: quantity(0, 100, "m", lo_open=True) = 2.5  # m
    trunkRadius: quantity(0, 20, "m", lo_open=True) = 0.25  # m


class Pad(Strict):
    """A landing pad lying on a surface: ``pos`` is the centre of its base (ENU m; z > 0 on roofs).

    The pad is :data:`PAD_THICKNESS` m thick, so its top surface is at ``pos`` z + that.
    """

    name: Annotated[str, Field(min_length=1)]
    kind: Literal["hub", "pickup", "customer", "truck", "recharge"] = "hub"
    pos: Pos3
    yaw_deg: Yaw = 0.0
    size: quantity(0, 1000, "m", lo_open=True) = 3.0  # m, side of the square pad


class BaseStation(Strict):
    """A base station mast standing at ``pos``; its antenna is at the top (:meth:`antenna_pos`)."""

    name: Annotated[str, Field(min_length=1)]
    pos: Pos3  # ENU m, foot of the mast
    mastHeight: quantity(0, 1000, "m", lo_open=True) = 15.0  # m

    def antenna_pos(self) -> Vec3:
        """Antenna position: top of the mast, ENU m."""
        return (self.pos[0], self.pos[1], self.pos[2] + self.mastHeight)


class StaticObject(Strict):
    """A static obstacle (bench, parked car, kiosk…): a box at ``pos`` (centre of its base)."""

    name: str | None = None
    kind: Literal["box", "bench", "car", "cylinder"] = "box"
    pos: Pos3
    size: Size3 = (1.0, 1.0, 1.0)  # m (sx, sy, height); cylinder: (diameter, -, height)
    yaw_deg: Yaw = 0.0


class City(Strict):
    """A seeded procedural city: a grid of blocks with buildings of random height, streets and trees."""

    seed: Seed = 0
    blocksX: integer(1, 200) = 4
    blocksY: integer(1, 200) = 4
    blockSize: quantity(1, 10_000, "m") = 60.0  # m
    streetWidth: quantity(1, 1000, "m") = 15.0  # m
    buildingsPerBlock: integer(0, 16) = 4  # a side of k×k lots: 1, 4, 9 or 16
    minHeight: Tall = 6.0  # m
    maxHeight: Tall = 40.0  # m
    treeSpacing: quantity(0, 10_000, "m") = 20.0  # m along streets; 0 = no trees (else ≥ 1 m)
    origin: Pos2 = (0.0, 0.0)  # m, south-west corner

    @model_validator(mode="after")
    def _heights(self) -> City:
        if self.maxHeight < self.minHeight:
            raise ValueError(f"maxHeight ({self.maxHeight}) must be >= minHeight ({self.minHeight})")
        if self.buildingsPerBlock not in (0, 1, 4, 9, 16):
            raise ValueError("buildingsPerBlock must be 0, 1, 4, 9 or 16 (a k×k grid of lots)")
        if 0 < self.treeSpacing < 1:
            raise ValueError(f"treeSpacing must be 0 (no trees) or ≥ 1 m (got {self.treeSpacing:g})")
        city_work(self)  # raises when the city would be larger than a run can hold
        return self


def city_work(city: City) -> None:
    """Raise ``ValueError`` when ``city`` would generate more buildings or trees than a run can hold
    (:data:`~skyemu.scenario.limits.MAX_CITY_BUILDINGS`, :data:`~skyemu.scenario.limits.MAX_CITY_TREES`) or
    reach outside the world's coordinate range."""
    from skyemu.scenario.limits import COORD_M, MAX_CITY_BUILDINGS, MAX_CITY_TREES

    n_bld = city.blocksX * city.blocksY * city.buildingsPerBlock
    if n_bld > MAX_CITY_BUILDINGS:
        raise ValueError(
            f"the city would have {n_bld} buildings (blocksX × blocksY × buildingsPerBlock); at most "
            f"{MAX_CITY_BUILDINGS}: use fewer blocks or lots"
        )
    pitch = city.blockSize + city.streetWidth
    ex, ey = city.blocksX * pitch + city.streetWidth, city.blocksY * pitch + city.streetWidth
    far = max(abs(city.origin[0]), abs(city.origin[0] + ex), abs(city.origin[1]), abs(city.origin[1] + ey))
    if far > COORD_M:
        raise ValueError(f"the city reaches {far:g} m from the origin; keep it within ±{COORD_M:g} m")
    if city.treeSpacing > 0:
        n_trees = 2 * ((city.blocksX + 1) * ey + (city.blocksY + 1) * ex) / city.treeSpacing
        if n_trees > MAX_CITY_TREES:
            raise ValueError(
                f"treeSpacing {city.treeSpacing:g} m would plant about {n_trees:.0f} trees; at most "
                f"{MAX_CITY_TREES}: increase treeSpacing or set it to 0"
            )


class World(Strict):
    """The static world: ground, buildings, trees, pads, base stations, objects, optional city."""

    size: tuple[Ground, Ground] = (200.0, 200.0)  # m, ground extent
    origin: Pos2 = (0.0, 0.0)  # m, south-west corner of the ground
    geoOrigin: GeoOrigin = Field(default_factory=GeoOrigin)  # WGS84 lat/lon/alt of ENU (0, 0, 0)
    buildings: list[Building] = Field(default_factory=list, max_length=MAX_LIST)
    trees: list[Tree] = Field(default_factory=list, max_length=MAX_LIST)
    pads: list[Pad] = Field(default_factory=list, max_length=MAX_LIST)
    baseStations: list[BaseStation] = Field(default_factory=list, max_length=MAX_LIST)
    objects: list[StaticObject] = Field(default_factory=list, max_length=MAX_LIST)
    city: City | None = None


# ------------------------------------------------------------------------------------- other sections
class Turbulence(Strict):
    """Gauss–Markov (first-order, Dryden-like) wind gusts per vehicle."""

    intensity: quantity(0, 50, "m/s") = 0.0  # m/s, standard deviation per axis
    timeScale: quantity(0.01, 1e4, "s") = 2.0  # s, correlation time


class Wind(Strict):
    """Constant wind plus optional turbulence, ENU m/s."""

    velocity: tuple[WindSpeed, WindSpeed, WindSpeed] = (0.0, 0.0, 0.0)
    turbulence: Turbulence = Field(default_factory=Turbulence)


class Physics(Strict):
    """Time steps and rates. Rates must divide the physics rate."""

    timestep: quantity(1e-4, 0.02, "s") = 0.004  # s (250 Hz); ≥ 0.1 ms: finer steps are work, not accuracy
    controlRate: Rate = 250.0  # Hz
    behaviorRate: Rate = 50.0  # Hz
    telemetryRate: Rate = 10.0  # Hz
    gravity: quantity(0, 100, "m/s²", lo_open=True) = 9.81  # m/s² (Earth 9.81, Jupiter 24.8)
    airDensity: quantity(0, 100, "kg/m³", lo_open=True) = 1.225  # kg/m³ (Venus surface 65)
    groundEffect: bool = False
    wind: Wind = Field(default_factory=Wind)


class Battery(Strict):
    """Battery model choice.

    ``calibrated`` (default) keeps the user's declared endurance: the rotor-power efficiency is calibrated
    so that hover at unladen weight lasts ``approxMaxFlightTime``. ``physical`` uses ``efficiency`` (figure
    of merit × motor × ESC) instead, so endurance follows from physics.
    """

    model: Literal["calibrated", "physical"] = "calibrated"
    efficiency: quantity(0.01, 1) = 0.6
    cutoffPercent: quantity(0, 100, "%", hi_open=True) = 1.0
    internalResistance: quantity(0, 100, "Ω") = 0.015  # Ω per cell
    cellVoltage: quantity(0.1, 10, "V") = 3.7  # V nominal per cell
    #: the declared endurance is known to be unphysical and kept on purpose: no endurance warning
    acknowledgeEndurance: bool = False


class SpawnGroup(Strict):
    """Which group starts on which pads, and how many (the original's Inspector settings)."""

    group: str
    pads: list[str] = Field(min_length=1, max_length=MAX_LIST)
    count: integer(0, MAX_VEHICLES, "vehicles") | None = None  # default: one per pad


class Outputs(Strict):
    """Where and what the run writes."""

    dir: str = "runs"
    flushInterval: quantity(0.01, 5.0, "s") = 5.0  # s of simulated time per row group
    plots: bool = True


#: behaviour names that make a drone a logistics (mission) drone; the world then gets package bodies
MISSION_SCRIPTS = (
    "DroneInternalLogistics", "DroneInternalLogistics2", "DroneRouthPlanning", "DroneCurrentState",
    "DronePathPlanning",
)  # fmt: skip


class FixedMission(Strict):
    """A scripted mission of the ``logistics`` section (besides the generated ones)."""

    at: Time = 0.0  # s, arrival time at the logistics centre
    pickup: str  # pickup pad name
    customer: str  # customer pad name
    packageWeight: Payload = 1.0  # kg
    priority: Annotated[int, Field(ge=0, le=2)] = 0
    vehicle: str | None = None  # only this drone may take it (default: the assignment policy decides)
    viaTruck: str | None = None  # a car with a roof pad: after pick-up, land on it, ride, then deliver


class Logistics(Strict):
    """The logistics centre (original ``LogisticCenter`` Inspector settings plus skyemu's queue and policy).

    Missions arrive every ``missionInterval`` s from ``firstMissionAt`` for the whole run (0 = a new mission
    whenever a drone is free and the queue is empty), wait in a queue ordered by priority then arrival, and
    go to a free drone chosen by ``policy``.
    """

    enabled: bool = True
    firstMissionAt: Time = 5.0  # s (the original waits 5 s)
    missionInterval: Time | tuple[Time, Time] = 5.0  # s; [low, high] with intervalDistribution
    intervalDistribution: Literal["fixed", "uniform", "exponential"] = "fixed"
    randomPickupAndDelivery: bool = False  # False: pads in name order (first unused); True: random unused
    policy: Literal["first-free", "nearest", "battery-aware"] = "first-free"
    packageWeight: tuple[Payload, Payload] = (0.1, 5.0)  # kg, uniform
    priorities: list[Annotated[int, Field(ge=0, le=2)]] = Field(default_factory=lambda: [0, 1, 2])
    maxVelocity: Speed = 19.0  # m/s (the original's setDroneSpeed)
    maxMissions: integer(0, 10**9) | None = None  # generated missions in total; None = no limit
    maxQueue: integer(1, 10**6) = 100  # generation pauses while this many missions wait
    pickupPads: list[str] | None = None  # default: every pad of kind pickup
    customerPads: list[str] | None = None  # default: every pad of kind customer
    packagePool: Annotated[int, Field(ge=1, le=1000)] | None = None  # package bodies; default 3 per drone
    packageSize: Annotated[float, Field(gt=0.05, le=1.0)] = 0.3  # m, cube side
    statusInterval: quantity(0.01, TIME_S, "s") = 5.0  # s between drone status reports
    minBatteryPercent: Percent = 25.0  # battery-aware: reserve at the end
    missions: list[FixedMission] = Field(default_factory=list, max_length=MAX_LIST)

    @model_validator(mode="after")
    def _interval(self) -> Logistics:
        iv = self.missionInterval
        if self.intervalDistribution == "uniform" and not isinstance(iv, tuple):
            raise ValueError('intervalDistribution "uniform" needs missionInterval [low, high] (s)')
        if self.intervalDistribution != "uniform" and isinstance(iv, tuple):
            raise ValueError('missionInterval [low, high] needs intervalDistribution "uniform"')
        if isinstance(iv, tuple) and iv[1] < iv[0]:
            raise ValueError(f"missionInterval: high ({iv[1]}) must be >= low ({iv[0]})")
        if self.packageWeight[1] < self.packageWeight[0]:
            raise ValueError("packageWeight: [min, max] with max >= min (kg)")
        if not self.priorities:
            raise ValueError("priorities: give at least one of 0, 1, 2")
        return self


class Scenario(Strict):
    """A whole scenario file."""

    name: Annotated[str, Field(min_length=1, max_length=200)] = "scenario"
    duration: quantity(0, TIME_S, "s", lo_open=True) = 60.0  # s of simulated time
    seed: Seed = 0
    players: list[Player] = Field(min_length=1, max_length=MAX_PLAYERS)
    physics: Physics = Field(default_factory=Physics)
    battery: Battery = Field(default_factory=Battery)
    world: World | None = None
    spawn: list[SpawnGroup] | None = None
    outputs: Outputs = Field(default_factory=Outputs)
    network: Network | None = None  # None: no network unless `skyemu run --network sim`
    logistics: Logistics | None = None  # None: defaults when a drone runs a mission behaviour
    mavlink: Mavlink | None = None  # None: no MAVLink unless `skyemu run --mavlink`
    navigation: Navigation | None = None  # None: navigation sensors only with MAVLink (defaults)
