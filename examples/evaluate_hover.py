"""Replay a trained hover policy into a run folder that ``skyemu view`` shows.

Runs the policy (``examples/train_hover.py``'s ``policy.zip``) deterministically on ``skyemu/Hover-v0``
for ``--episodes`` episodes and records every agent step (30 Hz) as a skyemu run: ``scenario.resolved.json``
(one Crazyflie 2.x on a pad at the origin), ``telemetry.parquet`` (pose, velocity, target (0, 0, 1) m),
``events.jsonl`` (episode starts and ends with their returns) and ``summary.json``. Then:

    skyemu view runs/hover-eval

Needs the ``[train]`` extra (Stable-Baselines3) to load the policy.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import skyemu.envs  # noqa: F401
from skyemu.envs.hover import AGENT_HZ, CRAZYFLIE2_PRESET, TARGET
from skyemu.model.world import compile_world
from skyemu.scenario import from_dict
from skyemu.sim.recorder import Recorder
from skyemu.sim.state import WorldState


def hover_scenario() -> dict:
    """A one-Crazyflie scenario whose world matches Hover-v0 (a flat ground, a pad at the origin)."""
    return {
        "name": "hover-eval",
        "duration": 60,
        "world": {
            "size": [10, 10],
            "origin": [-5, -5],
            "pads": [{"name": "pad", "kind": "hub", "pos": [0, 0, 0], "size": 0.3}],
        },
        "spawn": [{"group": "A", "pads": ["pad"]}],
        "physics": {"timestep": 1 / 240, "controlRate": 240, "behaviorRate": 30, "telemetryRate": 30},
        "players": [{"prefabName": "prefabDrone1Camera", "group": "A", "airframe": CRAZYFLIE2_PRESET}],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", type=Path, default=Path("runs/hover-ppo/policy.zip"))
    ap.add_argument("--action", default="rotor1d")
    ap.add_argument("--plant", default="pyb", choices=["pyb", "preset"], help="as train_hover.py's --plant")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/hover-eval"))
    args = ap.parse_args()
    try:
        from stable_baselines3 import PPO
    except ImportError:
        raise SystemExit(
            "evaluate_hover.py needs Stable-Baselines3: pip install 'skyemu[rl,train]'"
        ) from None
    if not args.policy.is_file():
        raise SystemExit(f"no policy at {args.policy}: train one with examples/train_hover.py")
    model = PPO.load(args.policy, device="cpu")
    scn, _ = from_dict(hover_scenario())
    world = compile_world(scn)
    state = WorldState(world)
    rec = Recorder(args.out, state, scn.model_dump(mode="json"), AGENT_HZ, scn.outputs.flushInterval)
    state.target[0, 0:3] = TARGET
    env = gym.make("skyemu/Hover-v0", action=args.action, plant=args.plant)
    core = env.unwrapped.task.core
    t = 0.0
    returns = []
    for ep in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + ep)
        rec.event(t, "episode_start", episode=ep)
        ret, done = 0.0, False
        while not done:
            state.pos_w[0] = core.pos_w[0] - core.origin_w[0]
            state.quat_w[0] = core.quat_w[0]
            state.vel_w[0] = core.vel_w[0]
            state.omega_b[0] = core.omega_b[0]
            state.thrust[0] = core.thrust[0]
            rec.telemetry(t)
            action, _ = model.predict(obs, deterministic=True)
            obs, r, te, tr, _ = env.step(action)
            ret += r
            done = te or tr
            t += 1.0 / AGENT_HZ
        returns.append(ret)
        rec.event(t, "episode_end", episode=ep, episode_return=round(ret, 3), terminated=bool(te))
    summary = {
        "episodes": args.episodes,
        "returns": [round(x, 3) for x in returns],
        "mean_return": round(float(np.mean(returns)), 3),
        "policy": str(args.policy),
        "plant": args.plant,
    }
    rec.close(summary)
    print(json.dumps({"run": str(args.out), **summary}))


if __name__ == "__main__":
    main()
