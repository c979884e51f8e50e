"""``skyemu/Delivery-v0``: a PettingZoo ``ParallelEnv`` where every drone of a scenario is an agent,
with the radio of the simulated network in its observation.

Each agent works through a mission book: fly to the pickup pad (within ``reach_m`` of the point 0.5 m
above its top, slower than 1.5 m/s: the package is picked up), then to the customer pad (delivered), then
the next mission. Missions come from the scenario's ``logistics.missions`` (a mission naming a
``vehicle`` goes to that drone, others round-robin), else from its pickup and customer pads paired in name
order, assigned round-robin. The package is book-kept by the env (no package bodies: the logistics
centre is off, see :mod:`skyemu.envs.simdrive`).

Per agent:

* Observation float32 (12 + 2 + S + 3 + M + 1 + 1,): position relative to the current goal (m), roll,
  pitch, yaw (rad), velocity (m/s), angular velocity (rad/s, world); state of charge (0–1); carrying
  (0/1); LiDAR nearest distance per sector / range (S sectors; 1 = free); the radio from the simulated
  network — RSSI to the serving (else best) station / 100 dBm, SNR / 50 dB, the serving base station
  one-hot (M + 1 slots, slot 0 = none), the packet delivery ratio of the drone's own unicast messages
  (status reports) over the last agent step (kept when nothing was sent).
* Action float32 in [−1, 1]: ``velocity`` (default; world velocity set-point × ``max_velocity`` m/s) or
  any mode of :mod:`skyemu.envs.simdrive`.
* Reward: +10 per delivery, +2 per pickup, − ``energy_cost`` per kJ of battery energy used, − 10 for a
  collision (MuJoCo contacts; gentle landings do not count).
* Terminated: a collision or the battery cut-off (the agent leaves ``agents``). Truncated: ``max_seconds``
  simulated (default 120 s).
"""

from __future__ import annotations

import functools
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from skyemu.envs.simdrive import SIM_MODE_DIM, SimDrive, city_world, lidar_quad
from skyemu.scenario.schema import PAD_THICKNESS

DELIVERY_REWARD = 10.0
PICKUP_REWARD = 2.0
COLLISION_PENALTY = 10.0
SLOW_MS = 1.5


def builtin_scenario() -> dict[str, Any]:
    """Three LiDAR quads on a hub, three pickup and three customer pads in a 3 × 3-block city, one base
    station behind the buildings (links fade and break as drones fly), simulated 802.11g network."""
    # blocks span [50, 100], [120, 170], [190, 240] m; streets are centred at 40, 110, 180 and 250 m
    pads = [
        {"name": f"hub{k + 1}", "kind": "hub", "pos": [x, y, 0.0]}
        for k, (x, y) in enumerate([(10, 10), (10, 25), (25, 10)])
    ]
    for k, (x, y) in enumerate([(110, 110), (180, 110), (110, 180)]):
        pads.append({"name": f"pickup{k + 1}", "kind": "pickup", "pos": [x, y, 0.0]})
    for k, (x, y) in enumerate([(250, 250), (250, 110), (180, 250)]):
        pads.append({"name": f"customer{k + 1}", "kind": "customer", "pos": [x, y, 0.0]})
    players = lidar_quad(2.0, 40.0, 25.0, 10000, (30.0, 32, 8, 160.0))
    players["communicationFeatures"] = {"scriptName": "VehicleCommunication"}
    stations = [{"name": "bs0", "pos": [15.0, 250.0, 0.0], "mastHeight": 20.0}]
    return {
        "name": "delivery",
        "duration": 3600,
        "seed": 0,
        "world": city_world(260.0, 11, 50.0, 30.0, pads, baseStations=stations),
        "spawn": [{"group": "A", "pads": ["hub1", "hub2", "hub3"]}],
        "players": [players],
        "network": {
            "mode": "sim",
            "tickRate": 5.0,
            "statusInterval": 1.0,
            "propagation": {"model": "logDistance", "exp": 3.0, "buildings": True, "wallLoss": 12.0},
        },
    }


class DeliveryEnv(ParallelEnv):
    """``skyemu/Delivery-v0`` (see the module docstring).

    Args:
        scenario: path, dict, Scenario, or ``"delivery"`` (the built-in one). action: action mode.
        agent_hz: agent steps per simulated second (default 2). max_seconds: episode length, s.
        max_velocity: m/s per unit velocity action. reach_m: pad reach radius, m.
        energy_cost: reward per kJ used. render_mode: None, ``rgb_array`` (offscreen camera) or
            ``human`` (the live viser view, real-time paced; port ``SKYEMU_VIEWER_PORT``, default 8080).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "skyemu_delivery_v0",
        "render_modes": ["rgb_array", "human"],
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: Any = "delivery",
        action: str = "velocity",
        agent_hz: float = 2.0,
        max_seconds: float = 120.0,
        max_velocity: float = 8.0,
        reach_m: float = 2.5,
        energy_cost: float = 0.1,
        render_mode: str | None = None,
    ) -> None:
        raw = builtin_scenario() if isinstance(scenario, str) and scenario == "delivery" else scenario
        self.drive = SimDrive.for_env(raw, action, agent_hz, max_velocity, render_mode, (120.0, -45.0, 135.0))
        d = self.drive
        scn = d.scenario
        self.possible_agents = list(d.model.names[: d.nd])
        self.agents: list[str] = []
        self.render_mode = render_mode
        self.reach_m = float(reach_m)
        self.energy_cost = float(energy_cost)
        self.max_steps = round(max_seconds * agent_hz)
        self.n_stations = d.stations()
        self.S = d.lidar_sectors
        self.obs_dim = 12 + 2 + self.S + 3 + self.n_stations + 1
        self._book = self._mission_book(scn)
        self._adim = SIM_MODE_DIM[action]

    # --------------------------------------------------------------------------------------- missions
    def _mission_book(self, scn: Any) -> list[list[tuple[np.ndarray, np.ndarray]]]:
        pads = {p.name: p for p in (scn.world.pads if scn.world else [])}

        def point(name: str) -> np.ndarray:
            p = pads[name]
            return np.array([p.pos[0], p.pos[1], p.pos[2] + PAD_THICKNESS + 0.5])

        nd = self.drive.nd
        book: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in range(nd)]
        fixed = list(scn.logistics.missions) if scn.logistics is not None else []
        k = 0
        for m in fixed:
            if m.pickup not in pads or m.customer not in pads:
                continue
            i = self.possible_agents.index(m.vehicle) if m.vehicle in self.possible_agents else k % nd
            k += m.vehicle not in self.possible_agents
            book[i].append((point(m.pickup), point(m.customer)))
        if not any(book):
            ups = sorted(n for n, p in pads.items() if p.kind == "pickup")
            downs = sorted(n for n, p in pads.items() if p.kind == "customer")
            for j in range(max(len(ups), len(downs), 0) if ups and downs else 0):
                book[j % nd].append((point(ups[j % len(ups)]), point(downs[j % len(downs)])))
        if not any(book):
            raise ValueError(
                "the scenario has no missions for Delivery-v0: add pickup and customer pads to world.pads "
                "or logistics.missions"
            )
        for i in range(nd):  # an agent without its own missions shares the others' in turn
            if not book[i]:
                flat = [m for b in book for m in b]
                book[i] = [flat[i % len(flat)]]
        return book

    def _goal(self, i: int) -> np.ndarray:
        up, down = self._book[i][self._mission[i] % len(self._book[i])]
        return down if self._carrying[i] else up

    # --------------------------------------------------------------------------------------- spaces
    @functools.cache  # noqa: B019 (PettingZoo wants the same space object per agent)
    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(self.obs_dim,), dtype=np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self._adim,), dtype=np.float32)

    # ------------------------------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if seed is not None or not hasattr(self, "_rng"):
            self._rng = np.random.default_rng(seed)
        d = self.drive
        d.reset(int(self._rng.integers(0, 2**31 - 1)))
        nd = d.nd
        self.agents = list(self.possible_agents)
        self._alive = np.ones(nd, dtype=bool)
        self._mission = np.zeros(nd, dtype=np.int64)
        self._carrying = np.zeros(nd, dtype=bool)
        self._delivered = np.zeros(nd, dtype=np.int64)
        self.steps = 0
        obs = self._observe()
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}, {
            a: self._info(i) for i, a in enumerate(self.possible_agents)
        }

    def _observe(self) -> np.ndarray:
        d = self.drive
        nd = d.nd
        goals = np.array([self._goal(i) for i in range(nd)])
        kin = d.kinematics(goals)
        rssi, snr, serving, pdr, _m = d.radio()
        onehot = np.zeros((nd, self.n_stations + 1))
        onehot[np.arange(nd), np.clip(serving, -1, self.n_stations - 1) + 1] = 1.0
        st = d.sim.state
        return np.concatenate(
            [
                kin,
                st.soc[:, None],
                self._carrying[:, None].astype(float),
                d.lidar(),
                rssi[:, None] / 100.0,
                snr[:, None] / 50.0,
                onehot,
                pdr[:, None],
            ],
            axis=1,
        ).astype(np.float32)

    def _info(self, i: int) -> dict[str, Any]:
        return {
            "deliveries": int(self._delivered[i]),
            "carrying": bool(self._carrying[i]),
            "goal": self._goal(i).tolist(),
        }

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        d = self.drive
        nd = d.nd
        a = np.zeros((nd, self._adim))
        for i, name in enumerate(self.possible_agents):
            if self._alive[i] and name in actions:
                a[i] = actions[name]
        d.act(a, self._alive)
        inc = d.advance()
        self.steps += 1
        st = d.sim.state
        reward = -self.energy_cost * inc["energy_j"] / 1000.0
        for i in range(nd):
            if not self._alive[i]:
                continue
            g = self._goal(i)
            near = np.linalg.norm(st.pos_w[i] - g) < self.reach_m and np.linalg.norm(st.vel_w[i]) < SLOW_MS
            if near and not self._carrying[i]:
                self._carrying[i] = True
                reward[i] += PICKUP_REWARD
            elif near:
                self._carrying[i] = False
                self._delivered[i] += 1
                self._mission[i] += 1
                reward[i] += DELIVERY_REWARD
        crashed = inc["collisions"] > 0
        reward -= COLLISION_PENALTY * crashed
        term = (crashed | inc["cutoff"]) & self._alive
        trunc = np.full(nd, self.steps >= self.max_steps) & self._alive & ~term
        obs = self._observe()
        live = [name for i, name in enumerate(self.possible_agents) if self._alive[i]]
        out = (
            {n: obs[self.possible_agents.index(n)] for n in live},
            {n: float(reward[self.possible_agents.index(n)]) for n in live},
            {n: bool(term[self.possible_agents.index(n)]) for n in live},
            {n: bool(trunc[self.possible_agents.index(n)]) for n in live},
            {
                n: {
                    **self._info(self.possible_agents.index(n)),
                    "collision": bool(crashed[self.possible_agents.index(n)]),
                }
                for n in live
            },
        )
        self._alive &= ~(term | trunc)
        self.agents = [n for i, n in enumerate(self.possible_agents) if self._alive[i]]
        return out

    def state(self) -> np.ndarray:
        """Global state: every agent's observation, stacked (D, obs_dim)."""
        return self._observe()

    def render(self) -> np.ndarray | None:
        return self.drive.frame(self.drive.sim.state.pos_w.mean(axis=0))

    def close(self) -> None:
        self.drive.close()


def parallel_env(scenario: Any = "delivery", **kwargs: Any) -> DeliveryEnv:
    """PettingZoo-style constructor: ``skyemu.envs.delivery.parallel_env(scenario=...)``."""
    return DeliveryEnv(scenario=scenario, **kwargs)
