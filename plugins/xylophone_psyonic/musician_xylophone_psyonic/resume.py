"""Resumable PPO training: a checkpoint after every rollout, so a killed run continues exactly.

PPO alternates rollouts of ``n_steps`` environment steps and updates. After every update (at the
start of the next rollout, when SB3's rollout buffer is empty, so no partial rollout has to be
kept) and at the end of training, :class:`TrainingCheckpoint` writes ``experience/ppo_checkpoint.pt``
atomically. It holds everything the rest of the training depends on:

* the policy's weights and the Adam optimizer's state (moments, step counts);
* SB3's counters: environment steps, updates, the learning-rate schedule's progress (the linear
  decay goes on from where it was), the last observation and episode-start flags;
* every random stream: torch's CPU generator (action sampling), numpy's global generator
  (SB3's minibatch permutation), Python's ``random``, and the environment's own generator;
* the unfinished training episode of every training environment (one, or ``n_envs`` in worker
  processes): its generator state at ``reset`` and its actions so far. The simulation is
  deterministic, so the episode is rebuilt by replaying them
  (:meth:`~musician_xylophone_psyonic.env.XylophoneEnv.replay_episode`, through
  :func:`~musician_xylophone_psyonic.parallel.replay_episodes`) rather than by saving MuJoCo's
  and the audio synthesiser's state;
* the learning curve so far and the checkpoint selector's trials and best weights, and the
  weights of a due trial the workers have not played yet (played after the resume).

Tensors are stored with ``torch.save`` and read back with ``torch.load(weights_only=True)``; the
rest is one JSON string. No object is unpickled. A checkpoint written with another config, seed or
target (its digest differs) is ignored with a warning and training starts afresh.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import logging
import random
from pathlib import Path
from typing import Any

import numpy as np

from musician.store import refuse_symlink, write_bytes_atomic

from musician_xylophone_psyonic.parallel import is_vector, replay_episodes, unfinished_episodes

log = logging.getLogger(__name__)

CHECKPOINT_FILE = "ppo_checkpoint.pt"
FORMAT = "musician-xylophone-psyonic-ppo-resume-2"


def training_digest(config: Any, seed: int, target_audio: Any) -> str:
    """SHA-256 of what the training depends on: the resolved config, the seed and the target."""
    h = hashlib.sha256()
    h.update(json.dumps(dataclasses.asdict(config), sort_keys=True, default=str).encode("utf-8"))
    h.update(str(int(seed)).encode("ascii"))
    h.update(np.ascontiguousarray(target_audio.samples, np.float32).tobytes())
    return h.hexdigest()


class TrainingCheckpoint:
    """The resumable state of one PPO training in ``path``, for runs whose digest is ``digest``."""

    def __init__(self, path: str | Path, digest: str) -> None:
        self.path = Path(path)
        self.digest = digest

    # -- writing -------------------------------------------------------------------------------

    def save(self, model: Any, env: Any, episode_log: Any, selector: Any) -> None:
        """Write the state of ``model`` (SB3 PPO) at a rollout boundary, atomically."""
        import torch

        figures, best_state = selector.state()
        np_state = np.random.get_state()
        py_state = random.getstate()
        meta = {
            "format": FORMAT, "digest": self.digest,
            "num_timesteps": int(model.num_timesteps),
            "n_updates": int(model._n_updates),
            "progress_remaining": float(model._current_progress_remaining),
            "last_obs": np.asarray(model._last_obs).tolist(),
            "last_episode_starts": np.asarray(model._last_episode_starts).tolist(),
            "numpy_rng": [np_state[0], np_state[1].tolist(), int(np_state[2]), int(np_state[3]),
                          float(np_state[4])],
            "python_rng": [py_state[0], list(py_state[1]), py_state[2]],
            "episodes": unfinished_episodes(env),
            "log": episode_log.state(),
            "selector": figures,
        }
        payload = {"meta": json.dumps(meta),
                   "policy": model.policy.state_dict(),
                   "optimizer": model.policy.optimizer.state_dict(),
                   "torch_rng": torch.get_rng_state(),
                   "best_policy": best_state,
                   "pending_policy": selector.pending_state()}
        buffer = io.BytesIO()
        torch.save(payload, buffer)
        write_bytes_atomic(self.path, buffer.getvalue())

    def callback(self, env: Any, episode_log: Any, selector: Any):
        """An SB3 callback saving after every update (rollout start) and at the end."""
        from stable_baselines3.common.callbacks import BaseCallback

        checkpoint = self

        class _Save(BaseCallback):
            def _on_step(self) -> bool:
                return True

            def _on_rollout_start(self) -> None:
                if self.model.num_timesteps > 0:  # not before the first rollout
                    checkpoint.save(self.model, env, episode_log, selector)

            def _on_training_end(self) -> None:
                checkpoint.save(self.model, env, episode_log, selector)

        return _Save()

    # -- reading -------------------------------------------------------------------------------

    def restore(self, model: Any, env: Any, episode_log: Any, selector: Any) -> bool:
        """Put a saved training state into a freshly built ``model``, ``env`` (the unwrapped
        environment the model trains on, or its ``SubprocVecEnv`` of workers), ``episode_log``
        and ``selector``; ``False`` if there is no usable checkpoint (training starts afresh)."""
        import torch

        refuse_symlink(self.path, "PPO checkpoint")
        if not self.path.is_file():
            return False
        try:
            payload = torch.load(io.BytesIO(self.path.read_bytes()), map_location="cpu",
                                 weights_only=True)
            meta = json.loads(payload["meta"])
        except Exception as exc:  # a damaged file: torch and json raise many kinds
            log.warning("%s cannot be read (%s: %s); training starts afresh", self.path,
                        type(exc).__name__, str(exc).splitlines()[0] if str(exc) else "")
            return False
        if meta.get("format") != FORMAT or meta.get("digest") != self.digest:
            log.warning("%s belongs to another config, seed or target; training starts afresh",
                        self.path)
            return False
        last_obs = np.asarray(meta["last_obs"], dtype=np.float32)
        # one env: SB3's Monitor around it must see the replayed steps too
        monitor = None if is_vector(env) else model.get_env().envs[0]
        try:
            obs = replay_episodes(env, meta["episodes"], wrapper=monitor)
        except ValueError as exc:
            log.warning("%s: %s; training starts afresh", self.path, exc)
            return False
        if not np.array_equal(obs, last_obs):
            log.warning("%s: the replayed episode does not end where the checkpoint did; "
                        "training starts afresh", self.path)
            return False
        model.policy.load_state_dict(payload["policy"])
        model.policy.optimizer.load_state_dict(payload["optimizer"])
        # the counters SB3's own save() keeps, set back the same way
        model.num_timesteps = int(meta["num_timesteps"])
        model._n_updates = int(meta["n_updates"])
        model._current_progress_remaining = float(meta["progress_remaining"])
        model._last_obs = last_obs
        model._last_episode_starts = np.asarray(meta["last_episode_starts"], dtype=bool)
        episode_log.load_state(meta["log"])
        selector.load_state(meta["selector"], payload["best_policy"],
                            payload.get("pending_policy"))
        name, keys, pos, has_gauss, cached = meta["numpy_rng"]
        np.random.set_state((name, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))
        version, internal, gauss = meta["python_rng"]
        random.setstate((version, tuple(internal), gauss))
        torch.set_rng_state(payload["torch_rng"])
        log.info("PPO training resumed from %s at %d environment steps", self.path,
                 model.num_timesteps)
        return True
