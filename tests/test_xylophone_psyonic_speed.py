"""Speed measures of the xylophone learner that must not change what it learns."""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import pytest

from musician_xylophone_psyonic.config import XylophoneConfig

DATA = Path(__file__).resolve().parents[1] / "plugins/xylophone_psyonic/musician_xylophone_psyonic/data"


def train_tiny(tmp_path: Path, name: str) -> dict:
    """A short PPO training on the default reference; the policy's weights."""
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.types import Audio, Target
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    from musician_xylophone_psyonic.env import read_reference
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.learner import PPOLearner
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm

    config = XylophoneConfig(train_steps=400, n_steps=200, batch_size=50, n_epochs=3, n_envs=1,
                             checkpoint_every_steps=0, twinkle=False)
    xylophone, arm = Xylophone(config), PsyonicArm(config)
    world = World(MujocoBackend(), xylophone, arm, seed=3, timestep_s=config.timestep_s)
    learner = PPOLearner(config, xylophone, arm, StrikePercepts(config))
    target = Audio(read_reference(DATA / "amp06_013.wav", 44100).astype(np.float32))
    workdir = tmp_path / name
    workdir.mkdir()
    learner.explore(world, Target(target, ()), RunContext(3, np.random.default_rng(3), SILENT, workdir))
    return {k: v.detach().clone() for k, v in learner.policy.state_dict().items()}


def test_unchecked_distributions_learn_the_same_weights(tmp_path, monkeypatch):
    import torch

    from musician_xylophone_psyonic import fast_torch

    fast = train_tiny(tmp_path, "fast")
    with pytest.raises(ValueError):  # after training, distributions check their arguments again
        torch.distributions.Categorical(logits=torch.zeros(3)).log_prob(torch.tensor(7))
    monkeypatch.setattr(fast_torch, "unchecked_distributions", contextlib.nullcontext)
    checked = train_tiny(tmp_path, "checked")
    assert fast.keys() == checked.keys()
    assert all(torch.equal(fast[k], checked[k]) for k in fast)


def test_checkpoint_trials_in_the_workers_score_exactly_as_the_main_process():
    """The training workers play a checkpoint's trial episodes between them (both cores); each
    episode's reward, the mean, and so the checkpoint kept, are those of the main process."""
    import torch

    from musician.types import Audio

    from musician_xylophone_psyonic.env import XylophoneEnv, read_reference
    from musician_xylophone_psyonic.learner import (CheckpointSelector, deterministic_actor,
                                                    new_policy, play_episode)
    from musician_xylophone_psyonic.parallel import training_envs
    from musician_xylophone_psyonic.trials import trial_rewards_in_workers

    config = XylophoneConfig(n_envs=2, checkpoint_episodes=5)
    target = Audio(read_reference(DATA / "amp06_013.wav", 44100).astype(np.float32))
    workers = training_envs(config, target)
    try:
        torch.manual_seed(5)
        policy = new_policy(config, workers.observation_space, workers.action_space)
        with torch.no_grad():  # a policy that strikes differently in different episodes
            for p in policy.parameters():
                p.mul_(4.0)
        main = CheckpointSelector(config, target, seed=2)
        parallel = CheckpointSelector(config, target, seed=2, workers=workers)
        first = main.trial_reward(policy)
        env = XylophoneEnv(target=target, config=config)
        main_episodes = [float(play_episode(env, deterministic_actor(policy), s)["episode_reward"])
                         for s in main.seeds]
        env.close()
        assert float(np.mean(main_episodes)) == first
        generator = torch.get_rng_state()
        in_workers = trial_rewards_in_workers(workers, policy, main.seeds)
        assert in_workers == main_episodes
        # environment 0 plays its share in this process: PPO's generator is left as it was
        assert torch.equal(generator, torch.get_rng_state())
        assert len(set(in_workers)) > 1  # not a constant: the episodes differ
        for steps in (1000, 2000):
            main.consider(policy, steps)
            parallel.consider(policy, steps)
            with torch.no_grad():
                next(policy.parameters()).add_(0.3)
        assert parallel.history == main.history
        assert parallel.history[0]["mean_reward"] == first
        main.close()
        deferred_trials_record_what_immediate_ones_do(config, target, workers, policy)
    finally:
        workers.close()


def deferred_trials_record_what_immediate_ones_do(config, target, workers, policy) -> None:
    """A due trial kept at a checkpoint, played by the worker while the weights move on (the
    PPO update), recorded before the next rollout, gives the history and the kept checkpoint of
    a trial played at once; so does a resumed run whose checkpoint held the kept weights; and
    nothing else is sent to the worker while it plays."""
    import json

    import torch

    from musician_xylophone_psyonic.learner import CheckpointSelector

    deferred, immediate = (CheckpointSelector(config, target, seed=4, workers=workers)
                           for _ in range(2))
    for steps in (5000, 10000, 15000):
        deferred.collect_pending()
        deferred.consider_if_due(policy, steps)
        immediate.consider(policy, steps)
        assert len(deferred.history) == len(immediate.history) - 1  # kept, not played yet
        deferred.send_pending()
        with pytest.raises(RuntimeError, match="answering an earlier call"):
            workers.get_attr("rank")
        with torch.no_grad():  # the update moves the weights while the worker plays
            next(policy.parameters()).mul_(-1.0 if steps == 5000 else 0.5)
    figures, best = deferred.state()
    kept = deferred.pending_state()
    deferred.collect_pending()
    assert deferred.history == immediate.history and deferred.best_steps == immediate.best_steps
    assert len({h["mean_reward"] for h in immediate.history}) == 3  # three different policies
    resumed = CheckpointSelector(config, target, seed=4, workers=workers)
    resumed.load_state(json.loads(json.dumps(figures)), best, kept)
    resumed.collect_pending()  # a resumed run plays the kept trial
    assert resumed.history == immediate.history and resumed.best_steps == immediate.best_steps
    for selector in (deferred, resumed):
        selector.restore_best(policy)
        weights = [p.clone() for p in policy.parameters()]
        immediate.restore_best(policy)
        assert all(torch.equal(a, b) for a, b in zip(weights, policy.parameters()))
