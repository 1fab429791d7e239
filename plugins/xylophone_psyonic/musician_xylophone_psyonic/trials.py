"""Checkpoint trials played by the training environments, all at once (speed, same results).

With workers started by :func:`~musician_xylophone_psyonic.parallel.main_first_vec_env` a due
trial is not played at once: the policy's weights are kept, and after the next rollout the
worker processes alone play it (:func:`send_trial_to_workers`) while this process runs the PPO
update, when they would wait; its rewards are collected before the rollout after that
(:func:`collect_trial`, from :class:`~musician_xylophone_psyonic.learner.CheckpointSelector`).
The rewards, their order in the history and the checkpoint kept are the same as playing it at
once (tested); a resumable checkpoint written meanwhile carries the kept weights.

With ``n_envs`` > 1 the training environments (environment 0 in the main process, the others in
worker processes, :mod:`~musician_xylophone_psyonic.parallel`) would wait while the main process
scores a checkpoint (:class:`~musician_xylophone_psyonic.learner.CheckpointSelector`).
:func:`trial_rewards_in_workers` hands the trial to them instead: every environment receives the
policy's weights and the trial's episode seeds, plays its share (every ``n``-th seed, from its
rank) on a scene of its own (:class:`TrialPlayer`, built once per worker, apart from its training
scene) with the deterministic policy, and returns the episode rewards; they are put back in the
seeds' order. An episode depends only on its seed and the policy (the scene is reset from the
seed), and the worker's policy is the same network with the same weights on one torch thread, so
the rewards, their mean and the checkpoint chosen are exactly those of the main process.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.env import XylophoneEnv


class TrialPlayer:
    """Plays trial episodes of a deterministic policy on a scene of its own (in a worker)."""

    def __init__(self, config: XylophoneConfig, target_audio: Any, observation_space: Any,
                 action_space: Any) -> None:
        self.config = config
        self.target_audio = target_audio
        self.observation_space = observation_space
        self.action_space = action_space
        self._env: Any = None
        self._policy: Any = None

    def _build(self) -> None:
        from musician_xylophone_psyonic.learner import new_policy

        import torch

        self._env = XylophoneEnv(target=self.target_audio, config=self.config)
        # the network's initialisation must not draw from the generator PPO samples with (this
        # player may live in the main process, next to the training)
        with torch.random.fork_rng(devices=[]):
            self._policy = new_policy(self.config, self.observation_space, self.action_space)

    def play(self, policy_state: dict, seeds: list[int]) -> list[float]:
        """Episode rewards of the deterministic policy with ``policy_state``, one per seed."""
        import torch

        from musician_xylophone_psyonic.learner import deterministic_actor, play_episode

        torch.set_num_threads(1)  # as the main process: the same arithmetic
        if self._env is None:
            self._build()
        self._policy.load_state_dict(policy_state)
        act = deterministic_actor(self._policy)
        return [float(play_episode(self._env, act, int(seed))["episode_reward"]) for seed in seeds]

    def close(self) -> None:
        """Release the trial scene."""
        if self._env is not None:
            self._env.close()
            self._env = None


class WorkerEnv(XylophoneEnv):
    """The training environment of worker ``rank`` (0 .. n_envs - 1); it also plays its share of
    the checkpoint trials, on a second scene (:class:`TrialPlayer`) built at the first trial."""

    def __init__(self, rank: int, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.rank = int(rank)
        self._trials: TrialPlayer | None = None

    def play_trials(self, policy_state: dict, seeds: list[int], workers: int,
                    first_rank: int = 0) -> list[float]:
        """This environment's share of a trial's ``seeds`` when environments ``first_rank`` ..
        ``first_rank + workers - 1`` share it (:func:`share`): their episode rewards."""
        if self._trials is None:
            self._trials = TrialPlayer(self.config, self.reference.audio, self.observation_space,
                                       self.action_space)
        return self._trials.play(policy_state, share(seeds, self.rank - first_rank, workers))

    def close(self) -> None:
        """Release the trial scene and the training scene."""
        if self._trials is not None:
            self._trials.close()
        super().close()


def share(seeds: list[int], rank: int, workers: int) -> list[int]:
    """The seeds worker ``rank`` of ``workers`` plays: every ``workers``-th, from ``rank``."""
    return list(seeds[rank::workers])


def interleave(parts: list[list[float]], n_seeds: int) -> list[float]:
    """The inverse of :func:`share`: the episode rewards of ``n_seeds`` seeds in their order,
    from each environment's share of them (``parts[rank]``, ``len(parts)`` environments)."""
    rewards = np.zeros(n_seeds)
    for rank, part in enumerate(parts):
        rewards[rank::len(parts)] = part
    return [float(r) for r in rewards]


def send_trial_to_workers(workers: Any, policy_state: dict, seeds: list[int]) -> None:
    """Start a trial of the deterministic policy with ``policy_state`` on the worker processes
    alone (environments 1..n-1 of :func:`~musician_xylophone_psyonic.parallel.main_first_vec_env`,
    every ``n - 1``-th seed each) and return at once: they play while this process runs the
    next PPO update. :func:`collect_trial` gets the rewards."""
    workers.send_to_workers("play_trials", policy_state, list(seeds), int(workers.num_envs) - 1, 1)


def collect_trial(workers: Any, n_seeds: int) -> list[float]:
    """The episode rewards of the trial :func:`send_trial_to_workers` started, in its seeds'
    order (waits for the workers)."""
    return interleave(workers.collect_from_workers(), n_seeds)


def trial_rewards_in_workers(workers: Any, policy: Any, seeds: list[int]) -> list[float]:
    """Episode rewards of ``policy`` (deterministic) for ``seeds``, in that order, played by the
    ``SubprocVecEnv`` ``workers`` in parallel (their environments' ``play_trials``)."""
    state = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}
    n = int(workers.num_envs)
    return interleave(workers.env_method("play_trials", state, list(seeds), n), len(seeds))
