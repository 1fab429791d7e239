"""PPO on both cores: ``n_envs`` training environments, each in a process of its own.

With ``n_envs`` = 1 the learner trains on the world's own MuJoCo scene (SB3 wraps it in a
``DummyVecEnv``). With more, :func:`training_envs` builds environment 0 in the main process and
starts a stable-baselines3 ``SubprocVecEnv`` of workers for the others, each on a scene of its
own (:class:`EnvFactory`, picklable; :func:`main_first_vec_env`). PPO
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
    """The ``config.n_envs`` training environments on ``target_audio``: the first in this
    process, the others in worker processes (:func:`main_first_vec_env`)."""
    factory = EnvFactory(config, np.asarray(target_audio.samples, np.float32),
                         int(target_audio.sample_rate))
    return main_first_vec_env([replace(factory, rank=i) for i in range(config.n_envs)])


def main_first_vec_env(factories: list[EnvFactory]) -> Any:
    """A stable-baselines3 ``SubprocVecEnv`` whose environment 0 runs in this process.

    SB3's ``SubprocVecEnv`` puts every environment in a worker and the main process waits
    while they step; here the main process steps environment 0 itself while the workers step
    the others (one pipe round trip fewer per step, and the main process's core works during
    the steps). Environment 0 does exactly what a worker does with it (SB3's worker loop:
    ``TimeLimit.truncated``, ``terminal_observation``, the reset after an episode), and an
    episode depends only on its environment's own generator, so the rollouts, and the run's
    results, are those of SB3's ``SubprocVecEnv`` (tested). ``env_method`` (the checkpoint
    trials, the resumed episodes) sends to the workers first, runs environment 0's call, then
    collects the workers' answers: all in parallel.
    """
    from stable_baselines3.common.env_util import is_wrapped
    from stable_baselines3.common.vec_env import SubprocVecEnv
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    if len(factories) < 2:
        raise ValueError(f"main_first_vec_env needs at least 2 environments, got {len(factories)}")

    class MainFirstVecEnv(SubprocVecEnv):
        """SB3's ``SubprocVecEnv`` over environments 1..n-1, with environment 0 (``local``)
        stepped in this process. It uses SB3's own bookkeeping (``_seeds``, ``_options``,
        ``_reset_seeds``, ``_reset_options``, ``_get_indices``, checked against the installed
        SB3 by tests/test_xylophone_psyonic_fastpath.py). ``get_attr`` on environment 0
        returns the live object where a worker returns a pickled copy: callers only read."""

        def __init__(self, env_fns: list) -> None:
            self.local = env_fns[0]()
            self._workers_busy = False
            self._local_action: Any = None
            self._local_reset_info: dict = {}
            try:
                super().__init__(env_fns[1:], start_method="forkserver")
            except BaseException:
                self.local.close()
                raise
            # the counts and spaces of all n environments (SubprocVecEnv set them for n-1)
            VecEnv.__init__(self, len(env_fns), self.observation_space, self.action_space)

        # environment 0 as SB3's worker loop treats its environment
        def local_step(self, action: Any) -> tuple:
            """One step of environment 0, as SB3's worker loop steps its environment."""
            observation, reward, terminated, truncated, info = self.local.step(action)
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = observation
                observation, self._local_reset_info = self.local.reset()
            return observation, reward, done, info, self._local_reset_info

        # a call the workers answer later, while this process does something else
        def send_to_workers(self, method_name: str, *method_args) -> None:
            """Call ``method_name(*method_args)`` on every worker's environment (1..n-1) and
            return at once; :meth:`collect_from_workers` gets the answers. Until then the
            workers take no other call (anything else sent to them raises)."""
            self._require_idle_workers()
            for remote in self.remotes:
                remote.send(("env_method", (method_name, method_args, {})))
            self._workers_busy = True

        def collect_from_workers(self) -> list:
            """The answers to :meth:`send_to_workers`, environment 1 first (waits for them)."""
            if not self._workers_busy:
                raise RuntimeError("no call was sent to the workers")
            answers = [remote.recv() for remote in self.remotes]
            self._workers_busy = False
            return answers

        def _require_idle_workers(self) -> None:
            if self._workers_busy:
                raise RuntimeError("the workers are answering an earlier call: collect it first")

        def step_async(self, actions: np.ndarray) -> None:
            """Send the workers their actions; keep environment 0's."""
            self._require_idle_workers()
            for remote, action in zip(self.remotes, actions[1:]):
                remote.send(("step", action))
            self._local_action = np.array(actions[0])  # a copy: the servo queue keeps it
            self.waiting = True

        def step_wait(self):
            """Step environment 0 here while the workers step; stack all results."""
            results = [self.local_step(self._local_action)]
            results += [remote.recv() for remote in self.remotes]
            self.waiting = False
            obs, rews, dones, infos, self.reset_infos = zip(*results)
            return np.stack(obs), np.stack(rews), np.stack(dones), infos

        def reset(self):
            """Reset every environment with its seed and options (then forgotten, as SB3)."""
            self._require_idle_workers()
            for i, remote in enumerate(self.remotes, start=1):
                remote.send(("reset", (self._seeds[i], self._options[i])))
            options = {"options": self._options[0]} if self._options[0] else {}
            observation, self._local_reset_info = self.local.reset(seed=self._seeds[0], **options)
            results = [(observation, self._local_reset_info)]
            results += [remote.recv() for remote in self.remotes]
            obs, self.reset_infos = zip(*results)
            self._reset_seeds()
            self._reset_options()
            return np.stack(obs)

        def _call(self, indices: Any, message: tuple, here: Any) -> list:
            """Send ``message`` to the chosen workers, run ``here(local_env)`` if environment 0
            is chosen, then collect the workers' answers, in the indices' order."""
            chosen = list(self._get_indices(indices))
            if any(i > 0 for i in chosen):
                self._require_idle_workers()
            for i in chosen:
                if i > 0:
                    self.remotes[i - 1].send(message)
            answers = {0: here(self.local)} if 0 in chosen else {}
            for i in chosen:
                if i > 0:
                    answers[i] = self.remotes[i - 1].recv()
            return [answers[i] for i in chosen]

        def get_attr(self, attr_name: str, indices: Any = None) -> list:
            """Each chosen environment's attribute ``attr_name``, in the indices' order."""
            return self._call(indices, ("get_attr", attr_name),
                              lambda env: env.get_wrapper_attr(attr_name))

        def has_attr(self, attr_name: str) -> bool:
            """True when every environment has ``attr_name``."""

            def here(env: Any) -> bool:
                try:
                    env.get_wrapper_attr(attr_name)
                    return True
                except AttributeError:
                    return False

            return all(self._call(None, ("has_attr", attr_name), here))

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            """Set ``attr_name`` to ``value`` in each chosen environment."""
            self._call(indices, ("set_attr", (attr_name, value)),
                       lambda env: setattr(env, attr_name, value))

        def env_method(self, method_name: str, *method_args, indices: Any = None,
                       **method_kwargs) -> list:
            """Call ``method_name`` on each chosen environment: the workers and environment 0
            at the same time; the answers in the indices' order."""
            return self._call(indices, ("env_method", (method_name, method_args, method_kwargs)),
                              lambda env: env.get_wrapper_attr(method_name)(*method_args,
                                                                            **method_kwargs))

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list:
            """Whether each chosen environment is wrapped in ``wrapper_class``."""
            return self._call(indices, ("is_wrapped", wrapper_class),
                              lambda env: is_wrapped(env, wrapper_class))

        def close(self) -> None:
            """Close the workers, then environment 0 (also when closing the workers fails)."""
            if self.closed:
                return
            try:
                super().close()
            finally:
                self.local.close()

    return MainFirstVecEnv(list(factories))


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
