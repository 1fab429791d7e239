"""Learning-rate sweep of PPO on the thumb-wrist environment: the paper's 0.03 against smaller ones.

Trains the default thumb-wrist setup on ``amp06_013.wav`` once per learning rate (same seed and
budget; constant rate unless ``--schedule linear``; no checkpoint selection), then writes the learning curves (episode reward, smoothed) to ``--out`` (PNG) and the
figures per rate (final mean reward, policy entropy, fraction of episodes with one strike) to a
JSON file next to it.

Run: ``.venv/bin/python plugins/xylophone_psyonic/scripts/lr_sweep.py --steps 30000 \
--rates 0.03 0.01 0.003 0.0003 --out plugins/xylophone_psyonic/docs/lr_sweep.png``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def train(rate: float, steps: int, seed: int, schedule: str = "constant") -> dict:
    """One training run; returns its learning curve and final figures."""
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.types import Audio, Target
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import read_reference
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.learner import PPOLearner
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm

    # the raw effect of the rate: no checkpoint selection (the last policy is measured)
    config = XylophoneConfig(train_steps=steps, learning_rate=rate, twinkle=False,
                             learning_rate_schedule=schedule, checkpoint_every_steps=0)
    xylophone, arm = Xylophone(config), PsyonicArm(config)
    world = World(MujocoBackend(), xylophone, arm, seed=seed, timestep_s=config.timestep_s)
    learner = PPOLearner(config, xylophone, arm, StrikePercepts(config))
    target = Audio(read_reference("amp06_013.wav", 44100).astype(np.float32))
    learner.explore(world, Target(target, ()), RunContext(seed, np.random.default_rng(seed), SILENT, Path(".")))
    curve = learner.log.episodes
    rewards = [c["reward"] for c in curve]
    tail = curve[-100:]
    import torch

    with torch.no_grad():
        entropy = float(learner.policy.get_distribution(torch.zeros((1, 4))).entropy().mean())
    return {"learning_rate": rate, "rewards": rewards,
            "final_mean_reward": float(np.mean([c["reward"] for c in tail])),
            "final_single_strike_fraction": float(np.mean([c["strikes"] == 1 for c in tail])),
            "policy_entropy_at_zero_obs": entropy}


def main() -> int:
    parser = argparse.ArgumentParser(description="PPO learning-rate sweep")
    parser.add_argument("--steps", type=int, default=30000)
    parser.add_argument("--rates", type=float, nargs="+", default=[0.03, 0.01, 0.003, 0.0003])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("lr_sweep.png"))
    parser.add_argument("--schedule", choices=("constant", "linear"), default="constant",
                        help="constant (the paper's single rate, default) or linear decay to 0")
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = [train(rate, args.steps, args.seed, args.schedule) for rate in args.rates]
    fig, ax = plt.subplots(figsize=(8, 4))
    for r in results:
        rewards = np.asarray(r["rewards"])
        k = min(30, len(rewards))
        smooth = np.convolve(rewards, np.ones(k) / k, mode="valid")
        ax.plot(np.arange(len(smooth)) + k - 1, smooth, label=f"lr {r['learning_rate']:g}")
    ax.set_xlabel("training episode")
    ax.set_ylabel("episode reward (30-episode mean)")
    ax.set_title(f"PPO learning rate ({args.schedule}), thumb-wrist on amp06_013.wav, "
                 f"{args.steps} steps, seed {args.seed}")
    ax.legend()
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    summary = [{k: v for k, v in r.items() if k != "rewards"} for r in results]
    args.out.with_suffix(".json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    for s in summary:
        print(s)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
