"""Baselines and configurations beside the default PPO learner (named learners).

* ``random`` (:class:`RandomStrikes`): learns nothing; every step takes a uniformly random
  action (Table I, or Tables I and II), drawn from the run's seed. Its evaluation episodes are
  what chance sounds like on the realistic hand: the floor any learner must beat.
* ``ppo_paper`` (:data:`PAPER_PRESET`): PPO with Table III exactly: learning rate 0.03, constant
  (the paper gives one value), Eq. 6 with the printed normaliser (2 s), every weight Table III's.
* ``ppo_authors`` (:data:`AUTHORS_PRESET`): PPO with the authors' repository configuration
  (``psyonic_playing_xylophone/conf/*/train.yaml``): learning rate 0.003 (every config of theirs
  that sets one), timing weight 40 with the time error over 1 s (the issue's reading of their
  timing term), step weight 1 (their ``amplitude_step``) and movement weight 0.0025 (theirs,
  "divided by 2 for adding wrist movements"); the learning rate constant as in SB3's default.
* ``ppo_authors_amp30`` (:data:`AUTHORS_AMPLITUDE_PRESET`), the default learner since session 23:
  the authors' configuration with the amplitude weight (Eq. 3) raised from 10 to 30, Table III's
  double-hit amplitude weight (``weight_amplitude_double``'s default), a paper value, not a tuned
  one. It was kept by a rule written before its comparison runs (plugin README, sessions 21-22):
  over 7 development pairs (seeds 10-11) the amplitude error fell from 0.236 to 0.133 with the
  timing and hit count unchanged.

The three PPO configurations are :class:`~musician_xylophone_psyonic.learner.PPOLearner`
registered with a preset as the learner's config settings (``plugin.py``): a run's
``config.json`` shows them, and ``--set`` / ``--config`` may change any of them.

The ``scripted`` baseline (the best open-loop strike of a small grid) is in
:mod:`~musician_xylophone_psyonic.scripted`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from musician.errors import PluginError
from musician.persist import load_model, save_model
from musician.interfaces import RunContext
from musician.types import Audio, Target

from musician_xylophone_psyonic.config import PAPER_LEARNING_RATE, PAPER_TIMING_SCALE_S, XylophoneConfig
from musician_xylophone_psyonic.learner import PPOLearner
from musician_xylophone_psyonic.scripted import require_control

PAPER_PRESET: dict[str, Any] = {"learning_rate": PAPER_LEARNING_RATE,
                                "learning_rate_schedule": "constant",
                                "timing_scale_s": PAPER_TIMING_SCALE_S}
"""Table III and Eq. 6 as printed."""
AUTHORS_PRESET: dict[str, Any] = {"learning_rate": 0.003, "learning_rate_schedule": "constant",
                                  "weight_timing": 40.0, "timing_scale_s": 1.0,
                                  "weight_step": 1.0, "weight_movement": 0.0025}
"""The authors' repository configuration (see the module docstring)."""
AUTHORS_AMPLITUDE_PRESET: dict[str, Any] = {**AUTHORS_PRESET,
                                            "weight_amplitude": XylophoneConfig.weight_amplitude_double}
"""The authors' configuration with Table III's double-hit amplitude weight, 30 (the default learner)."""

FORMAT = "musician-xylophone-psyonic-random-1"
MODEL_FILE = "random_strikes.json"


class RandomStrikes(PPOLearner):
    """Uniformly random actions, seeded: the chance baseline (see the module docstring)."""

    def __init__(self, config: XylophoneConfig, instrument: Any, actuator: Any, extractor: Any) -> None:
        super().__init__(config, instrument, actuator, extractor)
        self.seed: int | None = None
        self._rng = np.random.default_rng(0)

    def explore(self, world: Any, target: Target, context: RunContext) -> Any:
        """Nothing to learn: keep the target and the seed of the random actions."""
        if target.audio is None:
            raise PluginError("the random xylophone baseline needs a reference recording",
                              hint="pass --target FILE (a WAV of one or two strikes)")
        self.remember_target(target)
        self.seed = int(context.rng.integers(2 ** 31 - 1))
        self.env_steps = 0
        return {"seed": self.seed}

    def fit(self, experience: Any, context: RunContext) -> None:
        """Nothing to fit."""
        if self.seed is None:
            raise PluginError("no random baseline was set up", hint="run explore() first")

    def save(self, directory: Path) -> None:
        """``random_strikes.json``: the seed of the actions."""
        if self.seed is None:
            raise PluginError("nothing to save", hint="run explore() first")
        save_model(Path(directory) / MODEL_FILE, FORMAT,
                   {"control": self.config.control, "seed": self.seed})

    def load(self, directory: Path) -> None:
        """Read :meth:`save`'s file; PluginError for a missing or foreign one."""
        data = load_model(Path(directory) / MODEL_FILE, FORMAT, required=("control", "seed"))
        require_control(data, self.config.control, directory)
        self.seed = int(data["seed"])

    def act(self, obs: np.ndarray) -> Any:
        """A uniformly random action."""
        if self.config.control == "thumb_wrist":
            return self._rng.integers(0, (6, 7))
        return int(self._rng.integers(0, 6))

    def evaluation_episodes(self, world: Any, target_audio: Audio, rng: np.random.Generator) -> list[np.ndarray]:
        """The PPO learner's evaluation episodes, played by random actions from the seed."""
        self._rng = np.random.default_rng([int(self.seed or 0), 1])
        return super().evaluation_episodes(world, target_audio, rng)

    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """One random action per step (the same for the same seed)."""
        if self.seed is None:
            raise PluginError("no random baseline", hint="run explore() or load() first")
        self.check_target(target)
        self._rng = np.random.default_rng([int(self.seed), 2])
        period = self.config.control_period_s
        return [(round(t * period, 6), [int(a) for a in np.atleast_1d(self.act(None))])
                for t in range(self.config.action_steps)]

    def report(self) -> dict[str, Any]:
        """The PPO learner's report (no training) plus the seed."""
        out = super().report()
        out["random_seed"] = self.seed
        return out
