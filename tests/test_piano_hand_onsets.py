"""The hand's onset picker (``percepts._flux_onsets``): with the weak-onset confirmation on
(``weak_onset_bins``: several flux-band bins rise ``weak_onset_rise_db``; 3 by default, 0 off) a soft
note struck while louder ones ring is heard as a note, and noise or a decaying tail adds no onsets."""

from __future__ import annotations

import numpy as np

from musician.types import Audio, midi_to_hz
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand import percepts

SR = 44100
TOTAL_S = 6.0


def _note(pitch: int, onset_s: float, amplitude: float) -> np.ndarray:
    """A decaying harmonic tone (8 partials, higher ones faster), ``TOTAL_S`` long."""
    t = np.arange(int(TOTAL_S * SR)) / SR
    y = np.zeros_like(t)
    on = t >= onset_s
    tt = t[on] - onset_s
    f0 = midi_to_hz(pitch)
    for k in range(1, 9):
        y[on] += amplitude / k * np.sin(2 * np.pi * k * f0 * tt) * np.exp(-tt * (1.5 + 0.5 * k))
    return y


def _onsets(y: np.ndarray, **options: float) -> np.ndarray:
    return percepts.analyse(Audio(y.astype(np.float32), SR), PianoHandConfig(**options)).onsets_s


def _loud_pair() -> np.ndarray:
    return _note(48, 0.5, 0.5) + _note(52, 2.0, 0.5)


def test_soft_note_under_ringing_notes_is_found() -> None:
    # G3 35 dB below the two loud notes still ringing: its flux peak is under flux_threshold
    y = _loud_pair() + _note(55, 3.5, 0.5 * 10 ** (-35 / 20))
    found = _onsets(y, weak_onset_bins=3)
    assert len(found) == 3
    assert np.all(np.abs(found - np.array([0.5, 2.0, 3.5])) < 0.03)
    # the picker without the confirmation drops it: what the cases with soft notes lost
    assert len(_onsets(y, weak_onset_bins=0)) == 2
    assert len(_onsets(y)) == 3  # on by default


def test_found_soft_note_is_marked_weak() -> None:
    # the note only the weak-onset rule finds is marked, for the placement to leave it out
    y = _loud_pair() + _note(55, 3.5, 0.5 * 10 ** (-35 / 20))
    spectra = percepts.analyse(Audio(y.astype(np.float32), SR), PianoHandConfig())
    assert spectra.weak is not None
    assert spectra.weak.tolist() == [False, False, True]
    off = percepts.analyse(Audio(y.astype(np.float32), SR), PianoHandConfig(weak_onset_bins=0))
    assert off.weak is None and len(off.onsets_s) == 2


def test_noise_and_tails_add_no_onsets() -> None:
    rng = np.random.default_rng(0)
    y = _loud_pair() + _note(55, 3.5, 0.5)
    rms = float(np.sqrt(np.mean(y[int(0.5 * SR):] ** 2)))
    noisy = y + rng.normal(0.0, rms * 10 ** (-30 / 20), len(y))  # 30 dB SNR, as the noise case
    for signal in (y, noisy):
        found = _onsets(signal, weak_onset_bins=3)
        assert len(found) == 3, found
        assert np.all(np.abs(found - np.array([0.5, 2.0, 3.5])) < 0.03)
