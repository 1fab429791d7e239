"""Registration: what this plugin offers musician (the entry point points here)."""

from __future__ import annotations

from pathlib import Path

import musician
from musician_glass_harp.config import GlassHarpConfig
from musician_glass_harp.evaluator import GlassEvaluator
from musician_glass_harp.glasses import GlassRow
from musician_glass_harp.hammer import RailHammer
from musician_glass_harp.hearing import GlassEars
from musician_glass_harp.learner import GlassMaps

DATA = Path(__file__).parent / "data"


@musician.hookimpl
def register_components(registrar) -> None:
    """Register the glasses, the rail hammer, hearing, learner and evaluator, on PyBullet."""
    registrar.config(GlassHarpConfig)
    registrar.instrument(GlassRow)
    registrar.actuator(RailHammer)
    registrar.percept_extractor(GlassEars)
    registrar.learner(GlassMaps)
    registrar.evaluator(GlassEvaluator)
    registrar.uses_backend("pybullet")
    # written by make_target.py: what `musician run` hears, and its true score for the evaluator
    registrar.default_target(audio=DATA / "target.wav", score=DATA / "target.mid")
    registrar.check_overrides({"scan_positions": 7, "babble_strikes": 3})
