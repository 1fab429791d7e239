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
