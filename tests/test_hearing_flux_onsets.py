"""Onsets heard in one pitch's own partials (``HearingSettings.reattack_flux_db``, session 20):
a soft note under a louder one's release, which the mixture's flux does not show."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from musician.audio_io import read_audio, read_score
from musician.hearing import HearingSettings, flux_onsets, transcribe
from musician.matching import transcription_f1
from musician.types import NoteEvent, midi_to_hz

FIXTURES = Path(__file__).parent / "fixtures" / "hearing"
FRAME_S = 256 / 22050


def test_flux_onsets_names_a_soft_note_whose_partials_all_rose_under_a_louder_one():
    """A spectrogram (11.6 ms frames, 5.4 Hz bins): A4 (69) held at full level, its 10 partials
    flat; at frame 50 all 10 partials of D4 (62) rise 20 dB at once (from 50 dB under A4 to 30
    dB under it). One onset is heard, at frame 50, named D4: not its subharmonic D3 (only its
    even partials rose) nor its octave D5 (lower harmonic sum, and D4 is the lower)."""
    freqs = np.fft.rfftfreq(4096, 1 / 22050)
    n = 100
    S = np.full((len(freqs), n), 1e-6)
    for k in range(1, 11):
        S[np.argmin(np.abs(freqs - k * midi_to_hz(69)))] = 1.0
        S[np.argmin(np.abs(freqs - k * midi_to_hz(62)))] = np.where(np.arange(n) >= 50, 0.03, 0.003)
    held = [NoteEvent(onset_s=0.0, pitch=69, velocity=100.0, duration_s=n * FRAME_S)]
    s = HearingSettings(reattack_flux_db=5.0)
    assert flux_onsets(held, (S, freqs), np.array([0]), FRAME_S, s) == {50: 62}
    # the same note held, nothing rising: no onset
    S[:, 50:] = S[:, :1]
    assert flux_onsets(held, (S, freqs), np.array([0]), FRAME_S, s) == {}


def test_reattack_flux_db_hears_a_pp_koto_note_under_a_ff_one():
    """The fixture dev split's koto at 160 BPM: a pp D#5 (75, velocity 24) 0.19 s after an ff
    F#5 (78, velocity 117) still ringing. The mixture's flux shows no onset there, its own
    partials all rise: with ``reattack_flux_db`` 5 it is heard within 50 ms, and every note
    of the melody is heard (note F1 1.0)."""
    audio = read_audio(FIXTURES / "koto_160bpm_dev.flac")
    truth = read_score(FIXTURES / "koto_160bpm_dev.mid")
    heard = transcribe(audio, HearingSettings(reattack_flux_db=5.0))
    assert any(note.pitch == 75 and abs(note.onset_s - 1.812) <= 0.05 for note in heard)
    assert transcription_f1(truth, heard) == 1.0
    assert HearingSettings().reattack_flux_db <= 0  # off by default (session 20's rule)
