"""What the real robot's recordings show, measured the same way on them and on the simulation.

The authors' recordings of the real hand striking key B (``../shared/data/xylophone_psyonic/
robot/``: three reference strikes and 32 episodes of two real PPO training runs) are the robot's
sound chain, separately from the human targets. :func:`measure_recording` gives, for one
recording (real or simulated, 44.1 kHz):

* ``floor_db``: the noise floor, RMS (dB re full scale) of the quietest 10 % of 100 ms windows
  once the bar's partials are removed (FFT band-stop +-60 Hz around each), so that a ringing
  bar does not count as noise;
* ``servo_db``: the servo noise, the same residual's loudest 20 % of the windows of the first
  1.5 s (where the hand moves; the authors filter "motor noise whose amplitude is around 0.02")
  that lie away from every strike (50 ms before to 300 ms after: an impact's click is broadband);
* ``strikes``: times (s) and peaks of the strikes heard (:func:`~.percepts.detect_strikes`);
* ``decay_per_s``: the amplitude decay rate (1/s) of the fundamental after the last strike,
  fitted on its STFT band level while it is 10 dB above the floor (None if too short).

:func:`split_decays` separates the decays into the mallet resting on the bar (fast) and lifted
from it (slow) at the largest gap of their logarithms. ``scripts/calibrate_robot.py`` fits the
plugin's robot sound chain from these figures (``data/robot_calibration.json``) and plots the fit
against the recordings.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

DATA_DIR = Path(__file__).parent / "data"
ROBOT_CALIBRATION_FILE = DATA_DIR / "robot_calibration.json"
WINDOW_S = 0.1
ACTION_S = 1.5
PARTIAL_BAND_HZ = 60.0


def bar_partials_hz() -> np.ndarray:
    """The recorded B6 bar's partial frequencies (Hz), from the human-recording calibration."""
    from musician_xylophone_psyonic.audio import load_calibration

    cal = load_calibration()
    return cal.fundamental_hz * np.asarray(cal.ratios, float)


def residual(y: np.ndarray, sr: int) -> np.ndarray:
    """``y`` with the bar's partials removed (FFT band-stop of +-60 Hz around each)."""
    spectrum = np.fft.rfft(np.asarray(y, np.float64))
    freqs = np.fft.rfftfreq(len(y), 1.0 / sr)
    for f in bar_partials_hz():
        spectrum[np.abs(freqs - f) <= PARTIAL_BAND_HZ] = 0.0
    return np.fft.irfft(spectrum, n=len(y))


def window_levels_db(y: np.ndarray, sr: int) -> np.ndarray:
    """RMS of consecutive 100 ms windows, dB re full scale (floored at -120)."""
    w = int(WINDOW_S * sr)
    n = len(y) // w
    rms = np.sqrt(np.mean(np.asarray(y[:n * w]).reshape(n, w) ** 2, axis=1))
    return 20.0 * np.log10(np.maximum(rms, 1e-6))


def fundamental_decay(y: np.ndarray, sr: int, onset_s: float, floor_db: float) -> float | None:
    """Amplitude decay rate (1/s) of the fundamental after ``onset_s``: a line fitted to its
    STFT band level (dB) from 50 ms after the onset while it stays 10 dB above the floor."""
    n_fft, hop = 2048, 512
    f0 = bar_partials_hz()[0]
    start = int((onset_s + 0.05) * sr)
    seg = np.asarray(y[start:], np.float64)
    if len(seg) < n_fft + 4 * hop:
        return None
    frames = np.lib.stride_tricks.sliding_window_view(seg, n_fft)[::hop]
    spectrum = np.abs(np.fft.rfft(frames * np.hanning(n_fft), axis=1))
    freqs = np.fft.rfftfreq(n_fft, 1.0 / sr)
    band = np.abs(freqs - f0) <= 40.0
    level = 20 * np.log10(np.maximum(np.sqrt((spectrum[:, band] ** 2).sum(1)), 1e-12))
    # the floor of this band: white noise of floor_db spread over the band's bins
    noise_band = 20 * np.log10(10 ** (floor_db / 20) * np.sqrt(band.sum() * n_fft * 0.375))
    above = np.flatnonzero(level < noise_band + 10.0)
    end = int(above[0]) if len(above) else len(level)
    if end < 4:
        return None
    t = np.arange(end) * hop / sr
    slope_db_s = np.polyfit(t, level[:end], 1)[0]
    return float(-slope_db_s * np.log(10.0) / 20.0)


def measure_recording(y: np.ndarray, sr: int, config: Any = None) -> dict:
    """Noise floor, servo noise, strikes and fundamental decay of one recording (see module)."""
    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.percepts import detect_strikes

    config = config or XylophoneConfig()
    y = np.asarray(y, np.float64)
    levels = window_levels_db(residual(y, sr), sr)
    floor_db = float(np.mean(np.sort(levels)[:max(1, len(levels) // 10)]))
    strikes = detect_strikes(y[:int(2.0 * sr)], sr, config)
    starts = np.arange(len(levels)) * WINDOW_S
    clear = np.ones(len(levels), bool)
    for t in strikes.times_s:
        clear &= (starts + WINDOW_S < t - 0.05) | (starts > t + 0.3)
    moving = levels[(starts < ACTION_S) & clear]
    servo_db = (float(np.mean(np.sort(moving)[-max(1, len(moving) // 5):])) if len(moving)
                else floor_db)
    decay = (fundamental_decay(y, sr, float(strikes.times_s[-1]), floor_db)
             if len(strikes) else None)
    return {"floor_db": floor_db, "servo_db": servo_db,
            "strike_times_s": [float(t) for t in strikes.times_s],
            "strike_peaks": [float(a) for a in strikes.amplitudes], "decay_per_s": decay}


def split_decays(decays: list[float | None]) -> tuple[list[float], list[float]]:
    """(lifted, resting): the positive decay rates split in two groups where the summed
    within-group variance of their logarithms is least."""
    values = np.sort(np.asarray([d for d in decays if d is not None and d > 0], float))
    if len(values) < 2:
        return list(values), []
    logs = np.log(values)
    cost = [np.var(logs[:k]) * k + np.var(logs[k:]) * (len(logs) - k) for k in range(1, len(logs))]
    cut = int(np.argmin(cost)) + 1
    return list(values[:cut]), list(values[cut:])


def is_silent(y: np.ndarray) -> bool:
    """A recording of (nearly) digital silence, peak below -60 dBFS: two of the authors'
    episodes hold no sound at all."""
    return float(np.max(np.abs(y))) < 1e-3
