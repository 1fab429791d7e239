"""A melody played with the learned strike, closed loop, and scored note by note (Sec. V-D).

For every note the hand goes back to rest over the note's bar (the scene is reset there: thumb
at its rest angle, wrist at 0, the arm in the posture that puts the mallet over the bar) and the
learned policy then strikes exactly as it was trained: closed loop, one action per 30 Hz step,
from the joint angles its encoders measure, with every uncertainty of the realistic hand (servo
latency and noise, encoder noise, the trial's strike threshold, mallet slip), for one 2-s
episode. The melody's audio is the notes' episodes one after another (one note every 2 s, the
paper's interval). Unlike the paper's robot, the arm's predefined motion between bars is not
simulated here: each note starts from rest over its bar.

:func:`score_note` scores one note against the learned target: the loudness error (relative
peak error of the note's first strike against the target strike's peak, 1 for no strike), the
timing (the strike's time within its 2 s against the target's strike time), one strike per
note, the pitch heard, and clipping (a sample at full scale).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Callable, Sequence

import numpy as np

CLIP_LEVEL = 0.999
"""A note whose audio reaches this (full scale 1.0) clipped."""


@dataclass(frozen=True)
class NoteScore:
    """How one note of a melody sounded."""

    note: int
    strikes: int
    peak: float
    loudness_error: float
    timing_error_ms: float | None
    pitch: int | None
    clipped: bool


def score_note(y: np.ndarray, sr: int, note: int, target_peak: float, target_time_s: float,
               config: Any) -> NoteScore:
    """Score the 2-s audio ``y`` of ``note`` against the target strike (see the module)."""
    from musician_xylophone_psyonic.percepts import StrikePercepts, detect_strikes

    heard = detect_strikes(y, sr, config)
    if len(heard):
        peak = float(heard.amplitudes[0])
        error = abs(peak - target_peak) / target_peak
        timing = 1000.0 * abs(float(heard.times_s[0]) - target_time_s)
        pitch = StrikePercepts(config).pitch_of(y, sr, float(heard.times_s[0]))
    else:
        peak, error, timing, pitch = 0.0, 1.0, None, None
    return NoteScore(int(note), len(heard), peak, float(error), timing, pitch,
                     bool(np.max(np.abs(y)) >= CLIP_LEVEL))


def play_melody(env: Any, actor: Callable[[], Callable[[np.ndarray], Any]], notes: Sequence[int],
                seeds: Sequence[int], target_peak: float,
                target_time_s: float) -> tuple[np.ndarray, list[NoteScore]]:
    """Play ``notes`` on ``env`` (a :class:`~musician_xylophone_psyonic.env.XylophoneEnv`), one
    closed-loop episode each from rest over the note's bar; ``actor()`` gives a fresh actor
    (observation -> action) per note. Returns the audio (float64) and the per-note scores."""
    from musician_xylophone_psyonic.learner import play_episode

    pieces, scores = [], []
    for note, seed in zip(notes, seeds):
        play_episode(env, actor(), int(seed), {"note": int(note)})
        y = env.episode_audio()
        pieces.append(y)
        scores.append(score_note(y, env.sample_rate, note, target_peak, target_time_s, env.config))
    return (np.concatenate(pieces) if pieces else np.zeros(0)), scores


def summary(scores: Sequence[NoteScore]) -> dict[str, float]:
    """Melody figures: mean loudness error, mean timing error of the struck notes (ms),
    fraction of notes struck exactly once, notes that clipped, fraction heard at their pitch."""
    if not scores:
        return {}
    timings = [s.timing_error_ms for s in scores if s.timing_error_ms is not None]
    return {"melody_loudness_error": float(np.mean([s.loudness_error for s in scores])),
            "melody_timing_error_ms": float(np.mean(timings)) if timings else 0.0,
            "melody_one_strike_fraction": float(np.mean([s.strikes == 1 for s in scores])),
            "melody_clipped_notes": int(sum(s.clipped for s in scores)),
            "melody_pitch_accuracy": float(np.mean([s.pitch == s.note for s in scores]))}


def as_dicts(scores: Sequence[NoteScore]) -> list[dict]:
    """The per-note scores as JSON-ready dicts."""
    return [asdict(s) for s in scores]
