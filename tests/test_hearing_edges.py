"""Hearing at the edges of a recording: what a user hears when a note sounds from its first frame."""
from __future__ import annotations

from pathlib import Path

from musician.audio_io import read_audio
from musician.hearing import transcribe

EXCERPTS = Path(__file__).parent / "fixtures" / "hearing_excerpts"


def test_a_recording_that_starts_on_a_ringing_note_is_heard_without_an_error():
    """A cut that starts inside a guzheng note (nothing before its first frame to rise from)
    used to raise ``ValueError: min() arg is an empty sequence`` in the dyad-subharmonic check."""
    score = transcribe(read_audio(EXCERPTS / "guzheng_note_at_first_frame.flac"))
    assert len(score.notes) >= 1
    assert score.notes[0].onset_s < 0.05
