"""The truck side of a drone's mission: chasing a moving truck's roof pad, landing and riding on it, and the
coverage-loss reaction (brake, then replan to the truck) of the fourth scenario (original §6.4).

A mixin of :class:`~skyemu.behaviors.logistics.drone.DroneLogistics`: it uses the behaviour's ``sim``, ``p``
(parameters) and ``_next_step``; the agents' fields ``ride_car``, ``rescue_car``, ``brake_*`` are its state.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from skyemu.behaviors.logistics.steps import TOUCHDOWN_BELOW, Step, rescue_steps
from skyemu.model.arrays import MAX_DESCENT

if TYPE_CHECKING:
    from skyemu.behaviors.logistics.drone import Agent

TRUCK_TRIGGER = 0.08  #: m above the roof pad where the drone is welded (the original's trigger box)
BRAKE_SLOW = 0.1  #: m/s: below this the braking drone replans to the truck (the original's threshold)
BRAKE_WAIT_MAX = 5.0  #: s after the braking target stopped: replan even if the drone still drifts


class TruckRides:
    """Truck chasing, landing, riding and the coverage-loss replanning (see the module docstring)."""

    sim: Any
    p: Any

    def _next_step(self, a: Agent, t: float) -> None:  # provided by the behaviour
        raise NotImplementedError

    # ------------------------------------------------------------------------------------ truck
    def _truck_pad(self, car: int) -> tuple[np.ndarray, np.ndarray]:
        """(top centre of the car's roof pad (3,), car velocity (3,))."""
        st = self.sim.state
        k = car - self.sim.model.n_drones
        off = self.sim.model.car_pads[car].offset_b
        c, s = math.cos(st.car_yaw[k]), math.sin(st.car_yaw[k])
        p = st.car_pos_w[k] + [c * off[0] - s * off[1], s * off[0] + c * off[1], off[2]]
        return p, st.car_vel_w[k].copy()

    def _truck_step(self, a: Agent, s: Step, t: float, dt: float, row: np.ndarray, pos: np.ndarray) -> bool:
        sim = self.sim
        st = sim.state
        pad, vel = self._truck_pad(a.ride_car)
        if s.action == "truck":  # chase the pad at cruise altitude
            mv = a.mover.move
            assert mv is not None
            mv.goal = np.array([pad[0], pad[1], s.goal[2]])
            mv.vmax = s.vmax + float(np.linalg.norm(vel))
            a.mover.step(dt, row, pos)  # the mover follows the moving goal (velocity feed-forward included)
            return bool(np.linalg.norm((pad - pos)[0:2]) < 2.0 and abs(pos[2] - s.goal[2]) < 2.0)
        if s.action == "truck_land":  # stay over the pad, descend onto it
            row[7:10] = 0.0  # no acceleration feed-forward left over from the mover
            goal_z = pad[2] + a.rest_z
            row[0:2] = pad[0:2]
            row[3:5] = vel[0:2]
            herr = float(np.linalg.norm((pad - pos)[0:2]))
            height = pos[2] - goal_z
            rate = min(float(st.P[a.i, MAX_DESCENT]), max(s.vmax, 0.5 * height)) if herr < 1.0 else 0.0
            dz = row[2] - (goal_z - TOUCHDOWN_BELOW)
            step = min(rate * dt, max(dz, 0.0))
            row[2] -= step
            row[5] = -step / dt
            half = sim.model.car_pads[a.ride_car].size / 2
            if height < TRUCK_TRIGGER and herr < 0.8 * half:
                self._board_truck(a, t)
                return True
            return False
        # ride: motors off, welded; the target stays on the drone
        row[0:3] = pos
        row[3:6] = 0.0
        k = a.ride_car - sim.model.n_drones
        spd = float(st.car_speed[k])
        a.ride_moved += spd * dt
        a.ride_still = a.ride_still + dt if spd < 0.05 else 0.0
        arrived = st.task_names[st.task[a.ride_car]] == "Arrived"  # the car finished its road route
        return a.ride_still > 2.0 and (a.ride_moved > 1.0 or arrived)

    # ------------------------------------------------------------------------------------ coverage loss
    def _start_brake(self, a: Agent, t: float, row: np.ndarray) -> None:
        """Coverage lost on a cruise leg: keep the target's last direction and brake."""
        sim = self.sim
        vel = row[3:6].copy()
        speed = float(np.linalg.norm(vel))
        if speed < 1e-6:
            vel = sim.state.vel_w[a.i].copy()
            speed = float(np.linalg.norm(vel))
        a.brake_dir = vel / speed if speed > 1e-6 else np.zeros(3)
        row[7:10] = 0.0  # no acceleration feed-forward left over from the mover
        a.brake_v = speed
        a.brake_stop_t = None
        sim.set_task(a.i, "EmergencyBrake")
        sim.emit(
            "emergency_brake",
            vehicle=sim.model.names[a.i],
            mission=a.current["missionId"] if a.current else None,
            speed_m_s=round(speed, 3),
            offline_s=round(t - (a.offline_since if a.offline_since is not None else t), 3),
            pos=[round(float(x), 3) for x in sim.state.pos_w[a.i]],
        )

    def _brake(self, a: Agent, t: float, dt: float, row: np.ndarray) -> None:
        """Decelerate the target along its last direction; replan to the truck once the drone is slow."""
        assert a.brake_dir is not None
        a.brake_v = max(a.brake_v - self.p.brakeDecel * dt, 0.0)
        row[0:3] += a.brake_dir * a.brake_v * dt
        row[3:6] = a.brake_dir * a.brake_v
        if a.brake_v > 0.0:
            return
        if a.brake_stop_t is None:
            a.brake_stop_t = t
        slow = float(np.linalg.norm(self.sim.state.vel_w[a.i])) < BRAKE_SLOW
        if slow or t - a.brake_stop_t > BRAKE_WAIT_MAX:
            self._replan_to_truck(a, t, row)

    def _replan_to_truck(self, a: Agent, t: float, row: np.ndarray) -> None:
        """Replace the rest of the cruise leg by the truck's roof pad (above it at the current altitude,
        then the pad), the ride and a take-off; the delivery and the return follow as planned."""
        sim = self.sim
        car, k = a.rescue_car, a.k
        j = max(q for q in range(k, len(a.steps)) if a.steps[q].state == "MoveToDelivery")
        v = a.steps[j].vmax
        pad, _ = self._truck_pad(car)
        z = float(row[2])
        rescue = rescue_steps(pad, z, v)
        a.steps = [*a.steps[: k + 1], *rescue, *a.steps[j:]]
        a.ride_car, a.rescue_car = car, -1  # once per mission
        a.brake_dir = None
        a.mover.v = 0.0
        row[3:6] = 0.0
        sim.emit(
            "emergency_truck_landing",
            vehicle=sim.model.names[a.i],
            truck=sim.model.names[car],
            mission=a.current["missionId"] if a.current else None,
            pad=[round(float(x), 3) for x in pad],
            altitude_m=round(z, 3),
        )
        self._next_step(a, t)

    def _board_truck(self, a: Agent, t: float) -> None:
        from mujoco import mj_kinematics

        from skyemu.behaviors.logistics.packages import weld_to

        sim = self.sim
        eq = sim.model.ride_weld[a.i]
        mj, d = sim.model.mj, sim.state.data
        mj_kinematics(mj, d)
        weld_to(mj, d, eq, sim.model.car_pads[a.ride_car].body)
        d.eq_active[eq] = 1
        sim.state.controlled[a.i] = False
        a.ride_moved = a.ride_still = 0.0
        sim.emit("truck_landed", vehicle=sim.model.names[a.i], truck=sim.model.names[a.ride_car])

    def _leave_truck(self, a: Agent) -> None:
        sim = self.sim
        sim.state.data.eq_active[sim.model.ride_weld[a.i]] = 0
        sim.state.controlled[a.i] = True
        row = sim.state.target[a.i]
        row[0:3] = sim.state.pos_w[a.i]
        row[3:6] = 0.0
        a.mover.v = 0.0
        sim.emit("truck_left", vehicle=sim.model.names[a.i], truck=sim.model.names[a.ride_car])
