"""Learning: babble a few strike strengths, hear each, and fit loudness -> strike strength."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from musician import AudioInputError, Learner, PluginError, SimulationError, Target
from musician.persist import load_model, save_model
from musician.targets import require_playable

FORMAT = "musician-drum-pad/loudness-map"
"""Format tag of the saved model file (version 1), checked on load."""
MODEL_FILE = "loudness_map.json"
STRIKE_AT_S = 0.05
"""When a babbling strike starts in its take."""


class LoudnessMap(Learner):
    """A monotone, piecewise-linear map from heard loudness (dB) to strike strength, plus the
    delay (s) from command to heard onset at each strength. It learns only from what it hears."""

    def __init__(self, config, instrument, actuator, extractor) -> None:
        self.config, self.hearing, self.notes = config, extractor, tuple(instrument.notes)
        self.strength = self.loudness_db = self.latency_s = np.zeros(0)

    def explore(self, world, target: Target, context) -> list[dict[str, float]]:
        """One take per strike, strengths spread over [0, 1] in a seeded random order."""
        n = self.config.babble_strikes
        trials = []
        with context.progress.task("babbling", total=n) as advance:
            for s in context.rng.permutation(np.linspace(0.0, 1.0, n)):
                take = world.perform([(STRIKE_AT_S, float(s))], duration_s=0.6, reset=True)
                try:
                    heard = self.hearing.extract(take.audio)
                except AudioInputError:
                    heard = []  # the finger missed: nothing to learn from this strike
                if heard:
                    trials.append({"strength": float(s), "loudness_db": heard[0].loudness_db,
                                   "latency_s": heard[0].onset_s - STRIKE_AT_S})
                advance(1)
        return trials

    def fit(self, experience: list[dict[str, float]], context) -> None:
        if len(experience) < 2:
            raise SimulationError(f"only {len(experience)} babbling strikes were heard",
                                  hint="raise babble_strikes or the finger's gain")
        rows = sorted(experience, key=lambda r: r["strength"])
        self.strength = np.array([r["strength"] for r in rows])
        # Harder strikes are never quieter: make loudness increasing (ties split by 1 mdB).
        loud = np.maximum.accumulate([r["loudness_db"] for r in rows])
        self.loudness_db = loud + 1e-3 * np.arange(len(loud))
        self.latency_s = np.array([r["latency_s"] for r in rows])

    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """One strike per heard hit, started early by the learned latency; TargetError for a
        target with no hits or with notes that are not the pad's."""
        if len(self.strength) == 0:
            raise PluginError("the drum pad learner has not been fitted or loaded")
        plan = []
        for note in require_playable(target, self.notes, "the drum pad"):
            loudness = note.loudness_db if note.loudness_db is not None else np.median(self.loudness_db)
            s = float(np.interp(loudness, self.loudness_db, self.strength))
            latency = float(np.interp(s, self.strength, self.latency_s))
            plan.append((max(0.0, note.onset_s - latency), s))
        return plan

    def save(self, directory: Path) -> None:
        save_model(Path(directory) / MODEL_FILE, FORMAT, {
            "strength": self.strength, "loudness_db": self.loudness_db, "latency_s": self.latency_s})

    def load(self, directory: Path) -> None:
        """Read :meth:`save`'s file; PluginError for a missing, foreign or corrupt one."""
        path = Path(directory) / MODEL_FILE
        data = load_model(path, FORMAT, required=("strength", "loudness_db", "latency_s"))
        try:
            arrays = [np.array(data[k], float) for k in ("strength", "loudness_db", "latency_s")]
        except (TypeError, ValueError):
            arrays = []
        if not arrays or len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1:
            raise PluginError(f"{str(path)!r} is not a consistent drum pad loudness map",
                              hint="load a model directory written by this plugin")
        self.strength, self.loudness_db, self.latency_s = arrays

    def report(self) -> dict[str, Any]:
        return {"babble_heard": len(self.strength),
                "loudness_range_db": float(np.ptp(self.loudness_db)) if len(self.strength) else 0.0}
