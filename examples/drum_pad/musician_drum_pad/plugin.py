"""Registration: what this plugin offers musician (the entry point points here)."""

from __future__ import annotations

from pathlib import Path

import musician
from musician_drum_pad.config import DrumPadConfig
from musician_drum_pad.evaluator import DrumEvaluator
from musician_drum_pad.finger import OneJointFinger
from musician_drum_pad.instrument import DrumPad
from musician_drum_pad.learner import LoudnessMap
from musician_drum_pad.percepts import DrumOnsets

DATA = Path(__file__).parent / "data"


@musician.hookimpl
def register_components(registrar) -> None:
    """Register the drum pad, its finger, hearing, learner and evaluator."""
    registrar.config(DrumPadConfig)
    registrar.instrument(DrumPad)
    registrar.actuator(OneJointFinger)
    registrar.percept_extractor(DrumOnsets)
    registrar.learner(LoudnessMap)
    registrar.evaluator(DrumEvaluator)
    registrar.uses_backend("mujoco")
    registrar.default_target(audio=DATA / "target.wav")  # written by make_target.py
    registrar.longest_target(60.0)  # seconds of target audio
    registrar.check_overrides({"babble_strikes": 4})
    registrar.melody_metrics(False)  # a drum: the core's pitch tracker cannot hear its notes
