"""Compile a resolved :class:`~skyemu.scenario.Scenario` into a :class:`WorldModel` (MuJoCo via ``MjSpec``).

Body layout (relied upon by :mod:`skyemu.sim.state` for zero-copy views): the world body holds every static
geom (ground, buildings, trees, pads, masts, objects); then one free body per drone, in fleet order, so
drone i's free joint occupies ``qpos[7i:7i+7]`` and ``qvel[6i:6i+6]``; then one mocap body per car (with
an optional roof pad); then the logistics package pool: free bodies, parked (no contacts, gravity compensated)
until a mission places one on a pickup pad. Each drone has one inactive ``carry`` weld (attach = point its
second body at the package, set its relative pose, toggle ``data.eq_active``) and, if any car has a roof pad,
one inactive ``ride`` weld retargeted the same way to the truck it lands on.

Contact bits: drones contype 1 / conaffinity 1; everything static and cars conaffinity 3; packages contype 2 /
conaffinity 2, so packages rest on the ground, pads, roofs and trucks but never touch drones (a drone lands on
a pad over its package, as the original's gripper).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from enum import IntEnum

import mujoco
import numpy as np

from skyemu.model.airframe import Airframe, BatteryParams, airframe, battery_params
from skyemu.model.cache import cached_compile
from skyemu.scenario.city import Street, generate_city
from skyemu.scenario.fleet import VehicleSpec, fleet
from skyemu.scenario.schema import (
    MISSION_SCRIPTS,
    PAD_THICKNESS,
    Building,
    CarPlayer,
    DronePlayer,
    Scenario,
    Tree,
)

_BOX = mujoco.mjtGeom.mjGEOM_BOX
_CYL = mujoco.mjtGeom.mjGEOM_CYLINDER
_SPH = mujoco.mjtGeom.mjGEOM_SPHERE
_PLANE = mujoco.mjtGeom.mjGEOM_PLANE

PAD_RGBA = {
    "hub": (0.15, 0.35, 0.95, 1.0),  # blue start pads
    "pickup": (1.0, 0.55, 0.05, 1.0),  # orange package pads
    "customer": (0.9, 0.1, 0.1, 1.0),  # red customer pads
    "truck": (0.8, 0.1, 0.1, 1.0),
    "recharge": (0.1, 0.8, 0.2, 1.0),
}


class GeomKind(IntEnum):
    """What a MuJoCo geom stands for (``WorldModel.geom_kind``)."""

    GROUND = 0
    BUILDING = 1
    TREE = 2
    PAD = 3
    MAST = 4
    OBJECT = 5
    DRONE = 6
    CAR = 7
    PACKAGE = 8


#: geom groups (MuJoCo ``geomgroup``) used to filter ray casts and drawing.
GROUP_STATIC, GROUP_PAD, GROUP_VEHICLE = 0, 1, 2


@dataclass(frozen=True)
class PadInfo:
    """A compiled pad: top surface centre ``top_w`` (ENU m), kind, geom id."""

    name: str
    kind: str
    top_w: tuple[float, float, float]
    yaw_deg: float
    size: float
    geom: int


@dataclass(frozen=True)
class PackageInfo:
    """A package body of the logistics pool: ids into the MuJoCo model and its parking spot."""

    index: int
    body: int
    geom: int
    qpos_adr: int  #: start of its free joint in ``qpos`` (7 values)
    qvel_adr: int  #: start in ``qvel`` (6 values)
    park_w: tuple[float, float, float]
    size: float  #: m, cube side


@dataclass(frozen=True)
class CarPadInfo:
    """A drone pad on a car's roof: ``offset_b`` of its top centre in the car body frame (m), geom id."""

    car: int  #: vehicle index of the car
    body: int
    geom: int
    offset_b: tuple[float, float, float]
    size: float


@dataclass
class WorldModel:
    """Everything constant about a run: the MuJoCo model and per-vehicle parameters.

    Attributes:
        mj: the compiled ``MjModel``.
        vehicles: fleet, drones first (index i < n_drones is drone i), then cars.
        airframes, batteries: per drone (length ``n_drones``).
        geom_kind: (ngeom,) :class:`GeomKind` codes; geom_vehicle: (ngeom,) vehicle index or −1.
        pads: by name. buildings, trees, streets: the expanded static world (for channel LoS, drawing).
        drone_body0: body id of drone 0 (drone i is ``drone_body0 + i``).
    """

    scenario: Scenario
    mj: mujoco.MjModel
    vehicles: list[VehicleSpec]
    n_drones: int
    airframes: list[Airframe]
    batteries: list[BatteryParams]
    geom_kind: np.ndarray
    geom_vehicle: np.ndarray
    pads: dict[str, PadInfo]
    buildings: list[Building]
    trees: list[Tree]
    streets: list[Street]
    drone_body0: int
    car_mocap0: int
    spawn_pos_w: np.ndarray  #: (N, 3) body origin at start, m
    spawn_yaw: np.ndarray  #: (N,) rad
    base_stations: list = field(default_factory=list)
    packages: list[PackageInfo] = field(default_factory=list)  #: logistics package pool
    car_pads: dict[int, CarPadInfo] = field(default_factory=dict)  #: car vehicle index -> roof pad
    car_bodies: list[int] = field(default_factory=list)  #: body id per car (car k = vehicle n_drones + k)
    #: per drone: equality id of its (inactive) weld to the package it carries; body 2 is retargeted on attach
    carry_weld: tuple[int, ...] = ()
    #: per drone: equality id of its (inactive) weld to the roof-pad car it rides; body 2 retargeted on board
    ride_weld: tuple[int, ...] = ()

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return len(self.vehicles)

    @property
    def names(self) -> list[str]:
        """Vehicle names in state order."""
        return [v.name for v in self.vehicles]

    def player(self, i: int) -> DronePlayer | CarPlayer:
        """The player template of vehicle ``i``."""
        return self.scenario.players[self.vehicles[i].player]

    # ---- constant parameter matrices of the compiled kernels (columns: skyemu.model.arrays)
    @functools.cached_property
    def P(self) -> np.ndarray:
        """(D, N_AIRFRAME) airframe constants (:func:`~skyemu.model.arrays.airframe_matrix`)."""
        from skyemu.model.arrays import airframe_matrix

        return airframe_matrix(self.airframes)

    @functools.cached_property
    def B(self) -> np.ndarray:
        """(D, N_BATTERY) battery constants (:func:`~skyemu.model.arrays.battery_matrix`)."""
        from skyemu.model.arrays import battery_matrix

        return battery_matrix(self.batteries)


def compile_world(scn: Scenario) -> WorldModel:
    """Build the MuJoCo model of a resolved scenario and the constant per-vehicle parameters.

    Large worlds (≥ :data:`skyemu.model.cache.MIN_BODIES` bodies) come from the compiled-world cache when the
    same scenario was compiled before by the same code (:mod:`skyemu.model.cache`)."""
    assert scn.world is not None and scn.spawn is not None, "resolve the scenario first (skyemu.load)"
    vehicles = fleet(scn)
    n_drones = sum(v.kind == "drone" for v in vehicles)
    n_bodies = len(vehicles) + _package_pool(scn, n_drones)
    return cached_compile(scn, n_bodies, lambda: _compile(scn))


def _compile(scn: Scenario) -> WorldModel:
    """:func:`compile_world` without the cache."""
    w = scn.world
    ph = scn.physics
    spec = mujoco.MjSpec()
    spec.modelname = scn.name
    spec.option.timestep = ph.timestep
    spec.option.gravity = [0.0, 0.0, -ph.gravity]
    # Island sleeping (MuJoCo ≥ 3.4): static geoms' poses are computed once instead of every step, and
    # resting bodies (parked drones, packages) leave the pipeline and their contacts vanish until something
    # wakes them (a non-zero wrench, a qpos write, an awake contact, an active weld). See docs/performance.md.
    spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    spec.stat.extent = max(w.size)
    kinds: list[int] = []
    owners: list[int] = []

    def geom(body: mujoco.MjsBody, kind: GeomKind, owner: int = -1, **kw: object) -> mujoco.MjsGeom:
        g = body.add_geom(**kw)
        if kind not in (GeomKind.DRONE, GeomKind.PACKAGE):
            g.conaffinity = 3  # packages (contype 2) rest on everything but drones
        kinds.append(int(kind))
        owners.append(owner)
        return g

    wb = spec.worldbody
    cx, cy = w.origin[0] + w.size[0] / 2, w.origin[1] + w.size[1] / 2
    geom(
        wb,
        GeomKind.GROUND,
        name="ground",
        type=_PLANE,
        size=[w.size[0] / 2, w.size[1] / 2, 0.1],
        pos=[cx, cy, 0.0],
        rgba=[0.35, 0.45, 0.3, 1.0],
        group=GROUP_STATIC,
    )
    buildings = list(w.buildings)
    trees = list(w.trees)
    streets: list[Street] = []
    if w.city is not None:
        layout = generate_city(w.city)
        buildings += layout.buildings
        trees += layout.trees
        streets = layout.streets
    for k, b in enumerate(buildings):
        geom(
            wb,
            GeomKind.BUILDING,
            name=b.name or f"building{k}",
            type=_BOX,
            size=[b.size[0] / 2, b.size[1] / 2, b.size[2] / 2],
            pos=[b.center[0], b.center[1], b.size[2] / 2],
            quat=_yaw_quat(math.radians(b.yaw_deg)),
            rgba=[0.62, 0.6, 0.58, 1.0],
            group=GROUP_STATIC,
        )
    for k, t in enumerate(trees):
        trunk_h = max(t.height - 1.6 * t.crownRadius, 0.5)
        geom(
            wb,
            GeomKind.TREE,
            name=f"tree{k}_trunk",
            type=_CYL,
            size=[t.trunkRadius, trunk_h / 2, 0],
            pos=[t.pos[0], t.pos[1], trunk_h / 2],
            rgba=[0.4, 0.26, 0.13, 1.0],
            group=GROUP_STATIC,
        )
        geom(
            wb,
            GeomKind.TREE,
            name=f"tree{k}_crown",
            type=_SPH,
            size=[t.crownRadius, 0, 0],
            pos=[t.pos[0], t.pos[1], t.height - t.crownRadius],
            rgba=[0.15, 0.5, 0.15, 1.0],
            group=GROUP_STATIC,
        )
    pad_geoms: dict[str, int] = {}
    for p in w.pads:
        pad_geoms[p.name] = len(kinds)
        geom(
            wb,
            GeomKind.PAD,
            name=f"pad_{p.name}",
            type=_BOX,
            size=[p.size / 2, p.size / 2, PAD_THICKNESS / 2],
            pos=[p.pos[0], p.pos[1], p.pos[2] + PAD_THICKNESS / 2],
            quat=_yaw_quat(math.radians(p.yaw_deg)),
            rgba=list(PAD_RGBA[p.kind]),
            group=GROUP_PAD,
        )
    for bs in w.baseStations:
        geom(
            wb,
            GeomKind.MAST,
            name=f"mast_{bs.name}",
            type=_CYL,
            size=[0.3, bs.mastHeight / 2, 0],
            pos=[bs.pos[0], bs.pos[1], bs.pos[2] + bs.mastHeight / 2],
            rgba=[0.7, 0.7, 0.75, 1.0],
            group=GROUP_STATIC,
        )
    for k, o in enumerate(w.objects):
        typ = _CYL if o.kind == "cylinder" else _BOX
        size = (
            [o.size[0] / 2, o.size[2] / 2, 0]
            if typ == _CYL
            else [o.size[0] / 2, o.size[1] / 2, o.size[2] / 2]
        )
        geom(
            wb,
            GeomKind.OBJECT,
            name=o.name or f"object{k}",
            type=typ,
            size=size,
            pos=[o.pos[0], o.pos[1], o.pos[2] + o.size[2] / 2],
            quat=_yaw_quat(math.radians(o.yaw_deg)),
            rgba=[0.5, 0.4, 0.3, 1.0],
            group=GROUP_STATIC,
        )

    vehicles = sorted(fleet(scn), key=lambda v: v.kind != "drone")  # drones first, stable
    n_drones = sum(v.kind == "drone" for v in vehicles)
    pad_top = {p.name: p.pos[2] + PAD_THICKNESS for p in w.pads}
    airframes: list[Airframe] = []
    batteries: list[BatteryParams] = []
    spawn = np.zeros((len(vehicles), 3))
    spawn_yaw = np.zeros(len(vehicles))
    for i, v in enumerate(vehicles):
        spawn_yaw[i] = math.radians(v.yaw_deg)
        player = scn.players[v.player]
        if isinstance(player, DronePlayer):
            af = airframe(player.playerFeatures, ph.airDensity)
            airframes.append(af)
            batteries.append(
                battery_params(player.playerFeatures, af, scn.battery, ph.gravity, ph.airDensity)
            )
            spawn[i] = (v.pos_w[0], v.pos_w[1], pad_top[v.pad] + af.half_size[2] + 0.002)
            _add_drone(spec, geom, i, v, af, spawn[i], spawn_yaw[i])
        else:
            assert isinstance(player, CarPlayer)
            spawn[i] = (v.pos_w[0], v.pos_w[1], pad_top[v.pad] - PAD_THICKNESS)
            _add_car(spec, geom, i, v, spawn[i], spawn_yaw[i], player)
    n_pkg = _package_pool(scn, n_drones)
    pkg_size = scn.logistics.packageSize if scn.logistics is not None else 0.3
    for k in range(n_pkg):
        _add_package(spec, geom, k, _park_pos(w.origin, k), pkg_size)
    roof = [
        i for i, v in enumerate(vehicles) if v.kind == "car" and scn.players[v.player].playerFeatures.roofPad
    ]
    drone_names = [v.name for v in vehicles[:n_drones]]
    _add_drone_welds(spec, drone_names, "carry", "package0" if n_pkg else None)
    _add_drone_welds(spec, drone_names, "ride", vehicles[roof[0]].name if roof else None)
    _size_memory(spec, n_drones, len(vehicles) - n_drones, n_pkg, len(kinds))
    mj = spec.compile()
    assert mj.ngeom == len(kinds)
    pads = {
        p.name: PadInfo(
            p.name, p.kind, (p.pos[0], p.pos[1], pad_top[p.name]), p.yaw_deg, p.size, pad_geoms[p.name]
        )
        for p in w.pads
    }
    drone_body0 = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, vehicles[0].name) if n_drones else -1
    car_mocap0 = (
        int(mj.body_mocapid[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, vehicles[n_drones].name)])
        if len(vehicles) > n_drones
        else -1
    )
    eq = lambda name: mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_EQUALITY, name)  # noqa: E731
    carry_weld = tuple(eq(f"carry_{dn}") for dn in drone_names) if n_pkg else ()
    ride_weld = tuple(eq(f"ride_{dn}") for dn in drone_names) if roof else ()
    packages = []
    for k in range(n_pkg):
        b = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, f"package{k}")
        jnt = mj.body_jntadr[b]
        packages.append(
            PackageInfo(
                index=k,
                body=b,
                geom=int(mj.body_geomadr[b]),
                qpos_adr=int(mj.jnt_qposadr[jnt]),
                qvel_adr=int(mj.jnt_dofadr[jnt]),
                park_w=_park_pos(w.origin, k),
                size=pkg_size,
            )
        )
    car_bodies = [mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, v.name) for v in vehicles[n_drones:]]
    car_pads: dict[int, CarPadInfo] = {}
    for i in roof:
        player = scn.players[vehicles[i].player]
        size = player.playerFeatures.roofPadSize
        car_pads[i] = CarPadInfo(
            car=i,
            body=car_bodies[i - n_drones],
            geom=mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_GEOM, f"{vehicles[i].name}_roofpad"),
            offset_b=ROOF_PAD_OFFSET,
            size=size,
        )
    return WorldModel(
        scenario=scn,
        mj=mj,
        vehicles=vehicles,
        n_drones=n_drones,
        airframes=airframes,
        batteries=batteries,
        geom_kind=np.asarray(kinds, dtype=np.int8),
        geom_vehicle=np.asarray(owners, dtype=np.int32),
        pads=pads,
        buildings=buildings,
        trees=trees,
        streets=streets,
        drone_body0=drone_body0,
        car_mocap0=car_mocap0,
        spawn_pos_w=spawn,
        spawn_yaw=spawn_yaw,
        base_stations=list(w.baseStations),
        packages=packages,
        car_pads=car_pads,
        car_bodies=car_bodies,
        carry_weld=carry_weld,
        ride_weld=ride_weld,
    )


def _add_drone(
    spec: mujoco.MjSpec, geom, i: int, v: VehicleSpec, af: Airframe, pos: np.ndarray, yaw: float
) -> None:
    """A free body with explicit mass/inertia, a collision box and four rotor discs."""
    body = spec.worldbody.add_body(name=v.name, pos=pos.tolist(), quat=_yaw_quat(yaw))
    body.mass = af.mass
    if af.inertia_full is not None:
        f = af.inertia_full
        body.fullinertia = [f[0][0], f[1][1], f[2][2], f[0][1], f[0][2], f[1][2]]
    else:
        body.inertia = list(af.inertia)
    body.ipos = [0.0, 0.0, 0.0]
    body.explicitinertial = True
    body.add_freejoint(name=f"{v.name}_free")
    hx, hy, hz = af.half_size
    geom(
        body,
        GeomKind.DRONE,
        i,
        name=f"{v.name}_body",
        type=_BOX,
        size=[hx, hy, hz],
        mass=0,
        rgba=[0.15, 0.15, 0.18, 1.0],
        group=GROUP_VEHICLE,
    )
    for k, (rx, ry) in enumerate(af.rotors()[0]):
        geom(
            body,
            GeomKind.DRONE,
            i,
            name=f"{v.name}_rotor{k}",
            type=_CYL,
            size=[af.rotor_radius, 0.015 * af.arm + 0.005, 0],
            pos=[float(rx), float(ry), hz * 0.6],
            mass=0,
            rgba=[0.8, 0.8, 0.85, 0.6],
            group=GROUP_VEHICLE,
        )


CAR_HALF = (3.0, 1.2, 1.1)  #: m, half sizes of a car's box (its base 0.1 m above the road)
#: m, top centre of the roof pad in the car frame (x forward): 1.5 m behind the centre, as the original
ROOF_PAD_OFFSET = (-1.5, 0.0, 0.1 + 2 * CAR_HALF[2] + PAD_THICKNESS)


def _add_car(
    spec: mujoco.MjSpec, geom, i: int, v: VehicleSpec, pos: np.ndarray, yaw: float, player: CarPlayer
) -> None:
    """A kinematic (mocap) box body for a car/truck, its base at ``pos``, x forward; optional roof pad."""
    body = spec.worldbody.add_body(name=v.name, pos=pos.tolist(), quat=_yaw_quat(yaw), mocap=True)
    hx, hy, hz = CAR_HALF
    geom(
        body,
        GeomKind.CAR,
        i,
        name=f"{v.name}_body",
        type=_BOX,
        size=[hx, hy, hz],
        pos=[0, 0, 0.1 + hz],
        rgba=[0.1, 0.25, 0.8, 1.0],
        group=GROUP_VEHICLE,
    )
    f = player.playerFeatures
    if f.roofPad:
        ox, oy, oz = ROOF_PAD_OFFSET
        geom(
            body,
            GeomKind.PAD,
            i,
            name=f"{v.name}_roofpad",
            type=_BOX,
            size=[f.roofPadSize / 2, f.roofPadSize / 2, PAD_THICKNESS / 2],
            pos=[ox, oy, oz - PAD_THICKNESS / 2],
            rgba=list(PAD_RGBA["truck"]),
            group=GROUP_PAD,
        )


def _add_drone_welds(spec: mujoco.MjSpec, drone_names: list[str], role: str, body2: str | None) -> None:
    """One inactive weld ``{role}_{drone}`` per drone, to ``body2`` (retargeted at run time); none if None.

    One weld per drone instead of one per (drone, package) or (drone, car) pair keeps the model linear in the
    fleet (a 2000-drone pool of 6000 packages was 12 M equalities)."""
    if body2 is None:
        return
    for dn in drone_names:
        spec.add_equality(
            name=f"{role}_{dn}",
            type=mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1=dn,
            name2=body2,
            active=False,
            solref=[0.01, 1.0],
        )


#: MuJoCo arena budget (bytes) = ARENA_BASE + ARENA_PER_BODY·nbody + ARENA_PER_BODY2·nbody², see _size_memory
ARENA_BASE = 16_000_000  #: fixed part (the static city's geoms, broad-phase scratch)
ARENA_PER_BODY = 16_000  #: contacts (4+ per drone resting on a pad), constraint rows, sparse Jacobians
ARENA_PER_BODY2 = 4.5  #: MuJoCo 4.0.1's step uses ≈ 4 bytes per body pair (measured: 16 MB at 2000 bodies)


def _size_memory(spec: mujoco.MjSpec, n_drones: int, n_cars: int, n_pkg: int, n_geoms: int) -> None:
    """Size MuJoCo's arena from the fleet instead of its default heuristic, which grows with nv² (13.6 MB
    at 1 drone, 1.8 GB at 1000, allocation failure at 10 000 free bodies).

    Measured peak use (``MjData.maxuse_arena``) with every drone resting on its pad (4 contacts each):
    7.3 MB at 1000 drones, 16.2 MB at 2000, 100 MB at 5000 and 401 MB at 10 000 boxes: ≈ 4 bytes per body
    pair plus a few kB per body, which the budget covers with margin. Large fleets (nv ≥ 60, where MuJoCo's
    ``auto`` already chooses sparse) get the sparse Jacobian set explicitly, so the arena holds no dense
    nv × nv matrix; small ones keep MuJoCo's defaults (identical results)."""
    n_bodies = n_drones + n_cars + n_pkg
    if 6 * (n_drones + n_pkg) < 60:
        return
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    spec.memory = int(ARENA_BASE + ARENA_PER_BODY * n_bodies + ARENA_PER_BODY2 * n_bodies**2 + 200 * n_geoms)


def _package_pool(scn: Scenario, n_drones: int) -> int:
    """How many package bodies the world needs: none without logistics drones."""
    lg = scn.logistics
    uses = any(
        isinstance(p, DronePlayer) and any(s in MISSION_SCRIPTS for s in p.algorithmScripts)
        for p in scn.players
    )
    if n_drones == 0 or not uses or (lg is not None and not lg.enabled):
        return 0
    if lg is not None and lg.packagePool is not None:
        return lg.packagePool
    return max(4, 3 * n_drones)


def _park_pos(origin: tuple[float, float], k: int) -> tuple[float, float, float]:
    """Parking spot of package ``k``: below the ground, out of every contact (m)."""
    return (origin[0] + 1.0 + 0.6 * (k % 100), origin[1] + 1.0 + 0.6 * (k // 100), -5.0)


def _add_package(spec: mujoco.MjSpec, geom, k: int, pos: tuple[float, float, float], size: float) -> None:
    """A package cube, parked: contacts off and gravity compensated until a mission places it."""
    body = spec.worldbody.add_body(name=f"package{k}", pos=list(pos))
    body.add_freejoint(name=f"package{k}_free")
    body.gravcomp = 1.0
    geom(
        body,
        GeomKind.PACKAGE,
        -1,
        name=f"package{k}_box",
        type=_BOX,
        size=[size / 2] * 3,
        mass=1.0,
        rgba=[0.75, 0.55, 0.3, 1.0],
        group=GROUP_VEHICLE,
        contype=0,
        conaffinity=0,
        friction=[1.0, 0.02, 0.001],
    )


def _yaw_quat(yaw: float) -> list[float]:
    """Scalar-first quaternion of a rotation by ``yaw`` rad about +z."""
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
