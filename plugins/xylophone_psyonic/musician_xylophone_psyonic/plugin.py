"""Registration of the ``xylophone_psyonic`` plugin (seed 002, "Learning Tone").

A Psyonic-like hand on a 6-DoF arm learns with PPO, from audio rewards alone, to strike a
xylophone bar so that it sounds like a human's recording. Runs on the ``mujoco`` backend. The
default target is the paper's thumb-wrist high-amplitude recording ``amp06_013.wav``.
"""

from __future__ import annotations

from pathlib import Path

import musician

from musician_xylophone_psyonic.baselines import (AUTHORS_AMPLITUDE_PRESET, AUTHORS_PRESET, PAPER_PRESET,
                                                  RandomStrikes)
from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.evaluator import StrikeEvaluator
from musician_xylophone_psyonic.instrument import Xylophone
from musician_xylophone_psyonic.learner import PPOLearner
from musician_xylophone_psyonic.percepts import StrikePercepts
from musician_xylophone_psyonic.repertoire import ScriptedRepertoire, StrikeRepertoire
from musician_xylophone_psyonic.robot import PsyonicArm
from musician_xylophone_psyonic.scripted import ScriptedStrike

DATA = Path(__file__).parent / "data"

CHECK_OVERRIDES = {"train_steps": 400, "n_steps": 200, "batch_size": 100, "n_epochs": 2,
                   "eval_episodes": 2, "twinkle_notes": 2,
                   "scripted_lead_steps": [0, 3], "scripted_hold_steps": [1, 2], "scripted_trials": 1,
                   "strike_threshold_sd_deg": 0.0}
"""A run of a few seconds for the conformance kit. The kit's probe plays one action from one
reset; with the trial-to-trial strike threshold the strongest single action strikes in about
half the trials (the thumb problem, tested in ``tests/test_xylophone_psyonic_robot.py``), so the
kit's config holds the threshold at its mean."""

PPO_LEARNERS = ("ppo", "ppo_paper", "ppo_authors", "ppo_authors_amp30", "repertoire")
"""The learners that train PPO on ``n_envs`` environments, one process each (parallel.py)."""


def cpus_per_run(config: XylophoneConfig, learner: str) -> float:
    """CPU cores one run keeps busy: ``n_envs`` for a PPO learner (its training environments'
    processes), 1 for the scripted and random ones (a sweep schedules its cells by it)."""
    return float(config.n_envs) if learner in PPO_LEARNERS else 1.0


@musician.hookimpl
def register_components(registrar) -> None:
    """Register config, xylophone, hand, strike percepts, the learners (the authors' PPO configuration with amplitude weight 30 the default) and evaluator."""
    registrar.config(XylophoneConfig)
    registrar.instrument(Xylophone)
    registrar.actuator(PsyonicArm)
    registrar.percept_extractor(StrikePercepts)
    registrar.learner(PPOLearner, name="ppo")
    registrar.learner(ScriptedStrike, name="scripted")
    registrar.learner(RandomStrikes, name="random")
    # PPO with Table III's and the authors' settings (baselines.py); --set may change them
    registrar.learner(PPOLearner, name="ppo_paper", config=PAPER_PRESET)
    # the default in sessions 18-22: over the ten references it meets the timing and hit-count
    # targets where ``ppo`` (the project's earlier configuration) does not (plugin README)
    registrar.learner(PPOLearner, name="ppo_authors", config=AUTHORS_PRESET)
    # the default since session 23: the same with the amplitude weight 30, kept by a rule
    # written before its development pairs ran (plugin README, sessions 21-22)
    registrar.learner(PPOLearner, name="ppo_authors_amp30", default=True,
                      config=AUTHORS_AMPLITUDE_PRESET)
    registrar.learner(StrikeRepertoire, name="repertoire")
    registrar.learner(ScriptedRepertoire, name="repertoire_scripted")
    registrar.evaluator(StrikeEvaluator)
    registrar.uses_backend("mujoco")
    registrar.requires("torch", "stable_baselines3", "threadpoolctl", "python_speech_features")  # imported at run time (see musician.extras)
    registrar.default_target(audio=DATA / "amp06_013.wav")
    registrar.longest_target(10.0)  # seconds: the strike recordings last 2-2.5 s (episode_s)
    registrar.check_overrides(CHECK_OVERRIDES)
    registrar.cpus_per_run(cpus_per_run)
