"""The dynamics of a melody to play: each note's place between the melody's softest and loudest.

The learner maps a note's place (0 = softest, 1 = loudest) linearly onto the explored loudness
range of the string that plays it (V-C: the 5th-95th percentile of D, in dBA above the noise
floor). A heard target (``musician run --target melody.wav``) has each note's heard loudness in
dB (the core's transcriber: the note's own partials at its attack, dBFS, whatever instrument
played it): the place is taken from those levels, so the relative dynamics the robot heard are
what it plays, dB for dB of the melody's range. A score has MIDI velocities only: the place is
taken from them, as in the paper.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from musician.types import NoteEvent


def relative_dynamics(notes: Sequence[NoteEvent]) -> np.ndarray:
    """Each note's place in the melody's dynamic range, in [0, 1]: from the heard loudness (dB)
    when every note has one, else from the MIDI velocities; 0.5 for a melody of one level."""
    if notes and all(n.loudness_db is not None for n in notes):
        levels = np.array([n.loudness_db for n in notes], float)
    else:
        levels = np.array([n.velocity for n in notes], float)
    if len(levels) == 0 or np.ptp(levels) <= 0:
        return np.full(len(levels), 0.5)
    return (levels - levels.min()) / np.ptp(levels)


def level_db(place: float, loudness_range_db: tuple[float, float]) -> float:
    """The loudness (dBA) at ``place`` (0-1) of a string's explored range ``(low, high)``."""
    low, high = loudness_range_db
    return float(low + place * (high - low))
