"""The hearing's faster pYIN (``musician.pyin``, session 21) hears what librosa's pYIN hears, bit
for bit, and ``transcribe`` still writes down the same notes as before it (main 9429e53)."""
from __future__ import annotations

import json
from pathlib import Path

import librosa
import numpy as np
import pytest

from musician.audio_io import read_audio
from musician.hearing import HearingSettings, transcribe
from musician.pyin import banded_viterbi, pyin

FIXTURES = Path(__file__).parent / "fixtures" / "hearing"
HEARING_PYIN = dict(fmin=60.0, fmax=2200.0, sr=22050, frame_length=1024, hop_length=256,
                    resolution=0.25, n_thresholds=50)


def _at_22050(name: str, seconds: float) -> np.ndarray:
    audio = read_audio(FIXTURES / name)
    y = np.asarray(audio.samples, np.float32)[: int(seconds * audio.sample_rate)]
    return librosa.resample(y, orig_sr=audio.sample_rate, target_sr=22050)


@pytest.mark.parametrize("name", ["violin_160bpm_dev.flac", "koto_chords.flac"])
def test_pyin_gives_librosas_pitch_track_bit_for_bit(name):
    """4 s of a bowed melody and of plucked chords, at the hearing's settings: the same f0 (Hz,
    nan where unvoiced), voicing and voiced probability in every frame as ``librosa.pyin``."""
    y = _at_22050(name, 4.0)
    f0, voiced, prob = pyin(y, **HEARING_PYIN)
    f0_l, voiced_l, prob_l = librosa.pyin(y, **HEARING_PYIN)
    assert voiced.any() and not voiced.all()
    np.testing.assert_array_equal(f0, f0_l)
    np.testing.assert_array_equal(voiced, voiced_l)
    np.testing.assert_array_equal(prob, prob_l)


def test_pyin_on_a_glide_silence_and_noise_matches_librosa():
    """A tone gliding an octave (220 -> 440 Hz), then silence, then white noise (seeded): the
    same track as librosa's, at librosa's own default settings too (frame 2048, 0.1 semitone)."""
    sr = 22050
    t = np.arange(int(1.0 * sr)) / sr
    glide = 0.5 * np.sin(2 * np.pi * 220.0 * (t + t ** 2 / 2))
    noise = 0.1 * np.random.default_rng(7).standard_normal(int(0.5 * sr))
    y = np.concatenate([glide, np.zeros(sr // 4), noise]).astype(np.float32)
    for kwargs in (HEARING_PYIN, dict(fmin=65.0, fmax=2093.0, sr=sr)):
        mine, theirs = pyin(y, **kwargs), librosa.pyin(y, **kwargs)
        for a, b in zip(mine, theirs):
            np.testing.assert_array_equal(a, b)


def test_banded_viterbi_takes_an_off_band_jump_where_librosa_does():
    """Ten states, each reaching only its neighbours (a band of 3). At frame 0 only state 0 is
    likely, at frames 1-2 only state 9: no path through the band explains that, so the best path
    jumps off the band (a transition of probability 0, floored at the smallest float), as
    ``librosa.sequence.viterbi`` finds; and on random observations the two agree everywhere."""
    n = 10
    transition = librosa.sequence.transition_local(n, 3, window="triangle", wrap=False)
    prob = np.full((n, 3), 0.0)
    prob[0, 0] = 1.0
    prob[9, 1:] = 1.0
    p_init = np.full(n, 1.0 / n)
    expected = librosa.sequence.viterbi(prob, transition, p_init=p_init)
    assert expected[0] == 0 and expected[-1] == 9
    np.testing.assert_array_equal(banded_viterbi(prob, transition, p_init), expected)
    rng = np.random.default_rng(3)
    prob = rng.random((n, 200)) ** 4
    np.testing.assert_array_equal(banded_viterbi(prob, transition, p_init),
                                  librosa.sequence.viterbi(prob, transition, p_init=p_init))


def test_transcribe_hears_the_same_notes_as_before_the_faster_pyin():
    """Two fixtures, a bowed melody and plucked chords (chords reduced to their top voice): the
    notes ``transcribe`` heard on main 9429e53, before this session's speed-ups, stored in
    ``heard_before_s21.json``: the same onsets, durations and pitches exactly, the same
    velocities and loudness within 1e-9. (With the onsets on their frames: from session 30 a
    sudden attack's reported onset moves within its frames, :func:`musician.hearing.attack_time`,
    after every analysis, which this pins, has run on the frames.)"""
    stored = json.loads((FIXTURES / "heard_before_s21.json").read_text())
    for name, notes in stored["notes"].items():
        heard = transcribe(read_audio(FIXTURES / name), HearingSettings(attack_short_s=0.0))
        assert len(heard) == len(notes), name
        for note, (onset_s, duration_s, pitch, velocity, loudness_db) in zip(heard, notes):
            assert (note.onset_s, note.duration_s, note.pitch) == (onset_s, duration_s, pitch), name
            assert note.velocity == pytest.approx(velocity, abs=1e-9)
            assert note.loudness_db == pytest.approx(loudness_db, abs=1e-9)
