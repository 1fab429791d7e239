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


def test_a_steady_tone_from_the_first_sample_is_heard_for_as_long_as_it_sounds():
    """A 2 s tone from sample 0: the onset strength peaks a few frames in (the window filling
    up), no note of its own; that peak used to end the note after 0.06 s."""
    import numpy as np

    from musician.types import Audio

    t = np.arange(2 * 44100) / 44100
    tone = sum(0.3 / k * np.sin(2 * np.pi * 440.0 * k * t) for k in range(1, 5))
    notes = transcribe(Audio(tone.astype(np.float32), 44100)).notes
    assert [n.pitch for n in notes] == [69]
    assert 1.9 <= notes[0].duration_s <= 2.05
