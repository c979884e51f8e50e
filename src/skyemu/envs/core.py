"""The batched flight core of the learning environments: N drones in one MuJoCo model, no recorder,
behaviours or network — fast, and independent of the run loop in :mod:`skyemu.sim`.

Each drone is one sub-environment: a free body at its own origin, in a row along x (``spacing`` apart), with a
collision box that touches the ground plane but never another drone (contype 2 / conaffinity 1 for
drones, contype 1 / conaffinity 2 for the ground), so sub-environments never interact. One agent step
holds the action for ``substeps`` physics steps; every physics step runs the mode's controller stages,
the rotor kernel (:func:`skyemu.dynamics.rotors.rotor_forces`: motor lag, thrust, reaction torque,
drag) and ``mj_step``.

Action modes (``MODES``; actions are in [−1, 1] per component, scaled as documented in
docs/learning.md): ``rotor`` (4 normalised rotor speeds), ``rotor1d`` (one speed for all rotors),
``ctbr`` (collective thrust + body rates), ``attitude`` (roll, pitch, yaw rate, thrust), ``velocity``
(world velocity set-point) and ``position`` (position set-point in the sub-env frame; the full
cascade).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from skyemu.control.multirotor import MAX_RATE_RP, N_MEM, cascade, default_gains
from skyemu.dynamics.rotors import rotor_forces
from skyemu.envs._kernels import attitude_command, ctbr_command, rotor_command
from skyemu.frames import quat_from_euler
from skyemu.model.airframe import MAX_ROTORS, Airframe
from skyemu.model.arrays import MAX_CLIMB, MAX_SPEED, MAX_THRUST, MAX_TILT, MAX_YAW_RATE, airframe_matrix

MODES = ("rotor", "rotor1d", "ctbr", "attitude", "velocity", "position")
#: action dimension of each mode
MODE_DIM = {"rotor": 4, "rotor1d": 1, "ctbr": 4, "attitude": 4, "velocity": 3, "position": 3}


@dataclass(frozen=True)
class ActionScale:
    """How [−1, 1] actions map to physical commands.

    rotor_range: fraction of the hover rotor speed per unit action (``rotor``/``rotor1d``; 0.05 as
        gym-pybullet-drones). max_velocity: m/s per unit action (``velocity``; vertical capped by the
        airframe's climb rate). position_range: (3,) m per unit action around ``position_centre`` (m, sub-env
        frame) for ``position``.
    """

    rotor_range: float = 0.05
    max_velocity: float = 1.0
    position_range: tuple[float, float, float] = (1.5, 1.5, 1.0)
    position_centre: tuple[float, float, float] = (0.0, 0.0, 1.0)


class DroneBatch:
    """N identical drones, each a sub-environment, stepped together.

    Args:
        af: the airframe (:func:`skyemu.model.airframe.airframe`). n: number of drones.
        mode: action mode (``MODES``). physics_hz: physics rate, Hz. substeps: physics steps per agent step.
        spacing: m between sub-environment origins (a row along x, see :func:`row_origins`). gravity: m/s².
        scale: action scaling.

    Attributes:
        pos_w (N, 3) m, quat_w (N, 4), vel_w (N, 3) m/s, omega_b (N, 3) rad/s: views into MuJoCo's state.
        origin_w (N, 3): sub-environment origins (ground level) in the shared world.
        thrust_sp, omega_rotor, thrust (N, 4): rotor set-points (N), speeds (rad/s), thrusts (N).
    """

    def __init__(
        self,
        af: Airframe,
        n: int,
        mode: str,
        physics_hz: float = 240.0,
        substeps: int = 8,
        spacing: float = 5.0,
        gravity: float = 9.81,
        scale: ActionScale | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown action mode {mode!r}; choose one of {', '.join(MODES)}")
        self.af = af
        self.n = n
        self.mode = mode
        self.dt = 1.0 / physics_hz
        self.substeps = substeps
        self.g = gravity
        self.scale = scale or ActionScale()
        self.origin_w = row_origins(n, spacing)
        self.mj = build_model(af, self.origin_w, self.dt, gravity)
        self.data = mujoco.MjData(self.mj)
        d = self.data
        qpos = d.qpos.reshape(n, 7)
        qvel = d.qvel.reshape(n, 6)
        self.pos_w = qpos[:, 0:3]
        self.quat_w = qpos[:, 3:7]
        self.vel_w = qvel[:, 0:3]
        self.omega_b = qvel[:, 3:6]
        self.xfrc = d.xfrc_applied[1 : 1 + n]
        self.P = airframe_matrix([af] * n)
        self.K = default_gains()
        self.nr = af.n_rotors
        self.thrust_sp = np.zeros((n, MAX_ROTORS))
        self.omega_rotor = np.zeros((n, MAX_ROTORS))
        self.thrust = np.zeros((n, MAX_ROTORS))
        self.mem = np.zeros((n, N_MEM))  # controller memory (integrators, previous rates, cached gains)
        self.target = np.zeros((n, 10))
        self.cmd = np.zeros((n, 4))
        self._armed = np.ones(n, dtype=np.bool_)
        self._payload = np.zeros(n)
        self._wind = np.zeros((n, 3))
        self.t_hover = af.mass * gravity
        self.w_hover = math.sqrt(self.t_hover / (self.nr * af.kf))

    # ---------------------------------------------------------------------------------------- commands
    def command(self, action: np.ndarray) -> np.ndarray:
        """Take a batch of actions (N, MODE_DIM[mode]) in [−1, 1] for the next agent step; returns them
        clipped to [−1, 1], float64 (N, MODE_DIM[mode])."""
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(self.n, -1), -1.0, 1.0)
        P, s, m = self.P, self.scale, self.mode
        if m in ("rotor", "rotor1d"):
            rotor_command(P, self.g, a, s.rotor_range, self.thrust_sp)
        elif m == "ctbr":
            self.cmd[:, 0] = (a[:, 0] + 1.0) * 0.5 * P[:, MAX_THRUST]
            self.cmd[:, 1:3] = a[:, 1:3] * self.K[MAX_RATE_RP]
            self.cmd[:, 3] = a[:, 3] * P[:, MAX_YAW_RATE]
        elif m == "attitude":
            self.cmd[:, 0:2] = a[:, 0:2] * P[:, MAX_TILT, None]
            self.cmd[:, 2] = a[:, 2] * P[:, MAX_YAW_RATE]
            self.cmd[:, 3] = (a[:, 3] + 1.0) * 0.5 * P[:, MAX_THRUST]
        elif m == "velocity":
            v = a * s.max_velocity
            vmax = np.minimum(P[:, MAX_SPEED], s.max_velocity)
            v[:, 0:2] = np.clip(v[:, 0:2], -vmax[:, None], vmax[:, None])
            v[:, 2] = np.clip(v[:, 2], -P[:, MAX_CLIMB], P[:, MAX_CLIMB])
            self.target[:, 3:6] = v
        else:  # position
            self.target[:, 0:3] = (
                self.origin_w + np.asarray(s.position_centre) + a * np.asarray(s.position_range)
            )
            self.target[:, 3:6] = 0.0
        return a

    def advance(self) -> None:
        """Run one agent step: ``substeps`` × (controller stages → rotor kernel → ``mj_step``)."""
        m, d, P, K, dt = self.mj, self.data, self.P, self.K, self.dt
        mode = self.mode
        rotors = (
            P,
            dt,
            self.thrust_sp,
            self.omega_rotor,
            self.pos_w,
            self.quat_w,
            self.vel_w,
            self.omega_b,
            self._wind,
            False,
            self.thrust,
            self.xfrc,
        )
        if mode in ("rotor", "rotor1d"):  # the set-points hold for the agent step: physics only
            for _ in range(self.substeps):
                rotor_forces(*rotors)
                mujoco.mj_step(m, d)
            return
        for _ in range(self.substeps):
            if mode == "ctbr":
                ctbr_command(P, K, dt, self.cmd, self.omega_b, self.mem, self.thrust_sp)
            elif mode == "attitude":
                attitude_command(P, K, dt, self.cmd, self.quat_w, self.omega_b, self.mem, self.thrust_sp)
            else:
                if mode == "velocity":
                    self.target[:, 0:3] = self.pos_w  # no position error: the set-point is the velocity
                cascade(
                    P,
                    K,
                    self.g,
                    dt,
                    self.pos_w,
                    self.quat_w,
                    self.vel_w,
                    self.omega_b,
                    self.target,
                    self._payload,
                    self._armed,
                    self.mem,
                    self.thrust_sp,
                )
            rotor_forces(*rotors)
            mujoco.mj_step(m, d)

    # ------------------------------------------------------------------------------------------- reset
    def reset(self, idx: np.ndarray, pos: np.ndarray, rpy: np.ndarray) -> None:
        """Put drones ``idx`` (M,) at rest at ``pos`` (M, 3, m, sub-env frame) with attitude ``rpy``
        (M, 3, rad, ZYX), rotors spinning at hover speed, controllers cleared. Nothing of the previous
        episode remains (velocities, rotor speeds, integrators, set-points, solver warm start)."""
        if idx.size == 0:
            return
        self.pos_w[idx] = self.origin_w[idx] + pos
        self.quat_w[idx] = quat_from_euler(rpy[:, 0], rpy[:, 1], rpy[:, 2])
        self.vel_w[idx] = 0.0
        self.omega_b[idx] = 0.0
        nr = self.nr
        self.omega_rotor[idx, :nr] = self.w_hover
        self.thrust_sp[idx, :nr] = self.t_hover / nr
        self.thrust[idx, :nr] = self.t_hover / nr
        self.mem[idx] = 0.0
        self.cmd[idx] = 0.0
        self.target[idx, 0:3] = self.pos_w[idx]
        self.target[idx, 3:] = 0.0
        self.xfrc[idx] = 0.0
        qacc = self.data.qacc_warmstart.reshape(self.n, 6)
        qacc[idx] = 0.0
        self.data.qacc.reshape(self.n, 6)[idx] = 0.0


def row_origins(n: int, spacing: float) -> np.ndarray:
    """(n, 3) sub-environment origins, m: a row along x centred on the world origin, ``spacing`` apart.

    A row rather than a square grid: MuJoCo's sweep-and-prune broadphase sorts the bodies along their
    principal axis, and drones that share that coordinate (a grid's columns) are candidate pairs it must
    reject one by one every step; in a row no two drones overlap along it (about 10 % of ``mj_step`` at
    1024 drones). Sub-env observations are relative to the origin; at 4096 drones the row is 20 km long,
    where a double's resolution is still ~10⁻¹² m.
    """
    out = np.zeros((n, 3))
    out[:, 0] = (np.arange(n) - (n - 1) / 2.0) * spacing
    return out


def build_model(
    af: Airframe, origins: np.ndarray, dt: float, g: float, visual: bool = False
) -> mujoco.MjModel:
    """Ground plane + one free body per origin.

    The physics model (``visual=False``) gives each drone one collision sphere of the body's half height
    at its centre and nothing else (every extra geom costs pose updates in every step); the drawing model
    (``visual=True``, same bodies and joints) has the box and rotor discs and no collisions.
    """
    spec = mujoco.MjSpec()
    spec.option.timestep = dt
    spec.option.gravity = [0.0, 0.0, -g]
    # arena for contacts and solver: MuJoCo's default does not scale to thousands of bodies; 16 kB per drone
    spec.memory = (4 << 20) + 16384 * len(origins)
    D = mujoco.mjtDisableBit
    # never let MuJoCo reset the whole batch on one drone's instability (handled per sub-env); no actuators,
    # sensors, joint springs or dampers exist (skipping the passive-force pass saves ~8 % of mj_step)
    spec.option.disableflags = int(
        D.mjDSBL_AUTORESET | D.mjDSBL_ACTUATION | D.mjDSBL_SENSOR | D.mjDSBL_SPRING | D.mjDSBL_DAMPER
    )
    extent = float(np.abs(origins[:, :2]).max()) + 10.0
    ground = spec.worldbody.add_geom(
        name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[extent, extent, 0.1], rgba=[0.35, 0.4, 0.35, 1]
    )
    ground.contype, ground.conaffinity = 1, 2
    if visual:
        spec.worldbody.add_light(pos=[0.0, 0.0, 20.0], dir=[0.0, 0.0, -1.0], diffuse=[0.8, 0.8, 0.8])
        spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
        ground.rgba = [0.55, 0.6, 0.55, 1.0]
    hx, hy, hz = af.half_size
    for i, o in enumerate(origins):
        body = spec.worldbody.add_body(name=f"drone{i}", pos=[o[0], o[1], 1.0])
        body.mass = af.mass
        body.inertia = list(af.inertia)
        body.ipos = [0.0, 0.0, 0.0]
        body.explicitinertial = True
        body.add_freejoint()
        if not visual:
            ball = body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[hz, 0, 0], mass=0)
            ball.contype, ball.conaffinity = 2, 1
            continue
        box = body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz], mass=0, rgba=[0.15, 0.15, 0.18, 1]
        )
        box.contype, box.conaffinity = 0, 0
        for rx, ry in af.rotors()[0]:
            disc = body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[af.rotor_radius, 0.002, 0],
                pos=[rx, ry, hz],
                mass=0,
                rgba=[0.8, 0.8, 0.85, 0.6],
            )
            disc.contype, disc.conaffinity = 0, 0
    return spec.compile()
