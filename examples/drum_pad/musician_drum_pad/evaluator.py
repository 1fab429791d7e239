"""Judging: hits of the performance against hits of the target, matched in time."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from musician import AudioInputError, EvaluationInputs, Evaluator, MetricSpec, NoteEvent
from musician.matching import NOTE_METRIC_SPECS, match_notes, note_metrics

from musician_drum_pad.percepts import DrumOnsets

METRICS = {
    "hit_count_accuracy": MetricSpec("fraction", True, "1 - |performed hits - target hits| / "
                                     "target hits, at least 0", perfect=1.0),
    "matched_hits": MetricSpec("count", True, "target hits with a performed hit within "
                               "match_tolerance_s"),
    "onset_error_ms": MetricSpec("ms", False, "mean |onset difference| of matched hits (null "
                                 "if none matched)", perfect=0.0),
    "loudness_error_db": MetricSpec("dB", False, "mean |loudness difference| of matched hits "
                                    "(null if none matched)", perfect=0.0),
    "onset_f1": NOTE_METRIC_SPECS["onset_f1"],
    "max_contact_force_n": MetricSpec("N", False, "largest contact force on the pad (simulation "
                                      "truth)"),
    "within_safety_limit": MetricSpec("bool", True, "max_contact_force_n <= the pad's limit",
                                      perfect=1.0),
}


class DrumEvaluator(Evaluator):
    """Hits matched one to one in time (mir_eval's onset F-measure). The target hits are those of
    the true score (``--score``) when one is given, else those heard."""

    def __init__(self, config, instrument) -> None:
        self.config, self.instrument = config, instrument

    @property
    def metric_specs(self) -> Mapping[str, MetricSpec]:
        return METRICS

    def _hits(self, inputs: EvaluationInputs) -> tuple[list[NoteEvent], list[NoteEvent]]:
        # The true score, when one is given, is what should have been played; what was heard
        # in the target recording is only the robot's belief about it.
        want = list(inputs.score) if inputs.score is not None else list(inputs.target.percepts)
        got = list(inputs.performance_percepts)
        if not got:
            try:
                got = DrumOnsets(self.config).extract(inputs.performance.audio)
            except AudioInputError:
                got = []  # a silent performance
        return want, got

    def _match(self, want: list[NoteEvent], got: list[NoteEvent]) -> list[tuple[NoteEvent, NoteEvent]]:
        """One-to-one pairs within ``match_tolerance_s`` (mir_eval's bipartite matching,
        :func:`musician.matching.match_notes`)."""
        pairs = match_notes(want, got, onset_tolerance_s=self.config.match_tolerance_s)
        return [(want[i], got[j]) for i, j in pairs]

    def evaluate(self, inputs: EvaluationInputs) -> dict[str, Any]:
        want, got = self._hits(inputs)
        pairs = self._match(want, got)
        onset = [abs(g.onset_s - w.onset_s) * 1000 for w, g in pairs]
        loud = [abs(g.loudness_db - w.loudness_db) for w, g in pairs
                if g.loudness_db is not None and w.loudness_db is not None]
        force = float(inputs.truth.max_contact_force_n)
        return {
            "hit_count_accuracy": max(0.0, 1 - abs(len(got) - len(want)) / max(1, len(want))),
            "matched_hits": len(pairs),
            "onset_error_ms": float(np.mean(onset)) if onset else None,
            "loudness_error_db": float(np.mean(loud)) if loud else None,
            "onset_f1": note_metrics(want, got, self.config.match_tolerance_s)["onset_f1"],
            "max_contact_force_n": force,
            "within_safety_limit": force <= self.instrument.safety.max_contact_force_n,
        }

    def plot(self, inputs: EvaluationInputs, metrics: Mapping[str, Any], plots_dir: Path) -> list[Path]:
        """Target and performance loudness of each hit over time."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        want, got = self._hits(inputs)
        fig, ax = plt.subplots(figsize=(8, 3))
        for hits, style, label in ((want, "o", "target"), (got, "x", "performance")):
            ax.plot([h.onset_s for h in hits], [h.loudness_db for h in hits], style, label=label)
        ax.set(xlabel="onset (s)", ylabel="loudness (dB re full scale)", title="drum pad hits")
        ax.legend()
        path = Path(plots_dir) / "hits.png"
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return [path]
