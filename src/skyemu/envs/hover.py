"""``skyemu/Hover-v0``: gym-pybullet-drones' ``HoverAviary`` task on skyemu's batched flight core.

Task (as HoverAviary defines it): a Crazyflie 2.x starts at rest at (0, 0, 0.1125) m, level; physics
240 Hz, agent 30 Hz (8 physics steps per action); target p* = (0, 0, 1) m. The drone is skyemu's
``crazyflie2`` airframe preset flown by HoverAviary's plant (``plant="pyb"``: rotor speeds follow the
command at once, no drag, as gym-pybullet-drones' ``Physics.PYB``); ``plant="preset"`` turns on the preset's
72 ms motor lag and rotor drag (:data:`PLANTS`).

* Observation: float32 (12 + 15·A,): position (m, sub-env frame), roll, pitch, yaw (rad), velocity
  (m/s), angular velocity (rad/s, world) — then the last 15 actions (half a second at 30 Hz), oldest
  first, A = action dimension of the mode.
* Action: float32 (A,) in [−1, 1]; default mode ``rotor``: ω_k = ω_hover·(1 + 0.05·a_k) (HoverAviary's
  ``RPM``); ``rotor1d`` is its ``ONE_D_RPM``; see :mod:`skyemu.envs.core` for the other modes.
* Reward per step: max(0, 2 − ‖p − p*‖⁴).
* Terminated: ‖p − p*‖ < 10⁻⁴ m. Truncated: |x| > 1.5 m, |y| > 1.5 m, z > 2 m, |roll| > 0.4 rad,
  |pitch| > 0.4 rad, or time out: HoverAviary tests ``physics steps / 240 > 8`` with the step counter of
  *before* the action, so an episode that does not end early lasts 242 actions (maximum return 484).

``init_noise`` (default 0: HoverAviary's fixed start) adds a uniform offset of ±init_noise m to the start
position (height kept ≥ the resting height) and ±init_noise/2 rad to roll, pitch and yaw, drawn from the
episode's seed — so seeding has something to reproduce.

:class:`HoverEnv` is one drone; :class:`HoverVectorEnv` is ``num_envs`` drones in one MuJoCo model (a
native ``gymnasium.vector.VectorEnv``); both run the same batched code, so sub-env k of a vector env
seeded ``s`` reproduces a single env seeded ``s + k`` step for step.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from skyemu.envs._kernels import episode_uniform, hover_outputs, kinematic_obs
from skyemu.envs.core import MODE_DIM, MODES, ActionScale, DroneBatch
from skyemu.envs.render import BatchRenderer
from skyemu.model.airframe import Airframe, airframe
from skyemu.model.airframes import preset_features
from skyemu.scenario.schema import DroneFeatures

#: Crazyflie 2.x: skyemu's airframe preset ``crazyflie2`` (skyemu.scenario.airframes; from
#: gym-pybullet-drones' cf2x.urdf: 27 g, arm 39.7 mm, k_f 3.16e-10 N/rpm², k_m 7.94e-12 N·m/rpm²,
#: thrust-to-weight 2.25, J = diag(1.4, 1.4, 2.17)·10⁻⁵ kg·m², rotor drag; motor time constant 72 ms
#: after RotorPy).
CRAZYFLIE2_PRESET = "crazyflie2"

#: The plants Hover-v0 can fly, as playerFeatures applied over the preset (``plant=``):
#:
#: * ``"pyb"`` (default): gym-pybullet-drones' ``Physics.PYB``, the plant HoverAviary uses — the rotor
#:   speeds follow the command within the physics step (BaseAviary applies k_f·rpm² of the action at every
#:   PyBullet step: no motor dynamics) and no aerodynamic drag. skyemu's motor model takes its shortest
#:   time constant, 0.1 ms: 1 − exp(−(1/240)/10⁻⁴) rounds to 1, so ω equals the command at every step.
#: * ``"preset"``: the ``crazyflie2`` preset exactly as a scenario with ``"airframe": "crazyflie2"`` flies it
#:   (72 ms motor lag, rotor H-force drag).
PLANTS: dict[str, dict[str, Any]] = {
    "pyb": {"motorTimeConstant": 1e-4, "rotorDrag": 0.0, "rotorDragZ": 0.0},
    "preset": {},
}

PHYSICS_HZ = 240
AGENT_HZ = 30
EPISODE_S = 8.0
TARGET = np.array([0.0, 0.0, 1.0])
START = np.array([0.0, 0.0, 0.1125])  #: m: collision half-height 0.0125 + 0.1 (BaseAviary's INIT_XYZS)
BUFFER = AGENT_HZ // 2  #: actions kept in the observation (half a second)
N_KIN = 12


def crazyflie_features(plant: str = "pyb", features: dict[str, Any] | None = None) -> dict[str, Any]:
    """playerFeatures of Hover-v0's Crazyflie: the ``crazyflie2`` preset, then the ``plant``'s keys
    (:data:`PLANTS`), then ``features`` — the same dict a scenario entry ``{"airframe": "crazyflie2",
    "playerFeatures": ...}`` would hold."""
    if plant not in PLANTS:
        raise ValueError(f"plant {plant!r}: use one of {', '.join(PLANTS)}")
    return {**preset_features(CRAZYFLIE2_PRESET), **PLANTS[plant], **(features or {})}


def crazyflie_airframe(features: dict[str, Any] | None = None, plant: str = "pyb") -> Airframe:
    """The Crazyflie 2.x airframe of :func:`crazyflie_features`, with HoverAviary's collision half-height
    (12.5 mm: the start height and the ground contact depend on it)."""
    f = DroneFeatures(**crazyflie_features(plant, features))
    return replace(airframe(f), half_size=(0.045, 0.045, 0.0125))


class HoverBatch:
    """The Hover task over a :class:`DroneBatch`: observation, reward, termination, seeded resets.

    Args:
        n: sub-environments. action: mode (``MODES``). init_noise: see module docstring.
        features: playerFeatures overriding the Crazyflie's. scale: action scaling.
        plant: ``"pyb"`` (HoverAviary's instant motors, no drag; the default) or ``"preset"`` (the
            ``crazyflie2`` preset's 72 ms motor lag and rotor drag), see :data:`PLANTS`.
    """

    def __init__(
        self,
        n: int,
        action: str = "rotor",
        init_noise: float = 0.0,
        features: dict[str, Any] | None = None,
        scale: ActionScale | None = None,
        plant: str = "pyb",
    ) -> None:
        if action not in MODES:
            raise ValueError(f"unknown action mode {action!r}; choose one of {', '.join(MODES)}")
        self.core = DroneBatch(
            crazyflie_airframe(features, plant), n, action, PHYSICS_HZ, PHYSICS_HZ // AGENT_HZ, scale=scale
        )
        self.n = n
        self.adim = MODE_DIM[action]
        self.obs_dim = N_KIN + BUFFER * self.adim
        self.init_noise = float(init_noise)
        self.obs = np.zeros((n, self.obs_dim))
        self.steps = np.zeros(n, dtype=np.int64)
        self.seed = np.zeros(n, dtype=np.uint64)
        self.episode = np.zeros(n, dtype=np.uint64)
        self._noise = np.zeros((n, 6))
        self._bad = np.zeros(n, dtype=np.bool_)
        # truncated once steps > max_steps: 8(k − 1)/240 > 8 ⇔ k > 241 (HoverAviary's counter lags one step)
        self.max_steps = int(EPISODE_S * AGENT_HZ) + 1

    def reset(self, idx: np.ndarray) -> None:
        """Start a new episode for sub-envs ``idx`` (their seed/episode counters already set)."""
        pos = np.tile(START, (idx.size, 1))
        rpy = np.zeros((idx.size, 3))
        if self.init_noise > 0.0 and idx.size:
            u = self._noise[: idx.size]
            episode_uniform(self.seed, self.episode, idx, u)
            pos += self.init_noise * u[:, 0:3]
            pos[:, 2] = np.maximum(pos[:, 2], START[2] - 0.1)
            rpy = 0.5 * self.init_noise * u[:, 3:6]
        self.core.reset(idx, pos, rpy)
        self.steps[idx] = 0
        self.obs[idx, N_KIN:] = 0.0
        self._observe()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every sub-env one agent step; returns (reward (N,), terminated (N,), truncated (N,))."""
        a = self.core.command(np.asarray(action).reshape(self.n, self.adim))
        buf = self.obs[:, N_KIN:]
        buf[:, : -self.adim] = buf[:, self.adim :].copy()
        buf[:, -self.adim :] = a
        self.core.advance()
        self.steps += 1
        reward, terminated, truncated = np.empty(self.n), np.empty(self.n, bool), np.empty(self.n, bool)
        nbad = self._outputs(reward, terminated, truncated)
        if nbad:  # a diverged drone: restart it so that it cannot poison the shared MuJoCo state
            bad = self._bad.copy()
            idx = np.nonzero(bad)[0]
            self.core.reset(idx, np.tile(START, (idx.size, 1)), np.zeros((idx.size, 3)))
            self._outputs(reward, terminated, truncated)  # its restart's observation and reward
            truncated |= bad
        return reward, terminated, truncated

    def _outputs(self, reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> int:
        c = self.core
        return hover_outputs(
            c.pos_w,
            c.quat_w,
            c.vel_w,
            c.omega_b,
            c.origin_w,
            TARGET,
            self.steps > self.max_steps,
            self.obs,
            reward,
            terminated,
            truncated,
            self._bad,
        )

    def _observe(self) -> None:
        c = self.core
        kinematic_obs(c.pos_w, c.quat_w, c.vel_w, c.omega_b, c.origin_w, self.obs)

    def spaces(self) -> tuple[spaces.Box, spaces.Box]:
        """(observation space, action space) of one sub-env."""
        lo = np.full(self.obs_dim, -np.inf, dtype=np.float32)
        hi = np.full(self.obs_dim, np.inf, dtype=np.float32)
        lo[N_KIN:], hi[N_KIN:] = -1.0, 1.0
        obs = spaces.Box(lo, hi, dtype=np.float32)
        act = spaces.Box(-1.0, 1.0, shape=(self.adim,), dtype=np.float32)
        return obs, act


def _seed_of(seed: int | None, rng: np.random.Generator) -> int:
    return int(seed) if seed is not None else int(rng.integers(0, 2**62))


class _Rendering:
    """``render()`` of the Hover envs (single and vector): sub-env 0's drone; the renderer is made on use."""

    render_mode: str | None
    task: HoverBatch
    _renderer: BatchRenderer | None

    def render(self) -> np.ndarray | None:
        """(480, 640, 3) uint8 frame (``rgb_array``), or an update of the web view (``human``: None)."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = BatchRenderer(self.task.core, self.render_mode)
        return self._renderer.render(0)

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class HoverEnv(_Rendering, gym.Env):
    """``skyemu/Hover-v0``, one drone (see the module docstring for spaces, reward and limits).

    Args:
        action: ``rotor`` (default), ``rotor1d``, ``ctbr``, ``attitude``, ``velocity`` or ``position``.
        init_noise: start-state spread (0 = HoverAviary's fixed start). render_mode: None, ``rgb_array``
            (offscreen MuJoCo camera) or ``human`` (the viser web viewer). features: playerFeatures
            overriding the Crazyflie's. scale: :class:`~skyemu.envs.core.ActionScale`. plant: ``"pyb"``
            (HoverAviary's plant, the default) or ``"preset"`` (motor lag and rotor drag), :data:`PLANTS`.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": AGENT_HZ}  # noqa: RUF012

    def __init__(
        self,
        action: str = "rotor",
        init_noise: float = 0.0,
        render_mode: str | None = None,
        features: dict[str, Any] | None = None,
        scale: ActionScale | None = None,
        plant: str = "pyb",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: use None, 'rgb_array' or 'human'")
        self.task = HoverBatch(1, action, init_noise, features, scale, plant)
        self.observation_space, self.action_space = self.task.spaces()
        self.render_mode = render_mode
        self._renderer: BatchRenderer | None = None
        self._seeded = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        t = self.task
        if seed is not None or not self._seeded:
            t.seed[0] = np.uint64(_seed_of(seed, self.np_random))
            t.episode[0] = 0
            self._seeded = True
        else:
            t.episode[0] += np.uint64(1)
        t.reset(np.array([0]))
        if self.render_mode == "human":
            self.render()
        return t.obs[0].astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        r, te, tr = self.task.step(np.asarray(action)[None])
        if self.render_mode == "human":
            self.render()
        return self.task.obs[0].astype(np.float32), float(r[0]), bool(te[0]), bool(tr[0]), {}

    def close(self) -> None:
        self._close_renderer()


_AUTORESET = {
    "next_step": AutoresetMode.NEXT_STEP,
    "same_step": AutoresetMode.SAME_STEP,
    "disabled": AutoresetMode.DISABLED,
}


def _autoreset_mode(mode: str | AutoresetMode) -> AutoresetMode:
    """An :class:`AutoresetMode` from itself or ``"next_step"``, ``"same_step"``, ``"disabled"``."""
    if isinstance(mode, AutoresetMode):
        return mode
    key = str(mode).lower().replace("-", "_")
    if key not in _AUTORESET:
        try:
            return AutoresetMode(mode)
        except ValueError:
            raise ValueError(f"autoreset_mode {mode!r}: use one of {', '.join(_AUTORESET)}") from None
    return _AUTORESET[key]


class HoverVectorEnv(_Rendering, VectorEnv):
    """``num_envs`` Hover sub-environments as drones of one batched simulation (no loop over sub-envs).

    Autoreset: ``autoreset_mode`` ``"next_step"`` (Gymnasium's default: the step after an episode ends
    returns that sub-env's reset observation with reward 0 and its action ignored), ``"same_step"``
    (reset at once; the last observation in ``infos["final_obs"]``, mask ``infos["_final_obs"]``) or
    ``"disabled"`` (reset with ``reset(options={"reset_mask": mask})``).
    Seeding: ``reset(seed=s)`` seeds sub-env k with ``s + k``. Other arguments as :class:`HoverEnv`.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": AGENT_HZ, "autoreset_mode": None}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        action: str = "rotor",
        init_noise: float = 0.0,
        render_mode: str | None = None,
        features: dict[str, Any] | None = None,
        scale: ActionScale | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        plant: str = "pyb",
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be ≥ 1 (got {num_envs})")
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = num_envs
        self.task = HoverBatch(num_envs, action, init_noise, features, scale, plant)
        self.single_observation_space, self.single_action_space = self.task.spaces()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        self._renderer: BatchRenderer | None = None
        self._pending = np.zeros(num_envs, dtype=np.bool_)
        self._seeded = False
        self._all = np.arange(num_envs)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        t = self.task
        mask = None if options is None else options.get("reset_mask")
        idx = self._all if mask is None else np.nonzero(np.asarray(mask, dtype=bool))[0]
        if seed is not None:
            self._np_random, _ = gym.utils.seeding.np_random(seed if isinstance(seed, int) else seed[0])
            seeds = np.asarray(seed if not isinstance(seed, int) else seed + self._all, dtype=np.uint64)
            t.seed[idx] = seeds[idx] if seeds.size == self.num_envs else seeds
            t.episode[idx] = 0
            self._seeded = True
        elif not self._seeded:
            base = _seed_of(None, self.np_random)
            t.seed[:] = (base + self._all).astype(np.uint64)
            t.episode[:] = 0
            self._seeded = True
        else:
            t.episode[idx] += np.uint64(1)
        t.reset(idx)
        self._pending[idx] = False
        return t.obs.astype(np.float32), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        t = self.task
        reward, terminated, truncated = t.step(actions)
        infos: dict[str, Any] = {}
        mode = self.autoreset_mode
        if mode == AutoresetMode.NEXT_STEP:
            pend = np.nonzero(self._pending)[0]
            if pend.size:
                t.episode[pend] += np.uint64(1)
                t.reset(pend)
                reward[pend] = 0.0
                terminated[pend] = False
                truncated[pend] = False
            self._pending = terminated | truncated
        elif mode == AutoresetMode.SAME_STEP:
            done = terminated | truncated
            if done.any():
                infos["final_obs"] = t.obs.astype(np.float32)
                infos["_final_obs"] = done.copy()
                idx = np.nonzero(done)[0]
                t.episode[idx] += np.uint64(1)
                t.reset(idx)
        if self.render_mode == "human":
            self.render()
        return t.obs.astype(np.float32), reward, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        self._close_renderer()
