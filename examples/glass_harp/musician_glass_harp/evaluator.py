"""Judging: the performance, heard, against the true score (or what was heard in the target)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from musician import AudioInputError, EvaluationInputs, Evaluator, MetricSpec, NoteEvent
from musician.matching import NOTE_METRIC_SPECS, match_notes, note_metrics

from musician_glass_harp.hearing import GlassEars

METRICS = {
    **{k: NOTE_METRIC_SPECS[k] for k in ("onset_f1", "note_f1", "note_precision", "note_recall")},
    "onset_error_ms": MetricSpec("ms", False, "mean |onset difference| of the notes matched by "
                                 "onset and pitch, heard in the target and in the performance "
                                 "(null if none matched)", perfect=0.0),
    "loudness_error_db": MetricSpec("dB", False, "mean |loudness difference| of the same pairs "
                                    "(null if none matched)", perfect=0.0),
    "max_contact_force_n": MetricSpec("N", False, "largest contact force on a glass (simulation "
                                      "truth)"),
    "within_safety_limit": MetricSpec("bool", True, "max_contact_force_n <= the glasses' limit",
                                      perfect=1.0),
}


class GlassEvaluator(Evaluator):
    """mir_eval note and onset F-measures against the true score (:mod:`musician.matching`;
    what was heard in the target only when no score is given), onset and loudness errors between
    the notes heard in the target and in the performance, and safety."""

    def __init__(self, config, instrument) -> None:
        self.config, self.instrument = config, instrument

    @property
    def metric_specs(self) -> Mapping[str, MetricSpec]:
        return METRICS

    def _performed(self, inputs: EvaluationInputs) -> list[NoteEvent]:
        if inputs.performance_percepts:
            return list(inputs.performance_percepts)
        try:
            return GlassEars(self.config).extract(inputs.performance.audio)
        except AudioInputError:
            return []  # a silent performance

    def evaluate(self, inputs: EvaluationInputs) -> dict[str, Any]:
        heard = list(inputs.target.percepts)
        want = list(inputs.score) if inputs.score is not None else heard  # the truth first
        got = self._performed(inputs)
        tolerance = self.config.match_tolerance_s
        scores = note_metrics(want, got, onset_tolerance_s=tolerance)
        pairs = match_notes(heard, got, tolerance, with_pitch=True)
        onset = [abs(got[j].onset_s - heard[i].onset_s) * 1000.0 for i, j in pairs]
        loud = [abs(got[j].loudness_db - heard[i].loudness_db) for i, j in pairs
                if got[j].loudness_db is not None and heard[i].loudness_db is not None]
        force = float(inputs.truth.max_contact_force_n)
        return {**{k: scores[k] for k in ("onset_f1", "note_f1", "note_precision", "note_recall")},
                "onset_error_ms": float(np.mean(onset)) if onset else None,
                "loudness_error_db": float(np.mean(loud)) if loud else None,
                "max_contact_force_n": force,
                "within_safety_limit": force <= self.instrument.safety.max_contact_force_n}

    def plot(self, inputs: EvaluationInputs, metrics: Mapping[str, Any], plots_dir: Path) -> list[Path]:
        """Pitch of each note over time, target and performance."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 3))
        for notes, style, label in ((inputs.target.percepts, "o", "target"),
                                    (self._performed(inputs), "x", "performance")):
            ax.plot([n.onset_s for n in notes], [n.pitch for n in notes], style, label=label)
        ax.set(xlabel="onset (s)", ylabel="MIDI note", title="glass harp")
        ax.legend()
        path = Path(plots_dir) / "notes.png"
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return [path]
