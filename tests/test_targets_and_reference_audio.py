"""The core's target check and reference tones, which the conformance kit and plugins rely on."""

from __future__ import annotations

import numpy as np
import pytest

from musician import dsp
from musician.errors import TargetError
from musician.reference_audio import harmonic_tones
from musician.types import NoteEvent, Target, midi_to_hz


def test_require_playable_names_what_cannot_be_played():
    from musician.targets import require_playable

    notes = (60, 62, 64)
    ok = Target(None, (NoteEvent(0.5, 60), NoteEvent(1.0, 64)))
    assert require_playable(ok, notes) == ok.percepts
    with pytest.raises(TargetError, match="holds no notes"):
        require_playable(Target(None, ()), notes)
    with pytest.raises(TargetError, match="MIDI 61 .C#4. at 1.00 s.*C4 D4 E4"):
        require_playable(Target(None, (NoteEvent(0.5, 60), NoteEvent(1.0, 61))), notes)
    with pytest.raises(TargetError, match="unknown pitch at 0.50 s"):
        require_playable(Target(None, (NoteEvent(0.5, None),)), notes)


def test_harmonic_tones_start_at_their_onsets_at_their_pitch():
    notes = [NoteEvent(0.5, 57, 100.0), NoteEvent(1.25, 69, 60.0)]
    audio = harmonic_tones(notes, 44100)
    assert audio.samples.dtype == np.float32 and audio.sample_rate == 44100
    assert np.isclose(audio.peak(), 0.5, atol=1e-3)
    assert audio == harmonic_tones(notes, 44100)  # seeded transients
    y = audio.samples
    assert np.all(y[: int(0.5 * 44100)] == 0) and np.abs(y[int(0.501 * 44100)]) > 0
    for note, end_s in ((notes[0], 1.2), (notes[1], 2.0)):
        seg = y[int((note.onset_s + 0.05) * 44100):int(end_s * 44100)]
        spectrum = np.abs(np.fft.rfft(seg * np.hanning(len(seg))))
        freqs = np.fft.rfftfreq(len(seg), 1 / 44100)
        assert abs(freqs[np.argmax(spectrum)] - midi_to_hz(note.pitch)) < 3.0
    assert not dsp.is_silent(y)
