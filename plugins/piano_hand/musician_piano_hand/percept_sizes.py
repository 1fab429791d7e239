"""The sizes of a babbled percept, which both the config's checks and the hearing use.

No imports: :mod:`musician_piano_hand.config` checks ``percept_s`` and ``sample_rate`` against
them, and :mod:`musician_piano_hand.percepts` cuts its percepts with them.
"""

from __future__ import annotations

HOP_PERCEPT = 512
"""Hop (samples) of the percept spectrogram."""
MIN_PERCEPT_FRAMES = 4
"""The fewest spectrogram frames a percept may hold: the note network halves them twice (two
2 x 2 max-poolings), which must leave one."""
PITCH_FRAME = 2048
"""Samples of the YIN frame that hears a babbled percept's pitch."""
PITCH_SEGMENT_MIN_S = 0.1
"""The shortest stretch after an onset whose pitch is heard (s), whatever ``percept_s``."""


def percept_frames(percept_s: float, frame_s: float) -> int:
    """Spectrogram frames (of ``frame_s`` seconds each) of a percept of ``percept_s`` seconds."""
    return max(1, int(round(percept_s / frame_s)))


def pitch_segment_s(percept_s: float) -> float:
    """How long after an onset (s) a babbled percept's pitch is heard, for a ``percept_s`` (s)."""
    return max(percept_s, PITCH_SEGMENT_MIN_S)
