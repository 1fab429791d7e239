"""A sudden attack's onset is reported where it begins, not half an RMS window (23 ms) before it
(:func:`musician.hearing.attack_time`, session 30), and a swell's stays on its frame."""
from __future__ import annotations

import numpy as np

from musician.hearing import ANALYSIS_RATE_HZ, HearingSettings, attack_time, transcribe
from musician.types import Audio

SR = ANALYSIS_RATE_HZ
HOP = 256


def _struck(hz: float, start_s: float, length_s: float, amplitude: float) -> np.ndarray:
    t = np.arange(int(length_s * SR)) / SR
    note = amplitude * np.sin(2 * np.pi * hz * t) * np.exp(-4.0 * t)
    return np.concatenate([np.zeros(int(round(start_s * SR))), note])


def _melody() -> tuple[np.ndarray, list[float]]:
    """Three struck tones (exponential decay), each over the last one's tail."""
    onsets = [0.5, 1.25, 2.0]
    y = np.zeros(int(3.0 * SR))
    for onset, hz, amplitude in zip(onsets, (440.0, 587.33, 493.88), (0.5, 0.3, 0.4)):
        note = _struck(hz, onset, 0.9, amplitude)
        y[:len(note)] += note[:len(y)]
    return y.astype(np.float32), onsets


def test_struck_notes_are_heard_where_they_begin():
    y, onsets = _melody()
    on = [n.onset_s for n in transcribe(Audio(y, SR))]
    off = [n.onset_s for n in transcribe(Audio(y, SR), HearingSettings(attack_short_s=0.0))]
    assert len(on) == len(off) == len(onsets)
    for heard, framed, true in zip(on, off, onsets):
        assert abs(heard - true) <= 0.003, (heard, true)
        assert -0.04 <= framed - true <= -0.015  # the backtracked frame, half a window early


def test_the_end_of_a_moved_note_stays():
    y, _ = _melody()
    on = transcribe(Audio(y, SR)).notes
    off = transcribe(Audio(y, SR), HearingSettings(attack_short_s=0.0)).notes
    assert len(on) == len(off) == 3
    for a, b in zip(on, off):
        assert a.onset_s >= b.onset_s
        assert abs((a.onset_s + a.duration_s) - (b.onset_s + b.duration_s)) < 1e-9
        assert (a.pitch, a.velocity, a.loudness_db) == (b.pitch, b.velocity, b.loudness_db)


def test_a_swell_keeps_its_frame():
    """A tone swelling 60 dB over 150 ms out of a noise floor (a blown note's rise, about 2.4 dB
    per 6 ms window) steps less than ``attack_step_db``: no sudden attack to move to; the same
    tone struck is placed at its first sample."""
    rng = np.random.default_rng(0)
    t = np.arange(int(1.0 * SR)) / SR
    noise = 3e-4 * rng.standard_normal(len(t))
    gain_db = np.clip(-60.0 + 60.0 * (t - 0.3) / 0.15, -120.0, 0.0)
    tone = 0.3 * np.sin(2 * np.pi * 440.0 * t)
    swell = (noise + np.where(t < 0.3, 0.0, 10.0 ** (gain_db / 20.0)) * tone).astype(np.float32)
    struck = (noise + np.where(t < 0.3, 0.0, np.exp(-4.0 * (t - 0.3))) * tone).astype(np.float32)
    frame = int(round(0.3 * SR / HOP)) - 2  # the backtracked frame: half a window before
    for f in range(frame - 2, frame + 8):
        assert attack_time(swell, SR, HOP, f, HearingSettings()) is None, f
    at = attack_time(struck, SR, HOP, frame, HearingSettings())
    assert at is not None and abs(at - 0.3) <= 0.001
