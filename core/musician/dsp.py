"""Shared signal processing, written once: plain functions over arrays, on librosa where it can.

Conventions: ``y`` is a float32 mono signal, ``sr`` its rate in Hz; frame times are in seconds
(frame centre); power spectrograms are ``|X|^2``; levels are dB (re 1.0 full scale unless stated).
"""

from __future__ import annotations

import numpy as np

# librosa is imported inside functions: importing it costs about a second.


def stft_power(y: np.ndarray, sr: int, n_fft: int = 2048, hop_length: int = 512,
               window: str = "hann") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Power spectrogram ``S = |STFT(y)|^2``.

    Returns ``(S, times_s, freqs_hz)`` with ``S`` of shape (n_fft // 2 + 1, frames).
    """
    import librosa

    X = librosa.stft(np.asarray(y, np.float32), n_fft=n_fft, hop_length=hop_length, window=window,
                     center=True, pad_mode="constant")
    S = (np.abs(X) ** 2).astype(np.float32)
    times = librosa.frames_to_time(np.arange(S.shape[1]), sr=sr, hop_length=hop_length)
    freqs = librosa.fft_frequencies(sr=sr, n_fft=n_fft)
    return S, times, freqs


def short_time_energy(S: np.ndarray, freqs_hz: np.ndarray, fmin_hz: float = 0.0,
                      fmax_hz: float | None = None) -> np.ndarray:
    """``E(t) = integral of S(t, f) df`` between ``fmin_hz`` and ``fmax_hz``."""
    fmax_hz = float(freqs_hz[-1]) if fmax_hz is None else fmax_hz
    band = (freqs_hz >= fmin_hz) & (freqs_hz <= fmax_hz)
    df = float(freqs_hz[1] - freqs_hz[0]) if len(freqs_hz) > 1 else 1.0
    return S[band].sum(axis=0) * df


def pick_peaks(envelope: np.ndarray, times_s: np.ndarray, min_separation_s: float,
               threshold: float, prominence: float | None = None) -> np.ndarray:
    """Times of local maxima of ``envelope`` above ``threshold``.

    A peak must be the largest value within ``min_separation_s`` on each side; ``prominence``
    (same units as the envelope) rejects ripples on a decaying note.
    """
    from scipy.signal import find_peaks

    if len(times_s) < 2:
        return np.zeros(0)
    frame_s = float(times_s[1] - times_s[0])
    distance = max(1, int(round(min_separation_s / frame_s)))
    peaks, _ = find_peaks(envelope, height=threshold, distance=distance, prominence=prominence)
    return np.asarray(times_s)[peaks]


def estimate_pitch_hz(y: np.ndarray, sr: int, fmin_hz: float, fmax_hz: float,
                      frame_length: int = 4096) -> float:
    """Fundamental frequency in Hz of a short note segment (median of YIN over its frames).

    Returns ``nan`` if the segment is shorter than one frame.
    """
    import librosa

    y = np.asarray(y, np.float32)
    if len(y) < frame_length:
        return float("nan")
    f0 = librosa.yin(y, fmin=fmin_hz, fmax=fmax_hz, sr=sr, frame_length=frame_length,
                     hop_length=frame_length // 4)
    return float(np.median(f0))


def a_weighting_db(freqs_hz: np.ndarray) -> np.ndarray:
    """A-weighting in dB at each frequency (IEC 61672)."""
    import librosa

    return librosa.A_weighting(np.maximum(np.asarray(freqs_hz, float), 1e-3))


def amplitude_envelope(y: np.ndarray, sr: int, hop_s: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Peak absolute amplitude per hop (linear) and the hop start times in seconds."""
    hop = max(1, int(round(hop_s * sr)))
    n = len(y) // hop
    if n == 0:
        return np.zeros(0), np.zeros(0)
    frames = np.abs(np.asarray(y[: n * hop], np.float32)).reshape(n, hop)
    return frames.max(axis=1), np.arange(n) * hop / sr


def mfcc(y: np.ndarray, sr: int, n_mfcc: int = 20) -> np.ndarray:
    """MFCCs (n_mfcc x frames), librosa defaults otherwise."""
    import librosa

    return librosa.feature.mfcc(y=np.asarray(y, np.float32), sr=sr, n_mfcc=n_mfcc)


def is_silent(y: np.ndarray, threshold_db: float = -60.0) -> bool:
    """True if the peak level of ``y`` is below ``threshold_db`` dB re full scale (or empty)."""
    if len(y) == 0:
        return True
    peak = float(np.max(np.abs(y)))
    return peak <= 10.0 ** (threshold_db / 20.0)


def spectral_flux(S: np.ndarray, floor_db: float = -80.0) -> np.ndarray:
    """Half-wave rectified spectral flux of a power spectrogram ``S`` (bins x frames): per frame,
    the mean over bins of the rise in dB since the previous frame (levels below ``floor_db`` re
    the maximum are raised to it). Frame 0 is 0. Pick onsets on it with :func:`pick_peaks`
    (this path avoids ``librosa.util.peak_pick``, which segfaults with some numba builds)."""
    db = 10.0 * np.log10(np.maximum(np.asarray(S, np.float64), 1e-30))
    db = np.maximum(db, db.max() + floor_db)
    rise = np.diff(db, axis=1, prepend=db[:, :1]).clip(min=0.0)
    return rise.mean(axis=0)
