"""Whose ears hear a target: the hand's own CNN/MLP, or the core's transcriber.

The hand's CNN names only the keys it babbled on (C3-F3) and its MLP only the intensities it
played; a recording of other notes (another instrument, another register) would be heard as those
keys. So the hand first lets the core's transcriber (:func:`musician.hearing.transcribe`, about
1 s of CPU per 10 s of audio) hear the target. When at least :data:`OWN_EARS_SHARE` of the notes it
hears are on the hand's keys, the target is a melody for its own ears (its piano recordings: 36 of
the 37 notes heard in m1.flac are on C3-F3, the other a soft spurious A#5), and the CNN/MLP hear
it after training, as in the paper. Otherwise the core's notes, with their loudness, are what the
hand plays, and notes off its keys are refused, or skipped, before it babbles.
"""

from __future__ import annotations

from typing import Iterable

from musician.types import Audio

OWN_EARS_SHARE = 0.9
"""Share of the notes the core hears that must lie on the hand's keys for its own ears to hear."""


def own_ears_hear(audio: Audio, keys: Iterable[int]) -> bool:
    """Whether the hand's own CNN/MLP should hear target ``audio`` (see the module docstring).
    A target in which the core hears no note is not a melody for them either (the core's path
    then refuses it, before babbling); one too short for the core to hear raises its
    AudioInputError, before babbling too."""
    from musician.hearing import transcribe

    pitches = [p for p in transcribe(audio).pitches if p is not None]
    keys = set(keys)
    return bool(pitches) and sum(p in keys for p in pitches) >= OWN_EARS_SHARE * len(pitches)
