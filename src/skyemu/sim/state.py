"""WorldState: every per-tick quantity as preallocated arrays over vehicles.

Drone kinematics are zero-copy views into MuJoCo's ``MjData`` (drones are the first free bodies, see
:mod:`skyemu.model.world`), so reading ``state.pos_w`` costs nothing and is always current. Index i < n_drones
is drone i; cars follow. Arrays named ``*_w`` are world-frame ENU, ``*_b`` body-frame FLU; watts are
``*_watt`` (the telemetry column keeps its published name ``power_w``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from skyemu.control.multirotor import N_MEM
from skyemu.dynamics.car import C_START_SOC, car_matrix
from skyemu.model.airframe import MAX_ROTORS
from skyemu.model.arrays import B_START_SOC
from skyemu.model.world import WorldModel


class WorldState:
    """Mutable state of a run.

    Attributes (N = all vehicles, D = drones):
        data: MuJoCo ``MjData``.
        pos_w (D, 3) m, quat_w (D, 4) scalar-first, vel_w (D, 3) m/s, omega_b (D, 3) rad/s: views into data.
        xfrc (D, 6): view of ``xfrc_applied`` rows of the drones (world force N, torque N·m).
        target (N, 10): target position (m), feed-forward velocity (m/s), yaw (rad), feed-forward
            acceleration (m/s²) — what controllers chase.
        armed (D,) bool: motors enabled. controlled (D,) bool: has ``DronePIDControlled``.
        thrust_sp (D, MAX_ROTORS) N, omega_rotor (D, MAX_ROTORS) rad/s, thrust (D, MAX_ROTORS) N: rotor
            set-points, speeds, thrusts (unused rotor columns stay 0).
        vel_int (D, N_MEM): controller memory (integrators, previous rates).
        payload_kg (D,): carried mass known to the controller.
        soc (D,) 0..1, energy_used_j (D,) J, power_watt (D,) W electrical, voltage_v (D,) V.
        task (N,) int: index into ``task_names``. collisions (N,) int: collision count.
        car_pos_w (C, 3), car_quat_w (C, 4): kinematic cars (views of their mocap pose); car_yaw (C,) rad,
        car_speed (C,) m/s, car_steer (C,) rad, car_vel_w (C, 3) m/s; car_controlled (C,) bool;
        car_soc (C,) 0..1, car_energy_used_j (C,) J, car_power_watt (C,) W.
        P (D, N_AIRFRAME), B (D, N_BATTERY), C (C, N_CAR): this run's constant matrices (airframes, batteries,
            cars), copies of the model's (:attr:`WorldModel.P` / ``B``): a run may change its own (MAVLink
            parameters set speed and tilt limits) without touching a model other runs share.
    """

    def __init__(self, model: WorldModel) -> None:
        self.model = model
        mj = model.mj
        self.data = mujoco.MjData(mj)
        d = self.data
        n, nd = model.n, model.n_drones
        self.P = model.P.copy()  #: (D, N_AIRFRAME) constants of this run
        self.B = model.B.copy()  #: (D, N_BATTERY) constants of this run
        qpos = d.qpos[: 7 * nd].reshape(nd, 7)
        qvel = d.qvel[: 6 * nd].reshape(nd, 6)
        self.pos_w = qpos[:, 0:3]
        self.quat_w = qpos[:, 3:7]
        self.vel_w = qvel[:, 0:3]
        self.omega_b = qvel[:, 3:6]
        b0 = model.drone_body0 if nd else 1
        self.xfrc = d.xfrc_applied[b0 : b0 + nd]
        self.body_awake = d.body_awake[b0 : b0 + nd]  #: (D,) view: MuJoCo sleep state (mjtSleepState)
        self.target = np.zeros((n, 10))
        self.target[:, 0:3] = model.spawn_pos_w
        self.target[:, 6] = model.spawn_yaw
        self.armed = np.zeros(nd, dtype=np.bool_)
        self.controlled = np.zeros(nd, dtype=np.bool_)
        self.thrust_sp = np.zeros((nd, MAX_ROTORS))
        self.omega_rotor = np.zeros((nd, MAX_ROTORS))
        self.thrust = np.zeros((nd, MAX_ROTORS))
        self.vel_int = np.zeros((nd, N_MEM))
        self.v_induced = np.zeros(nd)  #: rotor induced velocity of the power model, m/s (warm start)
        self.payload_kg = np.zeros(nd)
        self.energy_used_j = np.zeros(nd)
        self.soc = self.B[:, B_START_SOC].copy() if nd else np.zeros(0)
        self.power_watt = np.zeros(nd)
        self.voltage_v = np.zeros(nd)
        self.manual = np.zeros(n, dtype=np.bool_)  #: a person drives the target (viewer): behaviours keep off
        self.task = np.zeros(n, dtype=np.int32)
        self.task_names: list[str] = ["StandBy"]
        self.collisions = np.zeros(n, dtype=np.int32)
        nc = n - nd
        self.car_pos_w = d.mocap_pos[model.car_mocap0 : model.car_mocap0 + nc] if nc else np.zeros((0, 3))
        self.car_quat_w = d.mocap_quat[model.car_mocap0 : model.car_mocap0 + nc] if nc else np.zeros((0, 4))
        cars = [model.player(i).playerFeatures for i in range(nd, n)]
        self.C = car_matrix(cars, model.scenario.battery, model.scenario.physics.gravity)  # type: ignore[arg-type]
        self.car_yaw = model.spawn_yaw[nd:].copy()
        self.car_speed = np.zeros(nc)
        self.car_steer = np.zeros(nc)
        self.car_vel_w = np.zeros((nc, 3))
        self.car_controlled = np.zeros(nc, dtype=np.bool_)
        self.car_soc = self.C[:, C_START_SOC].copy()
        self.car_energy_used_j = np.zeros(nc)
        self.car_power_watt = np.zeros(nc)
        mujoco.mj_forward(mj, d)

    def asleep(self) -> np.ndarray:
        """(D,) bool: drones MuJoCo has put to sleep (at rest on something; see :mod:`skyemu.model.world`)."""
        return self.body_awake == int(mujoco.mjtSleepState.mjS_ASLEEP)

    def acc_w(self) -> np.ndarray:
        """(D, 3) linear acceleration of each drone's centre of mass, m/s² world (a new array).

        MuJoCo's ``qacc``, except for sleeping drones: they do not move, and MuJoCo leaves their ``qacc`` at
        the unconstrained value (free fall, the contact force is not computed while asleep)."""
        nd = self.model.n_drones
        acc = self.data.qacc[: 6 * nd].reshape(nd, 6)[:, 0:3].copy()
        acc[self.asleep()] = 0.0
        return acc

    @property
    def power_w(self) -> np.ndarray:
        """Deprecated name of :attr:`power_watt` (``_w`` means world frame)."""
        return self.power_watt

    @property
    def car_power_w(self) -> np.ndarray:
        """Deprecated name of :attr:`car_power_watt`."""
        return self.car_power_watt

    def task_code(self, name: str) -> int:
        """Integer code of a task label (registered on first use)."""
        try:
            return self.task_names.index(name)
        except ValueError:
            self.task_names.append(name)
            return len(self.task_names) - 1

    def all_pos_w(self) -> np.ndarray:
        """(N, 3) positions of every vehicle (drones then cars), m (a new array)."""
        return np.concatenate([self.pos_w, self.car_pos_w], axis=0)

    def all_vel_w(self) -> np.ndarray:
        """(N, 3) velocities of every vehicle (drones then cars), m/s (a new array)."""
        return np.concatenate([self.vel_w, self.car_vel_w], axis=0)

    def all_quat_w(self) -> np.ndarray:
        """(N, 4) orientations (scalar-first) of every vehicle."""
        return np.concatenate([self.quat_w, self.car_quat_w], axis=0)
