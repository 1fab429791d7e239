"""Registration of ``guzheng_pr2``: "Pluck and Play" (seed 001) on PyBullet.

A KUKA iiwa with a compliant plectrum discovers where the strings of a Guzheng are by plucking and
listening, explores which plucks are valid and how loud they are (AVPE), then plays a melody at
the requested loudness. The default target is a short melody with a crescendo (data/melody.mid).
"""

from __future__ import annotations

from pathlib import Path

import musician

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.evaluator import GuzhengEvaluator
from musician_guzheng_pr2.instrument import GuzhengInstrument
from musician_guzheng_pr2.learner import GuzhengLearner
from musician_guzheng_pr2.percepts import GuzhengPercepts
from musician_guzheng_pr2.random_plucks import RandomPlucks
from musician_guzheng_pr2.robot import KukaPlectrum

DATA = Path(__file__).parent / "data"

CHECK_OVERRIDES = {
    "strings": ["fis4", "a4"],
    "focus_strings": ["fis4"],
    "geometry_valid_plucks": 6,
    "geometry_max_plucks": 24,
    "avpe_plucks": 4,
    "focus_plucks": 6,
    "baseline_plucks": 4,
    "test_plucks": 4,
    "truth_grid": [3, 2],
    "target_levels": 1,
    "mc_candidates": 100,
}
"""A run of a few dozen plucks: the whole pipeline in well under 30 s."""


@musician.hookimpl
def register_components(registrar) -> None:
    """Register the config, components, backend, default melody and the check config."""
    registrar.config(GuzhengConfig)
    registrar.instrument(GuzhengInstrument)
    registrar.actuator(KukaPlectrum)
    registrar.percept_extractor(GuzhengPercepts)
    registrar.learner(GuzhengLearner, name="avpe", default=True)
    registrar.learner(RandomPlucks, name="random")
    registrar.evaluator(GuzhengEvaluator)
    registrar.uses_backend("pybullet")
    registrar.requires("pybullet_data", "toppra", "yaml")  # imported at run time (see musician.extras)
    registrar.default_target(score=DATA / "melody.mid")
    registrar.longest_target(120.0)  # seconds of melody (one pluck per note, ~1 s each)
    registrar.check_overrides(CHECK_OVERRIDES)
