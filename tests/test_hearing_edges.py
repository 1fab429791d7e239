"""Hearing at the edges of a recording: what a user hears when a note sounds from its first frame."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musician.audio_io import read_audio
from musician.errors import AudioInputError
from musician.hearing import transcribe
from musician.types import Audio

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
    t = np.arange(2 * 44100) / 44100
    tone = sum(0.3 / k * np.sin(2 * np.pi * 440.0 * k * t) for k in range(1, 5))
    notes = transcribe(Audio(tone.astype(np.float32), 44100)).notes
    assert [n.pitch for n in notes] == [69]
    assert 1.9 <= notes[0].duration_s <= 2.05


def _decaying(hz: float, lead_s: float = 0.1, length_s: float = 2.0, sr: int = 22050) -> np.ndarray:
    t = np.arange(int(length_s * sr)) / sr
    return np.where(t < lead_s, 0.0, 0.5 * np.sin(2 * np.pi * hz * (t - lead_s)) * np.exp(-(t - lead_s)))


def test_a_dc_offset_does_not_hide_a_note():
    """A constant offset is inaudible; it used to dominate the level the attack is heard from, and
    an A4 on a 0.3 offset was heard as no note."""
    tone = 0.1 * _decaying(440.0)
    plain = transcribe(Audio(tone.astype(np.float32), 22050)).notes
    offset = transcribe(Audio((tone + 0.3).astype(np.float32), 22050)).notes
    assert [n.pitch for n in plain] == [n.pitch for n in offset] == [69]
    assert offset[0].onset_s == pytest.approx(plain[0].onset_s, abs=0.005)


@pytest.mark.parametrize("hz", [27.5, 41.2, 50.0])
def test_a_tone_below_the_lowest_pitch_heard_is_said_to_be(hz, caplog):
    """pYIN names nothing under HearingSettings.fmin_hz (60 Hz); 27.5 Hz was heard as F2 and
    50 Hz as A#1 at velocity 127, without a word."""
    with caplog.at_level("WARNING", logger="musician.hearing"):
        transcribe(Audio(_decaying(hz).astype(np.float32), 22050))
    assert any("lies below 60 Hz" in r.getMessage() and "notes under B1" in r.getMessage()
               for r in caplog.records)


def test_notes_under_a_mains_hum_are_heard_with_the_warning(caplog):
    """A pure 50 Hz hum 20 dB over the notes holds most of the power below 60 Hz; the notes are
    heard all the same (the first version of the check refused such a recording)."""
    sr = 22050
    t = np.arange(3 * sr) / sr
    y = 0.1 * np.sin(2 * np.pi * 50.0 * t)
    for onset, hz in ((0.5, 440.0), (1.5, 523.25)):
        i = int(onset * sr)
        y[i:] += 0.01 * np.sin(2 * np.pi * hz * t[:len(t) - i]) * np.exp(-2.0 * t[:len(t) - i])
    with caplog.at_level("WARNING", logger="musician.hearing"):
        notes = transcribe(Audio(y.astype(np.float32), sr)).notes
    heard = [(n.pitch, round(n.onset_s, 1)) for n in notes if n.pitch >= 60]
    assert heard == [(69, 0.5), (72, 1.5)]
    assert any("lies below 60 Hz" in r.getMessage() for r in caplog.records)


def test_a_c2_is_heard_and_its_harmonics_carry_a_lower_bass_note(caplog):
    with caplog.at_level("WARNING", logger="musician.hearing"):
        assert [n.pitch for n in transcribe(Audio(_decaying(65.41).astype(np.float32), 22050)).notes] == [36]
        sr = 22050
        t = np.arange(2 * sr) / sr
        bass = sum(0.3 / k * np.sin(2 * np.pi * 55.0 * k * t) for k in range(1, 9)) * np.exp(-t)
        transcribe(Audio(np.concatenate([np.zeros(sr // 10), bass]).astype(np.float32), sr))
    assert not any("lies below" in r.getMessage() for r in caplog.records)


def test_an_offset_that_comes_and_goes_leaves_no_constant_in_the_silence():
    """A half-wave rectified note (a lopsided wave: mean 7e-3, above the offset threshold): taking
    the whole file's mean off left -43.5 dBFS in its silence, which held the note open 2.5 s."""
    y = np.clip(_decaying(440.0, lead_s=0.5, length_s=3.0), 0.0, None) * np.exp(
        -4.0 * np.clip(np.arange(int(3.0 * 22050)) / 22050 - 0.5, 0.0, None))
    notes = transcribe(Audio(y.astype(np.float32), 22050)).notes
    assert [n.pitch for n in notes][:1] == [69]
    assert notes[0].duration_s < 1.5, notes[0]


def test_no_note_ends_after_the_recording():
    sr = 44100
    t = np.arange(int(1.5 * sr)) / sr
    notes = transcribe(Audio((0.3 * np.sin(2 * np.pi * 220.0 * t)).astype(np.float32), sr)).notes
    assert notes and max(n.onset_s + n.duration_s for n in notes) <= 1.5 + 1e-9


@pytest.mark.parametrize("melody, pitches", [
    (((0.0, 48, 0.2), (0.2, 50, 5.0)), [48, 50]),   # C3 cut at its attack, then a long D3
    (((0.0, 48, 0.5), (0.25, 48, 0.25)), [48]),     # C3 struck again while it sounds: the
])                                                  # second strike may or may not be heard
def test_a_recording_cut_at_its_first_attack_is_heard_without_phantom_notes(tmp_path, melody, pitches):
    """Piano renders that begin at a note's first sample: the onset detector kept every flux
    ripple (the largest peak was the first note's window filling up) and named them F#6, A6,
    G#6 or A#5; the recording is now heard as if silence came before it."""
    from musician.audio_io import write_score
    from musician.registry import PluginRegistry
    from musician.render import render_score
    from musician.types import NoteEvent, Score

    score = write_score(tmp_path / "cut.mid", Score(tuple(NoteEvent(t, p, 100, d) for t, p, d in melody)))
    audio = render_score(PluginRegistry(), "piano_hand", score, tmp_path / "cut.wav")
    notes = transcribe(audio).notes
    assert sorted(set(n.pitch for n in notes)) == pitches  # no phantom F#6, A6, G#6 or A#5
    assert notes[0].onset_s == 0.0 and notes[0].pitch == 48
