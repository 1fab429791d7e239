"""PPO on both cores: ``n_envs`` training environments, each in a process of its own.

With ``n_envs`` = 1 the learner trains on the world's own MuJoCo scene (SB3 wraps it in a
``DummyVecEnv``). With more, :func:`training_envs` starts a stable-baselines3
``SubprocVecEnv`` whose workers each build their own scene (:class:`EnvFactory`, picklable). PPO
seeds worker ``i`` with ``seed + i`` at its first reset, and every later draw comes from each
environment's own generator, so the same seed gives the same rollouts, the same updates and
the same metrics. ``n_steps`` stays the steps per update over all environments (Table III's
1000): each environment collects ``n_steps / n_envs`` of them.

:func:`unfinished_episodes` and :func:`replay_episodes` give the resumable checkpoint
(:mod:`~musician_xylophone_psyonic.resume`) the unfinished episode of every environment and
rebuild them, in the main process or in the workers alike. Each worker also plays its share of
the checkpoint trials (:mod:`~musician_xylophone_psyonic.trials`), on a scene of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from musician_xylophone_psyonic.config import XylophoneConfig


@dataclass(frozen=True)
class EnvFactory:
    """Builds one training environment on a scene of its own (runs inside a worker process)."""

    config: XylophoneConfig
    target_samples: np.ndarray
    sample_rate: int
    rank: int = 0
    """The worker's index (0 .. n_envs - 1): which share of the checkpoint trials it plays."""

    def __call__(self):
        from musician.types import Audio

        from musician_xylophone_psyonic.trials import WorkerEnv

        target = Audio(np.asarray(self.target_samples, np.float32), self.sample_rate)
        return WorkerEnv(self.rank, target=target, config=self.config)


def training_envs(config: XylophoneConfig, target_audio: Any) -> Any:
    """A ``SubprocVecEnv`` of ``config.n_envs`` environments on ``target_audio``."""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    factory = EnvFactory(config, np.asarray(target_audio.samples, np.float32),
                         int(target_audio.sample_rate))
    return SubprocVecEnv([replace(factory, rank=i) for i in range(config.n_envs)],
                         start_method="forkserver")


def is_vector(env: Any) -> bool:
    """True for a stable-baselines3 ``VecEnv`` (the workers), False for one environment."""
    from stable_baselines3.common.vec_env import VecEnv

    return isinstance(env, VecEnv)


def unfinished_episodes(env: Any) -> list[dict]:
    """Per environment: the generator state at its episode's reset and its actions so far."""
    if is_vector(env):
        starts = env.get_attr("episode_start_rng")
        actions = env.get_attr("episode_actions")
        return [{"start_rng": s, "actions": list(a)} for s, a in zip(starts, actions)]
    return [{"start_rng": env.episode_start_rng, "actions": list(env.episode_actions)}]


def replay_episodes(env: Any, episodes: list[dict], wrapper: Any = None) -> np.ndarray:
    """Rebuild every environment's unfinished episode; the stacked observations, (n_envs, dim).
    ``wrapper`` (one environment only): SB3's ``Monitor`` around it, stepped instead."""
    if is_vector(env):
        if len(episodes) != env.num_envs:
            raise ValueError(f"{len(episodes)} saved episodes for {env.num_envs} environments")
        return np.stack([np.asarray(env.env_method("replay_episode", e["start_rng"], e["actions"],
                                                   indices=[i])[0], np.float32)
                         for i, e in enumerate(episodes)])
    if len(episodes) != 1:
        raise ValueError(f"{len(episodes)} saved episodes for one environment")
    episode = episodes[0]
    return np.asarray(env.replay_episode(episode["start_rng"], episode["actions"],
                                         wrapper=wrapper), np.float32)[None, :]
