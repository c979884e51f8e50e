"""Ground vehicles (cars, trucks) in the tick: speed / steering control and the kinematic bicycle model.

A core part of every run whose world has cars (not a logistics feature): it fills the ``ground_control``
slot (control rate: :func:`~skyemu.control.car.car_control`) and the ``ground_vehicles`` slot (every physics
step, before ``mj_step``: :func:`~skyemu.dynamics.car.car_step` moves the cars' mocap bodies and drains
their batteries), emits ``battery_cutoff`` for cars, and reports the ``cars`` section of ``summary.json``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from skyemu.control.car import car_control
from skyemu.dynamics.car import C_CUTOFF_SOC, car_step
from skyemu.sim.extensions import Extension

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation


class GroundVehicles(Extension):
    """Car control and dynamics stages; car battery cut-off events; a ``cars`` summary section.

    Attributes (C cars): accel (C,) m/s², steer (C,) rad: the controller's commands; speed_int (C,): its
    integrators; cut (C,) bool: battery cut off (reported once).
    """

    name = "cars"

    def __init__(self, sim: Simulation) -> None:
        super().__init__(sim)
        nc = len(sim.state.car_yaw)
        self.accel = np.zeros(nc)
        self.steer = np.zeros(nc)
        self.speed_int = np.zeros(nc)
        self.cut = np.zeros(nc, dtype=bool)
        self.dtc = sim.control_every * sim.dt
        sim.fill("ground_control", self._control)
        sim.fill("ground_vehicles", self._dynamics)

    def _control(self) -> None:
        st = self.sim.state
        nd = self.sim.model.n_drones
        car_control(
            st.C,
            self.dtc,
            st.target[nd:],
            st.car_controlled,
            st.car_pos_w,
            st.car_yaw,
            st.car_speed,
            self.speed_int,
            self.accel,
            self.steer,
        )

    def _dynamics(self) -> None:
        st = self.sim.state
        n = car_step(
            st.C,
            self.sim.dt,
            self.accel,
            self.steer,
            st.car_pos_w,
            st.car_quat_w,
            st.car_yaw,
            st.car_speed,
            st.car_steer,
            st.car_vel_w,
            st.car_energy_used_j,
            st.car_soc,
            st.car_power_watt,
        )
        if n:
            nd = self.sim.model.n_drones
            for k in np.nonzero((st.car_soc <= st.C[:, C_CUTOFF_SOC]) & ~self.cut)[0]:
                self.cut[k] = True
                self.sim.emit(
                    "battery_cutoff", vehicle=self.sim.model.names[nd + k], soc_pct=float(st.car_soc[k] * 100)
                )

    def summary(self) -> dict[str, Any]:
        st = self.sim.state
        nd = self.sim.model.n_drones
        return {
            self.sim.model.names[nd + k]: {
                "final_battery_pct": round(float(st.car_soc[k] * 100), 3),
                "energy_wh": round(float(st.car_energy_used_j[k]) / 3600.0, 4),
                "final_speed_m_s": round(float(st.car_speed[k]), 3),
            }
            for k in range(len(st.car_yaw))
        }
