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

:func:`calibrate_lifts` (a study tool, used by ``scripts/melody_replay.py``; no run calls it) picks
the arm's height over the bars from the learned strike's own trials; tried in session 16 as a
way to bring each bar's loudness to the target and not kept (README, "Twinkle per note").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Callable, Mapping, Sequence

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


def trial_error(y: np.ndarray, sr: int, target_peak: float, config: Any) -> float:
    """One calibration trial's error: ``|peak - target| / target`` of its first strike, 1 for a
    trial not struck exactly once (a margin against missed and double-struck notes)."""
    from musician_xylophone_psyonic.percepts import detect_strikes

    heard = detect_strikes(y, sr, config)
    if len(heard) != 1:
        return 1.0
    return float(abs(float(heard.amplitudes[0]) - target_peak) / target_peak)


def calibrate_lifts(env: Any, actor: Callable[[], Callable[[np.ndarray], Any]], bars: Sequence[int],
                    lifts_m: Sequence[float], seeds: Sequence[int], target_peak: float,
                    per_bar: bool = False) -> dict[int, float]:
    """The arm's height over each of ``bars`` (metres above the trained posture, one of
    ``lifts_m``) at which the learned strike sounds nearest ``target_peak``: every lift is tried
    closed loop on every bar with the same ``seeds`` (one episode each, every uncertainty of the
    hand drawn as in a note) and the lift of least mean :func:`trial_error` is kept (ties: the
    earlier in ``lifts_m``): one lift for all the bars, their trials pooled, or with
    ``per_bar`` one per bar from its own trials. Why: the learned strike's loudness depends on
    where in its swing the mallet meets the bar, the bars do not all sound alike, and the
    strike was learnt on one bar at one height. No ``seeds`` or no lifts: every bar at 0."""
    from musician_xylophone_psyonic.learner import play_episode

    unique = list(dict.fromkeys(int(b) for b in bars))
    if not seeds or not lifts_m:
        return dict.fromkeys(unique, 0.0)
    errors = np.zeros((len(unique), len(lifts_m)))
    for i, bar in enumerate(unique):
        for j, lift in enumerate(lifts_m):
            trials = []
            for seed in seeds:
                play_episode(env, actor(), int(seed), {"note": bar, "lift_m": float(lift)})
                trials.append(trial_error(env.episode_audio(), env.sample_rate, target_peak,
                                          env.config))
            errors[i, j] = float(np.mean(trials))
    if per_bar:
        return {bar: float(lifts_m[int(np.argmin(errors[i]))]) for i, bar in enumerate(unique)}
    best = float(lifts_m[int(np.argmin(errors.mean(axis=0)))])
    return dict.fromkeys(unique, best)


def play_melody(env: Any, actor: Callable[[], Callable[[np.ndarray], Any]], notes: Sequence[int],
                seeds: Sequence[int], target_peak: float, target_time_s: float,
                lifts_m: Mapping[int, float] | None = None) -> tuple[np.ndarray, list[NoteScore]]:
    """Play ``notes`` on ``env`` (a :class:`~musician_xylophone_psyonic.env.XylophoneEnv`), one
    closed-loop episode each from rest over the note's bar (``lifts_m[note]`` metres above the
    trained posture, e.g. from :func:`calibrate_lifts`; default 0); ``actor()`` gives a fresh
    actor (observation -> action) per note. Returns the audio (float64) and the per-note scores."""
    from musician_xylophone_psyonic.learner import play_episode

    pieces, scores = [], []
    for note, seed in zip(notes, seeds):
        lift = float((lifts_m or {}).get(int(note), 0.0))
        play_episode(env, actor(), int(seed), {"note": int(note), "lift_m": lift})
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
