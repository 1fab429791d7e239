"""Matching performed notes to reference notes, and the standard note and onset metrics.

Built on mir_eval: :func:`match_notes` is ``mir_eval.util.match_events`` (a maximum bipartite
matching of onsets within a tolerance) or, with pitches, ``mir_eval.transcription.match_notes``
(onset within the tolerance and pitch within ``pitch_tolerance_cents``); :func:`note_metrics`
returns mir_eval's onset and onset-only note precision, recall and F-measure, plus the mean
absolute onset error of the matched pairs. :data:`NOTE_METRIC_SPECS` documents every key, for an
evaluator's ``metric_specs``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from musician.types import MetricSpec, NoteEvent, midi_to_hz

NOTE_METRIC_SPECS: dict[str, MetricSpec] = {
    "onset_precision": MetricSpec("fraction", True, "mir_eval onset precision: performed onsets "
                                  "within the tolerance of a reference onset", perfect=1.0),
    "onset_recall": MetricSpec("fraction", True, "mir_eval onset recall: reference onsets "
                               "matched by a performed onset", perfect=1.0),
    "onset_f1": MetricSpec("fraction", True, "mir_eval onset F-measure", perfect=1.0),
    "note_precision": MetricSpec("fraction", True, "mir_eval onset-only note precision (onset "
                                 "within the tolerance and pitch within 50 cents)", perfect=1.0),
    "note_recall": MetricSpec("fraction", True, "mir_eval onset-only note recall", perfect=1.0),
    "note_f1": MetricSpec("fraction", True, "mir_eval onset-only note F-measure", perfect=1.0),
    "onset_error_ms": MetricSpec("ms", False, "mean |onset difference| of the onset-matched "
                                 "pairs (null if none matched)", perfect=0.0),
}
"""Units, directions and perfect values of the keys :func:`note_metrics` returns."""


def _onsets(notes: Sequence[NoteEvent]) -> np.ndarray:
    return np.array([n.onset_s for n in notes], dtype=float)


def _intervals(notes: Sequence[NoteEvent], min_duration_s: float = 0.05) -> np.ndarray:
    return np.array([[n.onset_s, n.onset_s + max(n.duration_s, min_duration_s)] for n in notes],
                    dtype=float).reshape(-1, 2)


def _pitches_hz(notes: Sequence[NoteEvent]) -> np.ndarray:
    return np.array([midi_to_hz(n.pitch) for n in notes], dtype=float)


def match_notes(reference: Sequence[NoteEvent], estimate: Sequence[NoteEvent],
                onset_tolerance_s: float = 0.05, with_pitch: bool = False,
                pitch_tolerance_cents: float = 50.0) -> list[tuple[int, int]]:
    """Index pairs ``(reference, estimate)`` matched one to one, sorted by reference index.

    By onset alone (``with_pitch=False``), or by onset and pitch (notes without a pitch never
    match then).
    """
    import mir_eval

    if not reference or not estimate:
        return []
    if not with_pitch:
        pairs = mir_eval.util.match_events(_onsets(reference), _onsets(estimate), onset_tolerance_s)
        return sorted((int(i), int(j)) for i, j in pairs)
    ref = [i for i, n in enumerate(reference) if n.pitch is not None]
    est = [j for j, n in enumerate(estimate) if n.pitch is not None]
    if not ref or not est:
        return []
    r, e = [reference[i] for i in ref], [estimate[j] for j in est]
    pairs = mir_eval.transcription.match_notes(
        _intervals(r), _pitches_hz(r), _intervals(e), _pitches_hz(e),
        onset_tolerance=onset_tolerance_s, pitch_tolerance=pitch_tolerance_cents, offset_ratio=None)
    return sorted((ref[int(i)], est[int(j)]) for i, j in pairs)


def note_metrics(reference: Sequence[NoteEvent], estimate: Sequence[NoteEvent],
                 onset_tolerance_s: float = 0.05) -> dict[str, float | None]:
    """The :data:`NOTE_METRIC_SPECS` metrics of ``estimate`` against ``reference``.

    Two empty sequences score perfectly; one empty sequence scores 0 (error ``None``).
    """
    import mir_eval

    if not reference and not estimate:
        return {"onset_precision": 1.0, "onset_recall": 1.0, "onset_f1": 1.0,
                "note_precision": 1.0, "note_recall": 1.0, "note_f1": 1.0, "onset_error_ms": 0.0}
    out: dict[str, float | None] = dict.fromkeys(NOTE_METRIC_SPECS, 0.0)
    out["onset_error_ms"] = None
    if not reference or not estimate:
        return out
    f, p, r = mir_eval.onset.f_measure(_onsets(reference), _onsets(estimate),
                                       window=onset_tolerance_s)
    out.update(onset_precision=float(p), onset_recall=float(r), onset_f1=float(f))
    pairs = match_notes(reference, estimate, onset_tolerance_s)
    if pairs:
        out["onset_error_ms"] = float(np.mean(
            [abs(estimate[j].onset_s - reference[i].onset_s) * 1000.0 for i, j in pairs]))
    matched = len(match_notes(reference, estimate, onset_tolerance_s, with_pitch=True))
    out["note_precision"] = matched / len(estimate)
    out["note_recall"] = matched / len(reference)
    total = out["note_precision"] + out["note_recall"]
    out["note_f1"] = 2 * out["note_precision"] * out["note_recall"] / total if total else 0.0
    return out


def transcription_f1(reference: Sequence[NoteEvent], estimate: Sequence[NoteEvent],
                      onset_tolerance_s: float = 0.05, pitch_tolerance_cents: float = 50.0) -> float:
    """mir_eval's note F-measure (onsets within ``onset_tolerance_s``, pitch within
    ``pitch_tolerance_cents``, offsets ignored) of an estimated score against a reference."""
    import mir_eval

    def intervals_pitches(score: Sequence[NoteEvent]) -> tuple[np.ndarray, np.ndarray]:
        notes = [n for n in score if n.pitch is not None]
        if not notes:
            return np.zeros((0, 2)), np.zeros(0)
        iv = np.array([[n.onset_s, n.onset_s + max(n.duration_s, 0.01)] for n in notes])
        hz = np.array([midi_to_hz(n.pitch) for n in notes])
        return iv, hz

    ref_iv, ref_hz = intervals_pitches(reference)
    est_iv, est_hz = intervals_pitches(estimate)
    if len(ref_hz) == 0 or len(est_hz) == 0:
        return 1.0 if len(ref_hz) == len(est_hz) else 0.0
    _, _, f1, _ = mir_eval.transcription.precision_recall_f1_overlap(
        ref_iv, ref_hz, est_iv, est_hz, onset_tolerance=onset_tolerance_s,
        pitch_tolerance=pitch_tolerance_cents, offset_ratio=None)
    return float(f1)
