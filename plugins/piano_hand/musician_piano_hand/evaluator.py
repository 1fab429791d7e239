"""Judging a performance as the paper does (Fig. 6), plus standard transcription scores.

Intensity bins (MIDI velocity to the four loudness levels, used for the score and for the keys):

    level 0 (pp/p): 1-47    level 1 (mp): 48-73    level 2 (mf): 74-99    level 3 (f/ff): 100-127

Note matching: score notes and performed (or heard) notes are paired by their onsets alone with
``mir_eval.util.match_events`` (a maximum bipartite matching; a pair must lie within
``MATCH_WINDOW_S``). A matched pair counts for ``note_accuracy`` when the pitches agree and for
``intensity_accuracy`` when the intensity levels agree; both are divided by the number of score
notes plus the number of unmatched performed notes, so missing and extra notes count against
them. Onset differences are taken over the matched pairs.

The performance is measured from the performance itself: the keys the simulation saw go down
(their strike times, pitches and key speeds, through the keyboard's velocity curve), never from
the plan. ``onset_f1`` and ``note_f1`` are mir_eval's onset F-measure (50 ms) and its onset-only
note F-measure (50 ms, pitch within 50 cents) of those key events against the score. Similarity
of the performance audio to the target audio: ``ssim`` of their log-power spectrograms and
``mfcc_cosine`` (mean over frames of the cosine between MFCC vectors, coefficients 1-19).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from musician import dsp, matching
from musician.interfaces import EvaluationInputs, Evaluator
from musician.types import Audio, MetricSpec, NoteEvent

from musician_piano_hand.config import PianoHandConfig

log = logging.getLogger(__name__)

VELOCITY_BIN_EDGES = (48, 74, 100)
"""Lower MIDI-velocity edge of intensity levels 1, 2 and 3."""
MATCH_WINDOW_S = 0.25
"""Largest onset difference of a matched pair (below half the 333 ms of an eighth at 90 BPM)."""

PAPER_ROBOT = {"note_accuracy": (1.0, 1.0), "intensity_accuracy": (0.68, 0.84),
               "onset_time_diff_ms": (130.0, 260.0)}
"""The paper's musician hand on M1-M3 (Fig. 6A): ranges over the three melodies."""
PAPER_PIANISTS = {"note_accuracy": (33 / 37, 1.0), "intensity_accuracy": (0.78, 1.0),
                  "onset_time_diff_ms": (0.0, 120.0)}
"""The paper's four pianists on M1 (Fig. 6A): 0-4 mistakes in 37 notes, intensity 78-100 %,
time difference below 120 ms."""


def velocity_level(velocity: float) -> int:
    """Intensity level 0-3 of a MIDI velocity (see the module docstring)."""
    return int(np.searchsorted(VELOCITY_BIN_EDGES, round(float(velocity), 6), side="right"))


def match_notes(reference: Sequence[NoteEvent], estimate: Sequence[NoteEvent],
                window_s: float = MATCH_WINDOW_S) -> list[tuple[int, int]]:
    """Index pairs (reference, estimate) of notes matched by onset (mir_eval bipartite matching,
    :func:`musician.matching.match_notes`)."""
    return matching.match_notes(reference, estimate, onset_tolerance_s=window_s)


def compare(reference: Sequence[NoteEvent], estimate: Sequence[NoteEvent],
            window_s: float = MATCH_WINDOW_S) -> dict[str, float]:
    """Note and intensity accuracy and onset differences of ``estimate`` against ``reference``."""
    pairs = match_notes(reference, estimate, window_s)
    denominator = len(reference) + (len(estimate) - len(pairs))
    if denominator == 0:  # nothing asked, nothing played: no evidence of playing, not perfection
        return {"note": 0.0, "intensity": 0.0, "diff_ms": float("nan"), "diff_std_ms": float("nan")}
    notes = sum(reference[i].pitch == estimate[j].pitch for i, j in pairs)
    levels = sum(velocity_level(reference[i].velocity) == _level(estimate[j]) for i, j in pairs)
    diffs = [1000.0 * abs(estimate[j].onset_s - reference[i].onset_s) for i, j in pairs]
    return {"note": notes / denominator, "intensity": levels / denominator,
            "diff_ms": float(np.mean(diffs)) if diffs else float("nan"),
            "diff_std_ms": float(np.std(diffs)) if diffs else float("nan")}


def _level(note: NoteEvent) -> int:
    return int(note.intensity) if note.intensity is not None else velocity_level(note.velocity)


MFCC_TIMEOUT_S = 60.0
"""Seconds the evaluation waits for the forked MFCC comparison (a fraction of a second at idle)
before it kills the child and computes it itself (a hung fork must not stall the run for
``Pending.TIMEOUT_S``)."""


class PianoHandEvaluator(Evaluator):
    """Metrics of paper 000, Fig. 6 (quantitative and qualitative), and mir_eval scores."""

    def __init__(self, config: PianoHandConfig, instrument: Any) -> None:
        self.config = config
        self.instrument = instrument

    @property
    def metric_specs(self) -> Mapping[str, MetricSpec]:
        frac = "fraction"
        return {
            "percept_note_accuracy": MetricSpec(frac, True, "Notes of the target heard with the "
                                                "right pitch, against the score (matched by onset)."),
            "percept_intensity_accuracy": MetricSpec(frac, True, "Notes of the target heard with "
                                                     "the score's intensity level."),
            "note_accuracy": MetricSpec(frac, True, "Performed key strikes with the score's pitch "
                                        "(missing and extra notes count against it).", 1.0),
            "intensity_accuracy": MetricSpec(frac, True, "Performed key strikes whose velocity "
                                             "level matches the score's.", 1.0),
            "onset_time_diff_ms": MetricSpec("ms", False, "Mean absolute difference between "
                                             "performed and score onsets (matched notes).", 0.0),
            "onset_time_diff_ms_std": MetricSpec("ms", False, "Standard deviation of the absolute "
                                                 "onset differences.", 0.0),
            "ssim": MetricSpec(frac, True, "Structural similarity of the target's and the "
                               "performance's log-power spectrograms (scikit-image).", 1.0),
            "mfcc_cosine": MetricSpec(frac, True, "Mean cosine similarity of their MFCC frames "
                                      "(coefficients 1-19, librosa).", 1.0),
            "onset_f1": MetricSpec(frac, True, "mir_eval onset F-measure of the key strikes "
                                   "against the score (50 ms).", 1.0),
            "note_f1": MetricSpec(frac, True, "mir_eval onset-only note F-measure of the key "
                                  "strikes against the score (50 ms, 50 cents).", 1.0),
            "cv_note_accuracy": MetricSpec(frac, True, "Cross-validated accuracy (cv_folds folds, "
                                           "5 by default) of the note CNN on babbling (paper: "
                                           "0.984)."),
            "cv_intensity_accuracy": MetricSpec(frac, True, "Cross-validated accuracy (cv_folds "
                                                "folds, 5 by default) of the intensity MLP on "
                                                "babbling (paper: 0.862)."),
            "notes_performed": MetricSpec("count", None, "Key strikes in the performance."),
            "notes_in_score": MetricSpec("count", None, "Notes of the score (or of the heard "
                                         "target when there is no score)."),
        }

    # -- measuring ----------------------------------------------------------------------------

    def performed_notes(self, inputs: EvaluationInputs) -> list[NoteEvent]:
        """Key strikes of the performance as note events (simulation's key events)."""
        notes = []
        for e in sorted(inputs.truth.excitations, key=lambda x: x.time_s):
            velocity = self.instrument.midi_velocity(e.strength)
            duration = (e.release_s - e.time_s) if e.release_s is not None else 0.0
            notes.append(NoteEvent(float(e.time_s), int(e.element), velocity, duration,
                                   velocity_level(velocity)))
        return notes

    def evaluate(self, inputs: EvaluationInputs) -> dict[str, float | int | bool | None]:
        score = list(inputs.score) if inputs.score is not None else None
        reference = score if score is not None else list(inputs.target.percepts)
        if score is None:
            log.warning("no score given: the performance is compared with what was heard")
        performed = self.performed_notes(inputs)
        metrics: dict[str, Any] = {}
        heard = list(inputs.target.percepts)
        if score is not None and inputs.target.audio is not None:
            p = compare(score, heard)
            metrics["percept_note_accuracy"] = p["note"]
            metrics["percept_intensity_accuracy"] = p["intensity"]
        else:
            metrics["percept_note_accuracy"] = None
            metrics["percept_intensity_accuracy"] = None
        q = compare(reference, performed)
        metrics["note_accuracy"] = q["note"]
        metrics["intensity_accuracy"] = q["intensity"]
        metrics["onset_time_diff_ms"] = _finite(q["diff_ms"])
        metrics["onset_time_diff_ms_std"] = _finite(q["diff_std_ms"])
        target_audio = inputs.target.audio
        if target_audio is not None:
            metrics["ssim"], metrics["mfcc_cosine"] = self.similarity(target_audio,
                                                                      inputs.performance.audio)
        else:
            metrics["ssim"] = metrics["mfcc_cosine"] = None
        metrics.update(transcription_scores(reference, performed))
        report = inputs.learner_report
        metrics["cv_note_accuracy"] = _maybe(report.get("cv_note_accuracy"))
        metrics["cv_intensity_accuracy"] = _maybe(report.get("cv_intensity_accuracy"))
        metrics["notes_performed"] = len(performed)
        metrics["notes_in_score"] = len(reference)
        return metrics

    def similarity(self, target: Audio, performance: Audio) -> tuple[float, float]:
        """``spectrogram_ssim`` and ``mfcc_cosine`` of the two recordings. With ``fit_processes``
        > 1 the MFCCs are computed in a forked process while this one computes the SSIM (two
        pure functions: the same numbers; :class:`~musician_piano_hand.training_jobs.Pending`
        computes them here should the child fail)."""
        if self.config.fit_processes <= 1:
            return spectrogram_ssim(target, performance), mfcc_cosine(target, performance)
        from musician_piano_hand.training_jobs import Pending

        pending = Pending(mfcc_cosine, target, performance, timeout_s=MFCC_TIMEOUT_S)
        try:
            ssim = spectrogram_ssim(target, performance)
        except BaseException:
            pending.cancel()
            raise
        return ssim, pending.result()

    # -- plots (Fig. 5 and 6) -----------------------------------------------------------------

    def plot(self, inputs: EvaluationInputs, metrics: Mapping[str, Any], plots_dir: Path) -> list[Path]:
        from musician_piano_hand import plots

        return plots.write_all(inputs, metrics, Path(plots_dir), self.config)


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _maybe(x: Any) -> float | None:
    return None if x is None else float(x)


def _fit_length(y: np.ndarray, n: int) -> np.ndarray:
    """``y`` cropped or padded with silence to ``n`` samples (float32)."""
    out = np.zeros(n, np.float32)
    out[:min(n, len(y))] = y[:n]
    return out


def _log_spectrogram(audio: Audio) -> np.ndarray:
    S, _, _ = dsp.stft_power(audio.samples, audio.sample_rate, n_fft=2048, hop_length=512)
    return 10.0 * np.log10(S + 1e-10)


def spectrogram_ssim(a: Audio, b: Audio) -> float:
    """SSIM of two recordings' log-power spectrograms (dB, clipped 80 dB below the louder peak),
    the performance cropped or padded with silence to the target's length."""
    from skimage.metrics import structural_similarity

    y = _fit_length(b.samples, len(a.samples))
    A, B = _log_spectrogram(a), _log_spectrogram(Audio(y, b.sample_rate))
    top = max(A.max(), B.max())
    A, B = np.clip(A, top - 80, top), np.clip(B, top - 80, top)
    return float(structural_similarity(A, B, data_range=80.0))


def mfcc_cosine(a: Audio, b: Audio) -> float:
    """Mean over time-aligned frames of the cosine similarity of MFCC vectors (1-19); frames
    digitally silent in both count as equal."""
    y = _fit_length(b.samples, len(a.samples))
    A = dsp.mfcc(a.samples, a.sample_rate)[1:]
    B = dsp.mfcc(y, b.sample_rate)[1:]
    na, nb = np.linalg.norm(A, axis=0), np.linalg.norm(B, axis=0)
    both_silent = (na < 1e-6) & (nb < 1e-6)
    cos = (A * B).sum(axis=0) / np.maximum(na * nb, 1e-12)
    cos[both_silent] = 1.0
    return float(np.mean(cos))


def transcription_scores(reference: Sequence[NoteEvent], performed: Sequence[NoteEvent]) -> dict[str, float]:
    """mir_eval onset F-measure and onset-only note F-measure (50 ms), from
    :func:`musician.matching.note_metrics`."""
    if not reference or not performed:
        return {"onset_f1": 0.0, "note_f1": 0.0}
    scores = matching.note_metrics(reference, performed, onset_tolerance_s=0.05)
    return {"onset_f1": float(scores["onset_f1"]), "note_f1": float(scores["note_f1"])}
