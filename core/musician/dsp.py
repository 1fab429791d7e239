"""Shared signal processing, written once: plain functions over arrays, on librosa where it can.

Conventions: ``y`` is a float32 mono signal, ``sr`` its rate in Hz; frame times are in seconds
(frame centre); power spectrograms are ``|X|^2``; levels are dB (re 1.0 full scale unless stated).
"""

from __future__ import annotations

import numpy as np

# librosa is imported inside functions: importing it costs about a second.


def stft_power(y: np.ndarray, sr: int, n_fft: int = 2048, hop_length: int = 512,
               window: str = "hann") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Power spectrogram ``S = |STFT(y)|^2`` (paper 000, Eq. 8-9).

    Returns ``(S, times_s, freqs_hz)`` with ``S`` of shape (n_fft // 2 + 1, frames).
    """
    import librosa

    X = librosa.stft(np.asarray(y, np.float32), n_fft=n_fft, hop_length=hop_length, window=window,
                     center=True)
    S = (np.abs(X) ** 2).astype(np.float32)
    times = librosa.frames_to_time(np.arange(S.shape[1]), sr=sr, hop_length=hop_length)
    freqs = librosa.fft_frequencies(sr=sr, n_fft=n_fft)
    return S, times, freqs


def short_time_energy(S: np.ndarray, freqs_hz: np.ndarray, fmin_hz: float = 0.0,
                      fmax_hz: float | None = None) -> np.ndarray:
    """``E(t) = integral of S(t, f) df`` between ``fmin_hz`` and ``fmax_hz`` (paper 000, Eq. 10)."""
    fmax_hz = float(freqs_hz[-1]) if fmax_hz is None else fmax_hz
    band = (freqs_hz >= fmin_hz) & (freqs_hz <= fmax_hz)
    df = float(freqs_hz[1] - freqs_hz[0]) if len(freqs_hz) > 1 else 1.0
    return S[band].sum(axis=0) * df


def pick_peaks(envelope: np.ndarray, times_s: np.ndarray, min_separation_s: float,
               threshold: float, prominence: float | None = None) -> np.ndarray:
    """Times of local maxima of ``envelope`` above ``threshold`` (paper 000, Eq. 11).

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


def onset_times_from_flux(y: np.ndarray, sr: int, hop_length: int = 512, *, fmin_hz: float = 32.7,
                          n_bins: int = 84, bins_per_octave: int = 12, delta: float = 0.07,
                          wait_s: float = 0.03) -> np.ndarray:
    """Onset times in seconds from spectral flux of a constant-Q spectrogram."""
    import librosa

    C = cqt_db(y, sr, hop_length=hop_length, fmin_hz=fmin_hz, n_bins=n_bins,
               bins_per_octave=bins_per_octave)
    env = librosa.onset.onset_strength(S=C, sr=sr, hop_length=hop_length)
    return pick_onsets(env, sr, hop_length, delta=delta, wait_s=wait_s)


def pick_onsets(envelope: np.ndarray, sr: int, hop_length: int, delta: float = 0.07,
                wait_s: float = 0.03, mean_window_s: float = 0.1) -> np.ndarray:
    """Onset times in seconds from an onset-strength envelope (one value per hop).

    The envelope is scaled to [0, 1]; a peak counts if it exceeds the mean of the
    ``mean_window_s`` around it by ``delta`` and is at least ``wait_s`` after the previous one.
    (librosa's own ``peak_pick`` is avoided: it crashes the interpreter with some numba builds.)
    """
    from scipy.ndimage import uniform_filter1d
    from scipy.signal import find_peaks

    env = np.asarray(envelope, np.float64)
    if len(env) < 3 or not np.isfinite(env).all() or env.max() <= env.min():
        return np.zeros(0)
    env = (env - env.min()) / (env.max() - env.min())
    frame_s = hop_length / sr
    local_mean = uniform_filter1d(env, size=max(1, int(round(mean_window_s / frame_s))), mode="nearest")
    peaks, _ = find_peaks(env, distance=max(1, int(round(wait_s / frame_s))))
    peaks = peaks[env[peaks] >= local_mean[peaks] + delta]
    return peaks * frame_s


def cqt_db(y: np.ndarray, sr: int, hop_length: int = 512, fmin_hz: float = 32.7, n_bins: int = 84,
           bins_per_octave: int = 12) -> np.ndarray:
    """Constant-Q magnitude spectrogram in dB (re the maximum), shape (n_bins, frames)."""
    import librosa

    C = np.abs(librosa.cqt(np.asarray(y, np.float32), sr=sr, hop_length=hop_length, fmin=fmin_hz,
                           n_bins=n_bins, bins_per_octave=bins_per_octave))
    return librosa.amplitude_to_db(C, ref=np.max)


def log_mel_power(y: np.ndarray, sr: int, n_fft: int = 2048, hop_length: int = 512,
                  n_mels: int = 128) -> np.ndarray:
    """Log-power mel spectrogram in dB (re the maximum), shape (n_mels, frames)."""
    import librosa

    M = librosa.feature.melspectrogram(y=np.asarray(y, np.float32), sr=sr, n_fft=n_fft,
                                       hop_length=hop_length, n_mels=n_mels, power=2.0)
    return librosa.power_to_db(M, ref=np.max)


def mel_flux_onsets(y: np.ndarray, sr: int, hop_length: int = 512, n_mels: int = 128,
                    delta: float = 0.07, wait_s: float = 0.05) -> np.ndarray:
    """Onset times in seconds from spectral flux of the log-power mel spectrogram."""
    import librosa

    env = librosa.onset.onset_strength(y=np.asarray(y, np.float32), sr=sr, hop_length=hop_length,
                                       n_mels=n_mels)
    return pick_onsets(env, sr, hop_length, delta=delta, wait_s=wait_s)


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


def rms_db(y: np.ndarray, floor_db: float = -120.0) -> float:
    """Root-mean-square level of a signal in dB re full scale."""
    y = np.asarray(y, np.float64)
    if len(y) == 0:
        return floor_db
    return max(floor_db, 10.0 * float(np.log10(np.mean(y * y) + 1e-30)))


def a_weighting_db(freqs_hz: np.ndarray) -> np.ndarray:
    """A-weighting in dB at each frequency (IEC 61672)."""
    import librosa

    return librosa.A_weighting(np.maximum(np.asarray(freqs_hz, float), 1e-3))


def band_level_dba(y: np.ndarray, sr: int, f_low_hz: float, f_high_hz: float,
                   n_fft: int = 8192) -> float:
    """A-weighted level in dB (re full scale) of the energy between two frequencies."""
    y = np.asarray(y, np.float64)
    n = max(n_fft, len(y))
    spectrum = np.abs(np.fft.rfft(y * np.hanning(len(y)), n=n)) ** 2
    freqs = np.fft.rfftfreq(n, 1.0 / sr)
    band = (freqs >= f_low_hz) & (freqs <= f_high_hz)
    if not band.any():
        return -120.0
    weight = 10.0 ** (a_weighting_db(freqs[band]) / 10.0)
    power = float(np.sum(spectrum[band] * weight)) / (np.sum(np.hanning(len(y)) ** 2) * n / 2 + 1e-30)
    return 10.0 * np.log10(power + 1e-30)


def dtw_distance(X: np.ndarray, Y: np.ndarray, metric: str = "euclidean") -> float:
    """Dynamic-time-warping cost between two feature sequences (features x frames), normalised
    by the length of the warping path."""
    import librosa

    D, wp = librosa.sequence.dtw(X=np.asarray(X, float), Y=np.asarray(Y, float), metric=metric)
    return float(D[-1, -1] / max(1, len(wp)))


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
