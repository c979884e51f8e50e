"""``skyemu/Waypoints-v0``: fly through a sequence of gates in the procedural city, LiDAR in the observation.

The drone (the scenario's first drone; built-in: a 1.5 kg quad with a 16-sector LiDAR, 64 rays at 10
scans/s, 40 m range) starts on its hub pad; each episode draws ``gates`` waypoints from the seed, each
20–45 m from the previous one, 6–25 m high, at least 6 m from every building footprint (straight lines
between them may still cross buildings: that is what the LiDAR is for). A gate is passed within
``gate_radius`` m of its centre.

* Observation float32 (12 + 3 + 1 + S,): position relative to the current gate (m), roll, pitch, yaw (rad),
  velocity (m/s), angular velocity (rad/s, world); the next gate relative to the current one (m, zeros
  after the last); the fraction of gates left; LiDAR nearest distance per sector / range (1 = free),
  sector k centred k·360°/S counter-clockwise from the heading.
* Action float32 in [−1, 1]: mode ``velocity`` (default, × ``max_velocity`` m/s), ``position``, ``ctbr``,
  ``attitude`` or ``rotor`` (see :mod:`skyemu.envs.simdrive`).
* Reward: progress towards the current gate (m of distance gained) + 10 per gate passed − 10 on a collision.
* Terminated: a collision (any contact but a gentle landing, from MuJoCo contacts), all gates passed, or
  the battery cut-off. Truncated: ``max_seconds`` simulated (default 60 s) or leaving the world.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from skyemu.envs.simdrive import SIM_MODE_DIM, SimDrive, city_world, lidar_quad

GATE_REWARD = 10.0
COLLISION_PENALTY = 10.0


def builtin_scenario() -> dict[str, Any]:
    """The default Waypoints scenario: a 3 × 3-block procedural city and one LiDAR quad on a hub pad."""
    pads = [{"name": "hub", "kind": "hub", "pos": [15.0, 15.0, 0.0]}]
    return {
        "name": "waypoints",
        "duration": 3600,
        "seed": 0,
        "world": city_world(300.0, 7, 60.0, 35.0, pads),
        "spawn": [{"group": "A", "pads": ["hub"]}],
        "players": [lidar_quad(1.5, 30.0, 30.0, 11000, (40.0, 64, 16, 640.0))],
    }


class WaypointsEnv(gym.Env):
    """``skyemu/Waypoints-v0`` (see the module docstring).

    Args:
        scenario: a scenario (path, dict or Scenario) with a world and at least one drone; default the
            built-in city. action: action mode. gates: gates per episode. gate_radius: m.
        agent_hz: agent steps per second (default 5). max_seconds: episode length, s.
        max_velocity: m/s per unit velocity action. render_mode: None, ``rgb_array`` (offscreen camera) or
            ``human`` (the live viser view, real-time paced; port ``SKYEMU_VIEWER_PORT``, default 8080).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 5}  # noqa: RUF012

    def __init__(
        self,
        scenario: Any = None,
        action: str = "velocity",
        gates: int = 5,
        gate_radius: float = 3.0,
        agent_hz: float = 5.0,
        max_seconds: float = 60.0,
        max_velocity: float = 5.0,
        render_mode: str | None = None,
    ) -> None:
        raw = scenario if scenario is not None else builtin_scenario()
        self.drive = SimDrive.for_env(raw, action, agent_hz, max_velocity, render_mode, (25.0, -25.0, 135.0))
        scn = self.drive.scenario
        if scn.world is None:
            raise ValueError("Waypoints-v0 needs a scenario with a world section (buildings to fly between)")
        self.n_gates = int(gates)
        self.gate_radius = float(gate_radius)
        self.max_steps = round(max_seconds * agent_hz)
        S = self.drive.lidar_sectors
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(16 + S,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(SIM_MODE_DIM[action],), dtype=np.float32)
        self.render_mode = render_mode
        w = scn.world
        self.lo = np.array([w.origin[0], w.origin[1]])
        self.hi = self.lo + np.array(w.size)
        self.gates = np.zeros((self.n_gates, 3))

    # ------------------------------------------------------------------------------------------- gates
    def _draw_gates(self, start: np.ndarray) -> None:
        rng = self.np_random
        b = self.drive.model.buildings
        c = np.array([x.center for x in b]).reshape(-1, 2)
        half = np.array([np.array(x.size[:2]) / 2 * np.sqrt(2) for x in b]).reshape(-1, 2)  # any yaw
        prev = start
        k = 0
        tries = 0
        while k < self.n_gates:
            tries += 1
            if tries > 10_000:
                raise RuntimeError("no free space for gates in this world (too many buildings?)")
            ang = rng.uniform(0, 2 * np.pi)
            r = rng.uniform(20.0, 45.0)
            p = np.array([prev[0] + r * np.cos(ang), prev[1] + r * np.sin(ang), rng.uniform(6.0, 25.0)])
            if np.any(p[:2] < self.lo + 10) or np.any(p[:2] > self.hi - 10):
                continue
            if len(c) and np.any(np.all(np.abs(c - p[:2]) < half + 6.0, axis=1)):
                continue
            self.gates[k] = p
            prev = p
            k += 1

    # ------------------------------------------------------------------------------------------- API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        d = self.drive
        d.reset(int(self.np_random.integers(0, 2**31 - 1)))
        self._draw_gates(d.sim.state.pos_w[0].copy())
        self.k = 0
        self.steps = 0
        self.dist = float(np.linalg.norm(d.sim.state.pos_w[0] - self.gates[0]))
        return self._obs(), self._info()

    def _obs(self) -> np.ndarray:
        d = self.drive
        g = self.gates[min(self.k, self.n_gates - 1)]
        kin = d.kinematics(g[None, :])[0]
        nxt = self.gates[self.k + 1] - g if self.k + 1 < self.n_gates else np.zeros(3)
        left = np.array([(self.n_gates - self.k) / self.n_gates])
        return np.concatenate([kin, nxt, left, d.lidar()[0]]).astype(np.float32)

    def _info(self) -> dict[str, Any]:
        return {"gate": self.k, "gates": self.gates.copy(), "distance_m": self.dist}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        d = self.drive
        alive = np.ones(d.nd, dtype=bool)
        a = np.zeros((d.nd, self.action_space.shape[0]))
        a[0] = action
        d.act(a, alive)
        inc = d.advance()
        self.steps += 1
        pos = d.sim.state.pos_w[0]
        reward = 0.0
        dist = float(np.linalg.norm(pos - self.gates[self.k]))
        reward += self.dist - dist
        self.dist = dist
        passed = False
        if dist < self.gate_radius:
            reward += GATE_REWARD
            self.k += 1
            passed = True
            if self.k < self.n_gates:
                self.dist = float(np.linalg.norm(pos - self.gates[self.k]))
        crashed = bool(inc["collisions"][0] > 0)
        if crashed:
            reward -= COLLISION_PENALTY
        terminated = crashed or self.k >= self.n_gates or bool(inc["cutoff"][0])
        outside = bool(np.any(pos[:2] < self.lo) or np.any(pos[:2] > self.hi))
        truncated = not terminated and (self.steps >= self.max_steps or outside)
        info = {**self._info(), "passed": passed, "collision": crashed, "energy_j": float(inc["energy_j"][0])}
        return self._obs(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        return self.drive.frame(self.drive.sim.state.pos_w[0])

    def close(self) -> None:
        self.drive.close()
