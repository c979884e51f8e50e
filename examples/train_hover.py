"""Train a hover policy on ``skyemu/Hover-v0`` with Stable-Baselines3 PPO on the native vector env.

Needs the ``[train]`` extra (``pip install 'skyemu[rl,train]'``). Stops when the deterministic policy's
mean episode reward over ``--eval-episodes`` evaluation episodes reaches ``--target`` (474: the threshold
gym-pybullet-drones' learn.py stops at for HoverAviary with the ONE_D_RPM action, here ``rotor1d``), or
after ``--timesteps``. ``--plant pyb`` (default) is HoverAviary's plant, ``--plant preset`` the crazyflie2
preset's motor lag and rotor drag. Writes ``<out>/policy.zip``, ``<out>/learning_curve.csv``
(timesteps, wall s, eval reward) and ``<out>/learning_curve.png``.

    python examples/train_hover.py --out runs/hover-ppo
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import skyemu.envs  # noqa: F401  (registers skyemu/Hover-v0)

try:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecEnv
except ImportError:  # pragma: no cover - optional extra
    raise SystemExit("train_hover.py needs Stable-Baselines3: pip install 'skyemu[rl,train]'") from None


class NativeVecEnv(VecEnv):
    """Stable-Baselines3's VecEnv interface over a skyemu native vector env (same-step autoreset)."""

    def __init__(self, env: gym.vector.VectorEnv) -> None:
        self.env = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if getattr(self, "_seeds", None) and self._seeds[0] is not None else None
        obs, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rew, term, trunc, info = self.env.step(self._actions)
        done = term | trunc
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            final = info["final_obs"]
            for i in np.nonzero(done)[0]:  # only the sub-envs that ended (SB3 wants per-env dicts)
                infos[i] = {
                    "terminal_observation": final[i],
                    "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                }
        return obs, rew.astype(np.float32), done, infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.env, attr_name)] * self.num_envs

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        return [getattr(self.env, method_name)(*args, **kwargs)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * self.num_envs


def evaluate(
    model: PPO, action: str, episodes: int, seed: int, features: dict | None = None, plant: str = "pyb"
) -> float:
    """Mean return of the deterministic policy over ``episodes`` episodes (one batched env per episode)."""
    env = gym.make_vec(
        "skyemu/Hover-v0",
        num_envs=episodes,
        vectorization_mode="vector_entry_point",
        action=action,
        autoreset_mode="disabled",
        features=features,
        plant=plant,
    )
    obs, _ = env.reset(seed=seed)
    ret = np.zeros(episodes)
    alive = np.ones(episodes, dtype=bool)
    while alive.any():
        a, _ = model.predict(obs, deterministic=True)
        obs, r, te, tr, _ = env.step(a)
        ret += r * alive
        alive &= ~(te | tr)
    env.close()
    return float(ret.mean())


class EvalStop(BaseCallback):
    """Evaluate every ``every`` timesteps; log the curve; stop at ``target``."""

    def __init__(
        self,
        action: str,
        every: int,
        episodes: int,
        target: float,
        log: list[dict[str, float]],
        out: Path,
        features: dict | None,
        plant: str,
    ) -> None:
        super().__init__()
        self.action, self.every, self.episodes, self.target, self.log = action, every, episodes, target, log
        self.out, self.features, self.plant = out, features, plant
        self.next = every
        self.best = -np.inf
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps < self.next:
            return True
        self.next += self.every
        r = evaluate(self.model, self.action, self.episodes, 10_000, self.features, self.plant)
        row = {"timesteps": self.num_timesteps, "wall_s": time.perf_counter() - self.t0, "eval_reward": r}
        self.log.append(row)
        print(json.dumps(row), flush=True)
        _write_curve(self.log, self.out / "learning_curve.csv")
        if r > self.best:  # keep the best policy so far (an interrupted run still has it)
            self.best = r
            self.model.save(self.out / "policy.zip")
        return r < self.target


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("runs/hover-ppo"))
    ap.add_argument("--action", default="rotor1d", help="action mode (rotor1d = HoverAviary's ONE_D_RPM)")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--n-steps", type=int, default=128, help="PPO rollout length per sub-env")
    ap.add_argument("--timesteps", type=int, default=3_000_000)
    ap.add_argument("--target", type=float, default=474.0)
    ap.add_argument("--eval-every", type=int, default=20_000)
    ap.add_argument("--eval-episodes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument(
        "--plant",
        default="pyb",
        choices=["pyb", "preset"],
        help="pyb: HoverAviary's plant (instant motors, no drag); preset: 72 ms motor lag + rotor drag",
    )
    ap.add_argument(
        "--motor-time-constant",
        type=float,
        default=None,
        help="override the plant's motor lag, s (e.g. 0.02)",
    )
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    features = None if args.motor_time_constant is None else {"motorTimeConstant": args.motor_time_constant}
    venv = gym.make_vec(
        "skyemu/Hover-v0",
        num_envs=args.num_envs,
        vectorization_mode="vector_entry_point",
        action=args.action,
        autoreset_mode="same_step",
        features=features,
        plant=args.plant,
    )
    env = NativeVecEnv(venv)
    env.seed(args.seed)
    model = PPO(
        "MlpPolicy", env, n_steps=args.n_steps, batch_size=512, seed=args.seed, verbose=0, device="cpu"
    )
    log: list[dict[str, float]] = []
    t0 = time.perf_counter()
    model.learn(
        total_timesteps=args.timesteps,
        callback=EvalStop(
            args.action, args.eval_every, args.eval_episodes, args.target, log, args.out, features, args.plant
        ),
    )
    wall = time.perf_counter() - t0
    if not (args.out / "policy.zip").exists():
        model.save(args.out / "policy.zip")
    _write_curve(log, args.out / "learning_curve.csv")
    reached = next((r for r in log if r["eval_reward"] >= args.target), None)
    summary = {
        "library": "stable-baselines3 PPO",
        "action": args.action,
        "plant": args.plant,
        "motor_time_constant_s": args.motor_time_constant,
        "num_envs": args.num_envs,
        "n_steps": args.n_steps,
        "timesteps": int(model.num_timesteps),
        "wall_s": round(wall, 1),
        "target": args.target,
        "reached_at_timesteps": reached["timesteps"] if reached else None,
        "reached_at_wall_s": round(reached["wall_s"], 1) if reached else None,
        "best_eval_reward": max((r["eval_reward"] for r in log), default=None),
    }
    (args.out / "train_summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))
    _plot(log, args.target, args.out / "learning_curve.png", f"PPO on skyemu/Hover-v0 (plant {args.plant!r})")


def _write_curve(log: list[dict[str, float]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["timesteps", "wall_s", "eval_reward"])
        w.writeheader()
        w.writerows(log)


def _plot(log: list[dict[str, float]], target: float, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    ax.plot([r["timesteps"] for r in log], [r["eval_reward"] for r in log], marker=".")
    ax.axhline(target, color="tab:red", ls="--", lw=1, label=f"target {target:g}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("mean evaluation return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    if log:
        top = ax.secondary_xaxis(
            "top",
            functions=(
                lambda x: np.interp(x, [r["timesteps"] for r in log], [r["wall_s"] for r in log]),
                lambda s: np.interp(s, [r["wall_s"] for r in log], [r["timesteps"] for r in log]),
            ),
        )
        top.set_xlabel("wall clock, s")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    main()
