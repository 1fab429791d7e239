"""Fitting a heard melody to an instrument, and the common melody metrics: pure functions.

An instrument's playable notes are a set of MIDI pitches (its range, restricted to its scale,
e.g. the guzheng's D-major pentatonic from D2 to D6): :func:`playable_pitches` builds one.
:func:`choose_transposition` picks the shift, in semitones, that makes the most notes playable;
the metrics score a performance (notes heard in the performance audio, with their loudness)
against the score transposed by that shift. Times are in seconds, differences in ms.
"""

from __future__ import annotations

import re

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from musician.errors import ConfigError
from musician.types import MetricSpec, Score

MAJOR_PENTATONIC = (0, 2, 4, 7, 9)
"""Scale degrees, in semitones above the tonic, of a major pentatonic scale."""
MATCH_TOLERANCE_S = 0.1
"""A played note matches a score note within this onset difference (and at its pitch)."""
MAX_SHIFT = 36
"""``auto`` searches shifts from -MAX_SHIFT to +MAX_SHIFT semitones."""


@dataclass(frozen=True)
class Transposition:
    """The shift chosen for a melody and what is still unplayable after it."""

    shift_semitones: int
    pitches: tuple[int, ...]
    """The melody's pitches after the shift, in their original order."""
    unplayable: tuple[int, ...]
    """Indices (into the melody) of notes whose shifted pitch the instrument cannot play."""


def playable_pitches(low: int, high: int, scale: Sequence[int] | None = None,
                     tonic: int = 0) -> frozenset[int]:
    """MIDI pitches from ``low`` to ``high`` (inclusive) whose pitch class is in ``scale``
    (semitones above ``tonic``'s pitch class; every pitch class when ``scale`` is None)."""
    if low > high:
        raise ConfigError(f"playable range is empty: low {low} > high {high}")
    classes = None if scale is None else {(tonic + d) % 12 for d in scale}
    return frozenset(p for p in range(low, high + 1) if classes is None or p % 12 in classes)


def choose_transposition(pitches: Iterable[int], playable: Iterable[int],
                         mode: str | int = "auto") -> Transposition:
    """The shift of a melody onto an instrument.

    ``mode`` is ``"auto"`` (the shift in -36..36 that makes the most notes playable; on a tie
    the smallest absolute shift, and of +k and -k the upward one), ``"none"`` (no shift) or an
    integer number of semitones (also as a string, e.g. ``"-12"``).
    """
    melody = [int(p) for p in pitches]
    allowed = frozenset(int(p) for p in playable)
    if not allowed:
        raise ConfigError("the instrument has no playable pitches")
    if mode == "auto":
        def key(shift: int) -> tuple[int, int, int]:
            return (-sum(p + shift in allowed for p in melody), abs(shift), -shift)

        shift = min(range(-MAX_SHIFT, MAX_SHIFT + 1), key=key)
    elif mode == "none":
        shift = 0
    else:
        try:  # a string: ASCII digits only (int() also reads other scripts' digits and 1_2)
            if isinstance(mode, str) and not re.fullmatch(r"\s*[+-]?[0-9]+\s*", mode):
                raise ValueError(mode)
            if isinstance(mode, bool) or (isinstance(mode, float) and not mode.is_integer()):
                raise TypeError(mode)  # int(True), int(1.5) would be a shift nobody asked for
            shift = int(mode)
        except (TypeError, ValueError):
            raise ConfigError(f"transpose must be auto, none or a number of semitones, "
                              f"got {mode!r}") from None
        if abs(shift) > 127:  # more than the whole MIDI range moves every note off it
            raise ConfigError(f"transpose must be within -127..127 semitones, got {shift}")
    shifted = tuple(p + shift for p in melody)
    return Transposition(shift, shifted, tuple(i for i, p in enumerate(shifted) if p not in allowed))


def match_notes(score: Score, played: Score, shift: int = 0,
                tolerance_s: float = MATCH_TOLERANCE_S) -> list[tuple[int, int]]:
    """One-to-one pairs ``(score index, played index)`` of notes at the score's shifted pitch
    with onsets within ``tolerance_s`` (mir_eval's maximum bipartite matching)."""
    import mir_eval

    ref = [i for i, n in enumerate(score) if n.pitch is not None]
    est = [j for j, n in enumerate(played) if n.pitch is not None]
    if not ref or not est:
        return []

    def arrays(notes: Score, idx: list[int], offset: int) -> tuple[np.ndarray, np.ndarray]:
        iv = np.array([[notes[i].onset_s, notes[i].onset_s + 1.0] for i in idx])
        hz = np.array([440.0 * 2.0 ** ((notes[i].pitch + offset - 69) / 12.0) for i in idx])
        return iv, hz

    ref_iv, ref_hz = arrays(score, ref, shift)
    est_iv, est_hz = arrays(played, est, 0)
    pairs = mir_eval.transcription.match_notes(ref_iv, ref_hz, est_iv, est_hz,
                                               onset_tolerance=tolerance_s, pitch_tolerance=50.0,
                                               offset_ratio=None)
    return sorted((ref[i], est[j]) for i, j in pairs)


def melody_note_accuracy(score: Score, played: Score, shift: int = 0) -> float:
    """Matched notes / (score notes + extra played notes): 1.0 only when every note is played
    at the shifted pitch within 100 ms and nothing else is played."""
    matched = len(match_notes(score, played, shift))
    denominator = len(score) + len(played) - matched
    return matched / denominator if denominator else 1.0


def melody_onset_time_diff_ms(score: Score, played: Score, shift: int = 0) -> float:
    """Mean absolute onset difference, in ms, of the matched notes (nan if none match)."""
    pairs = match_notes(score, played, shift)
    if not pairs:
        return float("nan")
    return float(np.mean([abs(played[j].onset_s - score[i].onset_s) for i, j in pairs]) * 1e3)


def melody_dynamics_spearman(score: Score, played: Score, shift: int = 0) -> float:
    """Spearman rank correlation between the score's velocities and the loudness (dB, else the
    velocity) of the matched played notes; nan with fewer than three matches or no variation."""
    from scipy.stats import spearmanr

    pairs = match_notes(score, played, shift)
    if len(pairs) < 3:
        return float("nan")
    wanted = [score[i].velocity for i, _ in pairs]
    heard = [played[j].loudness_db if played[j].loudness_db is not None else played[j].velocity
             for _, j in pairs]
    if np.ptp(wanted) == 0 or np.ptp(heard) == 0:
        return float("nan")
    return float(spearmanr(wanted, heard).statistic)


def melody_transposition_semitones(transposition: Transposition) -> int:
    """The chosen shift in semitones."""
    return transposition.shift_semitones


def melody_notes_unplayable(transposition: Transposition) -> int:
    """How many notes were still unplayable after the shift (skipped or refused)."""
    return len(transposition.unplayable)


def melody_metrics(score: Score, played: Score, transposition: Transposition | None = None
                   ) -> dict[str, float | int]:
    """All common melody metrics of one performance (keys as in :data:`MELODY_METRIC_SPECS`)."""
    t = transposition or Transposition(0, tuple(p for p in score.pitches if p is not None), ())
    shift = t.shift_semitones
    return {
        "melody_note_accuracy": melody_note_accuracy(score, played, shift),
        "melody_onset_time_diff_ms": melody_onset_time_diff_ms(score, played, shift),
        "melody_dynamics_spearman": melody_dynamics_spearman(score, played, shift),
        "melody_transposition_semitones": melody_transposition_semitones(t),
        "melody_notes_unplayable": melody_notes_unplayable(t),
    }


MELODY_METRIC_SPECS: dict[str, MetricSpec] = {
    "melody_note_accuracy": MetricSpec(
        "fraction", True, "notes played at the score's (transposed) pitch within 100 ms, over "
        "score notes plus extra played notes (missing and extra notes count against it)", 1.0),
    "melody_onset_time_diff_ms": MetricSpec(
        "ms", False, "mean absolute onset difference of the matched notes", 0.0),
    "melody_dynamics_spearman": MetricSpec(
        "rank correlation", True, "Spearman correlation between the score's velocities and the "
        "loudness of the matched notes heard in the performance audio", 1.0),
    "melody_transposition_semitones": MetricSpec(
        "semitones", None, "shift applied to the score to fit the instrument's range and scale"),
    "melody_notes_unplayable": MetricSpec(
        "count", False, "score notes still unplayable after the shift (skipped or refused)", 0.0),
}
