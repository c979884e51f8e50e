"""Drive a full :class:`skyemu.Simulation` (city, sensors, simulated network) from agent actions.

Used by the scenario-based environments (Waypoints, Delivery). Every drone is an agent: its scenario
behaviours are reduced to ``DronePIDControlled`` (the agent flies it) and the logistics centre is off (the
env keeps its own mission book); cars, sensors and the network run as in a normal run. One agent step is
``physics rate / agent_hz`` physics steps.

Action modes (per component in [−1, 1]): ``velocity`` (world velocity set-point, × ``max_velocity``;
the default), ``position`` (set-point offset from the current position, × ``position_range`` m), and the
lower modes ``ctbr``, ``attitude`` and ``rotor`` (as in :mod:`skyemu.envs.core`; the env fills the run's
``control`` tick slot with its kernels, ``sim.fill("control", ..., replace=True)``, batched over all drones:
the stage list is unchanged, the cascade just does not run).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from skyemu.control.multirotor import MAX_RATE_RP, gains_for
from skyemu.envs._kernels import attitude_command, ctbr_command, kinematic_obs, rotor_command
from skyemu.ext.contracts import RadioView, TrafficView
from skyemu.model.arrays import B_CUTOFF_SOC, MAX_SPEED, MAX_THRUST, MAX_TILT, MAX_YAW_RATE
from skyemu.model.world import WorldModel, compile_world
from skyemu.scenario.schema import Scenario

SIM_MODES = ("velocity", "position", "ctbr", "attitude", "rotor")
SIM_MODE_DIM = {"velocity": 3, "position": 3, "ctbr": 4, "attitude": 4, "rotor": 4}
RSSI_FLOOR_DBM = -120.0
SNR_RANGE_DB = (-20.0, 60.0)


def _viewer_options(render_mode: str | None) -> dict[str, Any] | None:
    """Live-view options for ``render_mode == "human"`` (port from ``SKYEMU_VIEWER_PORT``, default 8080)."""
    if render_mode != "human":
        return None
    import os

    return {"port": int(os.environ.get("SKYEMU_VIEWER_PORT", "8080")), "speed": 1.0}


def resolve_scenario(scenario: Any) -> Scenario:
    """A :class:`Scenario` from a Scenario, a dict (the JSON format) or a path to a scenario file."""
    from skyemu.scenario import from_dict, load

    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        return from_dict(scenario, source="<dict>")[0]
    if isinstance(scenario, str | Path) and Path(scenario).exists():
        return load(scenario)
    raise ValueError(
        f"scenario {scenario!r}: pass a Scenario, a scenario dict or the path of a scenario file"
    )


def agent_scenario(scn: Scenario) -> Scenario:
    """``scn`` with every drone flown by the agent (only ``DronePIDControlled``) and no logistics centre."""
    players = []
    for p in scn.players:
        if p.type == "Drone":
            p = p.model_copy(update={"algorithmScripts": ["DronePIDControlled"]})
        players.append(p)
    upd: dict[str, Any] = {"players": players}
    if scn.logistics is not None:
        upd["logistics"] = scn.logistics.model_copy(update={"enabled": False})
    return scn.model_copy(update=upd)


def city_world(
    size: float, city_seed: int, block: float, max_height: float, pads: list[dict[str, Any]], **extra: Any
) -> dict[str, Any]:
    """The ``world`` section of the built-in scenarios: a ``size`` × ``size`` m square with a 3 × 3-block
    procedural city (blocks ``block`` m, streets 20 m, four buildings of 8 m to ``max_height`` m per block,
    no trees, starting at (30, 30) m), the given pads and ``extra`` keys (e.g. ``baseStations``)."""
    city = {
        "seed": city_seed,
        "blocksX": 3,
        "blocksY": 3,
        "blockSize": block,
        "streetWidth": 20.0,
        "buildingsPerBlock": 4,
        "minHeight": 8.0,
        "maxHeight": max_height,
        "treeSpacing": 0.0,
        "origin": [30.0, 30.0],
    }
    return {"size": [size, size], "origin": [0, 0], "city": city, "pads": pads, **extra}


def lidar_quad(
    mass_kg: float, max_thrust_n: float, tilt_deg: float, max_rpm: float, lidar: tuple[float, int, int, float]
) -> dict[str, Any]:
    """A player entry of the built-in scenarios: a quad of group ``A`` (12 m/s, 60 m ceiling) flown by the
    agent, with a level LiDAR ``lidar`` = (range m, rays, sectors, points/s), not logged."""
    rng, rays, sectors, pps = lidar
    return {
        "prefabName": "prefabDrone1CameraLidar",
        "group": "A",
        "playerFeatures": {
            "unladenWeight": mass_kg,
            "maxThrust": max_thrust_n,
            "maxSpeedManufacturer": 12.0,
            "maximumTiltAngle": tilt_deg,
            "propellerMaxRPM": max_rpm,
            "maxAltitude": 60.0,
        },
        "algorithmScripts": ["DronePIDControlled"],
        "lidarFeatures": {
            "lidarRange": rng,
            "numRaysHorizontal": rays,
            "numRaysVertical": 1,
            "pointsPerSecond": pps,
            "sectors": sectors,
            "mount": "level",
            "logRate": 0,
        },
    }


class SimDrive:
    """One :class:`Simulation` per episode over a world compiled once.

    Args:
        scenario: the resolved scenario (already :func:`agent_scenario`). mode: action mode.
        agent_hz: agent steps per simulated second. max_velocity: m/s per unit ``velocity`` action.
        position_range: m per unit ``position`` action.
        viewer: options of the live viser view (``render_mode="human"``), e.g. ``{"port": 8080}``; None: off.
    """

    def __init__(
        self,
        scenario: Scenario,
        mode: str = "velocity",
        agent_hz: float = 5.0,
        max_velocity: float = 5.0,
        position_range: float = 5.0,
        viewer: dict[str, Any] | None = None,
    ) -> None:
        if mode not in SIM_MODES:
            raise ValueError(f"unknown action mode {mode!r}; choose one of {', '.join(SIM_MODES)}")
        self.scenario = scenario
        self.mode = mode
        self.model: WorldModel = compile_world(scenario)
        self.nd = self.model.n_drones
        if self.nd == 0:
            raise ValueError("the scenario has no drone: the agents are its drones")
        if mode == "rotor" and any(af.n_rotors != 4 for af in self.model.airframes):
            raise ValueError(
                "action mode 'rotor' needs quadrotors (4 rotor speeds); use 'ctbr' for other frames"
            )
        self.every = max(1, round(1.0 / (agent_hz * scenario.physics.timestep)))
        self.agent_dt = self.every * scenario.physics.timestep
        self.max_velocity = float(max_velocity)
        self.position_range = float(position_range)
        self.sim: Any = None
        self.viewer = viewer
        self.cmd = np.zeros((self.nd, 4))
        self.obs_kin = np.zeros((self.nd, 12))
        self.lidar_sectors = self._lidar_sectors()
        self.render_mode: str | None = None
        self.camera = (25.0, -25.0, 135.0)
        self._renderer: Any = None
        self._cam: Any = None

    @classmethod
    def for_env(
        cls,
        scenario: Any,
        mode: str,
        agent_hz: float,
        max_velocity: float,
        render_mode: str | None,
        camera: tuple[float, float, float],
    ) -> SimDrive:
        """The drive of a scenario env: ``scenario`` resolved (:func:`resolve_scenario`) and handed to the
        agent (:func:`agent_scenario`); ``render_mode`` None, ``"rgb_array"`` (:meth:`frame`, offscreen
        camera at ``camera`` = (distance m, elevation °, azimuth °)) or ``"human"`` (the live view).

        Raises:
            ValueError: an unknown render or action mode, a scenario that is none of the accepted forms.
        """
        if render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode {render_mode!r}: use None, 'rgb_array' or 'human'")
        scn = agent_scenario(resolve_scenario(scenario))
        drive = cls(scn, mode, agent_hz, max_velocity, viewer=_viewer_options(render_mode))
        drive.render_mode, drive.camera = render_mode, camera
        return drive

    def _lidar_sectors(self) -> int:
        n = 0
        for i in range(self.nd):
            f = self.model.player(i).lidarFeatures
            if f is not None:
                n = max(n, f.sectors)
        return n

    # ------------------------------------------------------------------------------------------ episode
    def reset(self, seed: int) -> None:
        """A fresh simulation of the scenario with ``seed`` (nothing carries over from the last one)."""
        from skyemu.sim import Simulation

        self._end_episode()
        net = self.scenario.network
        options: dict[str, Any] = {"network": net.mode if net is not None and net.mode != "off" else "off"}
        if options["network"] == "emu":
            options["network"] = "sim"  # learning runs use the simulated network (no root, fast)
        if self.viewer is not None:
            options["viewer"] = dict(self.viewer)
        self.sim = Simulation(self.scenario, record=False, seed=seed, model=self.model, options=options)
        self.cmd[:] = 0.0
        self._lower = self.mode in ("ctbr", "attitude", "rotor")
        if self._lower:  # the env's kernels take over the control slot (skyemu.sim.tick: `control`)
            self.sim.fill("control", self._control_lower, replace=True)
        st = self.sim.state
        dtc = self.sim.control_every * self.sim.dt
        g = [gains_for(st.P, i, self.sim.gains, dtc) for i in range(self.nd)]
        self._k_pos = np.array([x[10] for x in g])  # position-loop gains (linear region), 1/s
        self._k_pos_z = np.array([x[13] for x in g])
        self.energy0 = st.energy_used_j.copy()
        self.collisions0 = st.collisions[: self.nd].copy()
        self._sent0, self._deliv0 = self._net_counts()
        self.pdr = np.ones(self.nd)
        self.sim.step(1)

    def _control_lower(self) -> None:
        """The ``control`` slot in the lower modes: the agent's commands → thrust set-points (D, MAX_ROTORS),
        through the cascade's rate (and attitude) loop; its memory is the state's cascade memory
        ``vel_int`` (D, N_MEM), which the cascade no longer writes. Disarmed drones: no thrust, memory
        cleared (as the cascade does)."""
        sim = self.sim
        st = sim.state
        m = self.mode
        dtc = sim.control_every * sim.dt
        if m == "rotor":
            rotor_command(st.P, sim.g, self.cmd, 1.0, st.thrust_sp)  # ω = ω_hover·(1 + a)
        elif m == "ctbr":
            ctbr_command(st.P, sim.gains, dtc, self.cmd, st.omega_b, st.vel_int, st.thrust_sp)
        else:
            attitude_command(st.P, sim.gains, dtc, self.cmd, st.quat_w, st.omega_b, st.vel_int, st.thrust_sp)
        off = ~st.armed
        st.thrust_sp[off] = 0.0
        st.vel_int[off] = 0.0

    def act(self, actions: np.ndarray, alive: np.ndarray) -> None:
        """Set the drones' commands from (D, dim) actions in [−1, 1]; ``alive`` (D,) bool (others hover
        in place: position set-point at their current position)."""
        st = self.sim.state
        P = st.P
        a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        tgt = st.target
        nd = self.nd
        m = self.mode
        if m == "velocity":
            v = a * np.minimum(P[:, MAX_SPEED], self.max_velocity)[:, None]
            # a lead point v/k ahead: the cascade's P term then asks v (exactly while in its linear region
            # below the braking limit), and the drone arms
            tgt[:nd, 0:2] = st.pos_w[:, 0:2] + v[:, 0:2] / self._k_pos[:, None]
            tgt[:nd, 2] = st.pos_w[:, 2] + v[:, 2] / self._k_pos_z
            tgt[:nd, 3:6] = 0.0
        elif m == "position":
            tgt[:nd, 0:3] = st.pos_w + a * self.position_range
            tgt[:nd, 3:6] = 0.0
        else:
            tgt[:nd, 0:3] = st.pos_w + np.array([0.0, 0.0, 1.0])  # keeps the drones armed
            if m == "rotor":
                self.cmd[:, :] = a  # ω = ω_hover·(1 + a): full range up to ω_max
            elif m == "ctbr":
                self.cmd[:, 0] = (a[:, 0] + 1.0) * 0.5 * P[:, MAX_THRUST]
                self.cmd[:, 1:3] = a[:, 1:3] * self.sim.gains[MAX_RATE_RP]
                self.cmd[:, 3] = a[:, 3] * P[:, MAX_YAW_RATE]
            else:
                self.cmd[:, 0:2] = a[:, 0:2] * P[:, MAX_TILT, None]
                self.cmd[:, 2] = a[:, 2] * P[:, MAX_YAW_RATE]
                self.cmd[:, 3] = (a[:, 3] + 1.0) * 0.5 * P[:, MAX_THRUST]
        dead = ~alive
        if dead.any():
            tgt[:nd][dead, 0:3] = st.pos_w[dead]
            tgt[:nd][dead, 3:6] = 0.0

    def advance(self) -> dict[str, np.ndarray]:
        """Run one agent step; returns per-drone increments: ``energy_j``, ``collisions``, ``cutoff``."""
        sim = self.sim
        st = sim.state
        sim.step(self.every)
        e = st.energy_used_j.copy()
        c = st.collisions[: self.nd].copy()
        out = {
            "energy_j": e - self.energy0,
            "collisions": c - self.collisions0,
            "cutoff": st.soc <= st.B[:, B_CUTOFF_SOC],
        }
        self.energy0, self.collisions0 = e, c
        sent, deliv = self._net_counts()
        ds, dd = sent - self._sent0, deliv - self._deliv0
        got = ds > 0
        self.pdr[got] = dd[got] / ds[got]  # the window's ratio; kept when nothing was sent
        self._sent0, self._deliv0 = sent, deliv
        return out

    # --------------------------------------------------------------------------------------- readings
    def kinematics(self, origin: np.ndarray) -> np.ndarray:
        """(D, 12) position relative to ``origin`` (D, 3), rpy, velocity, world angular velocity."""
        st = self.sim.state
        kinematic_obs(st.pos_w, st.quat_w, st.vel_w, st.omega_b, origin, self.obs_kin)
        return self.obs_kin

    def lidar(self) -> np.ndarray:
        """(D, S) nearest hit per LiDAR sector / range (1 = nothing within range; drones without LiDAR: 1)."""
        out = np.ones((self.nd, self.lidar_sectors))
        if self.lidar_sectors == 0:
            return out
        from skyemu.sensors.extension import sensors_of

        ext = sensors_of(self.sim)
        if ext is None or ext.lidar is None:
            return out
        li = ext.lidar
        for k, v in enumerate(li.vehicles):  # L LiDARs (≤ drones), set once per agent step
            if v < self.nd:
                s = li.sector_m[k, : li.nsec[k]] / li.range_m[k]
                out[v, : s.size] = np.minimum(np.nan_to_num(s, nan=1.0, posinf=1.0), 1.0)
        return out

    def radio(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """(rssi dBm (D,), snr dB (D,), serving station (D,) −1 none, recent PDR (D,), stations M)."""
        net = self.sim.extension(RadioView) if self.sim is not None else None
        nd = self.nd
        if net is None:
            return (
                np.full(nd, RSSI_FLOOR_DBM),
                np.full(nd, SNR_RANGE_DB[0]),
                np.full(nd, -1),
                np.zeros(nd),
                0,
            )
        rssi = np.clip(np.nan_to_num(net.rssi_dbm[:nd], neginf=RSSI_FLOOR_DBM), RSSI_FLOOR_DBM, 0.0)
        snr = np.clip(np.nan_to_num(net.snr_db[:nd], neginf=SNR_RANGE_DB[0]), *SNR_RANGE_DB)
        serving = np.where(net.connected[:nd], net.serving[:nd], -1)
        return rssi, snr, serving, self.pdr.copy(), len(net.coverage_radius_m)

    def stations(self) -> int:
        """Number of base stations of the scenario."""
        w = self.scenario.world
        return 0 if w is None else len(w.baseStations)

    def _net_counts(self) -> tuple[np.ndarray, np.ndarray]:
        net = self.sim.extension(TrafficView) if self.sim is not None else None
        if net is None:
            return np.zeros(self.nd), np.zeros(self.nd)
        return net.sent[: self.nd].astype(float), net.delivered[: self.nd].astype(float)

    def frame(self, lookat: np.ndarray) -> np.ndarray | None:
        """An (480, 640, 3) uint8 image of the offscreen camera looking at ``lookat`` (3,) m in
        ``rgb_array`` mode; None otherwise (``human``: the viewer extension draws as the simulation runs)."""
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model.mj, 480, 640)
            self._cam = mujoco.MjvCamera()
            self._cam.distance, self._cam.elevation, self._cam.azimuth = self.camera
        self._cam.lookat[:] = lookat
        self._renderer.update_scene(self.sim.state.data, self._cam)
        return self._renderer.render().copy()

    def _end_episode(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None

    def close(self) -> None:
        """End the episode's simulation and release the renderer."""
        self._end_episode()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
