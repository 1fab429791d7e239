"""Hearing a strike (Sec. IV-C and Fig. 4): strike times, strike amplitudes, mel filterbanks.

* Strike times: onsets from the spectral flux of the log-power mel spectrogram (the method of
  librosa's ``onset_strength`` [17], [18]), peak-picked with a threshold ``onset_delta`` on the
  normalised envelope and at least ``onset_wait_s`` apart; an onset is a strike when the peak
  amplitude right after it exceeds ``strike_min_amplitude`` (0.1, as in Eq. 3).
* Strike amplitude ``d_s``: the peak absolute sample in the 80 ms after the onset.
* Shape: the evaluator's ``dtw_shape_distance`` compares log mel filterbank energies
  (``n_mels`` bands, dB re full scale, floored at -100 dB, divided by 100) by DTW; Eq. 7's
  shape reward compares the authors' 26 log filterbank energies (:func:`log_filterbank`).

Everything here is plain numpy (the mel filterbank comes from ``librosa.filters.mel``): it runs
every episode, so it avoids librosa's numba-compiled peak picking and DTW (and their caches).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from musician.errors import AudioInputError
from musician.interfaces import PerceptExtractor
from musician.types import Audio, NoteEvent, hz_to_midi

from musician_xylophone_psyonic.config import XylophoneConfig

N_FFT = 2048
HOP = 512
STRIKE_WINDOW_S = (-0.03, 0.08)
"""Window around an onset in which the strike's peak amplitude is taken."""


@lru_cache(maxsize=8)
def mel_filters(sr: int, n_fft: int, n_mels: int) -> np.ndarray:
    """Mel filterbank matrix (n_mels x n_fft/2+1), librosa's Slaney filters."""
    import librosa

    return librosa.filters.mel(sr=sr, n_fft=n_fft, n_mels=n_mels).astype(np.float64)


@lru_cache(maxsize=8)
def sparse_mel_filters(sr: int, n_fft: int, n_mels: int) -> Any:
    """:func:`mel_filters` as a ``scipy.sparse`` CSR matrix: each triangular filter is zero
    outside its band (about 1.5 % of the 128 x 1025 entries are not), so the product with a
    power spectrogram is ~4x cheaper than the dense one (the same sums of the same non-zero
    terms, in another order: equal to about 1e-15 relative, tested)."""
    from scipy import sparse

    return sparse.csr_matrix(mel_filters(sr, n_fft, n_mels))


def power_spectrogram(y: np.ndarray, n_fft: int = N_FFT, hop: int = HOP) -> np.ndarray:
    """|STFT|^2 with a Hann window, centred frames (reflect padding), shape (bins, frames)."""
    y = np.asarray(y, np.float64)
    pad = n_fft // 2
    y = np.pad(y, pad, mode="reflect") if len(y) > pad else np.pad(y, pad)
    n_frames = 1 + (len(y) - n_fft) // hop
    frames = np.lib.stride_tricks.as_strided(
        y, shape=(n_frames, n_fft), strides=(y.strides[0] * hop, y.strides[0]))
    spectrum = np.fft.rfft(frames * np.hanning(n_fft + 1)[:-1], axis=1)
    return (spectrum.real ** 2 + spectrum.imag ** 2).T


def log_mel(y: np.ndarray, sr: int, n_mels: int, floor_db: float = -100.0,
            power: np.ndarray | None = None) -> np.ndarray:
    """Log-power mel spectrogram in dB re full scale (floored), shape (n_mels, frames).
    ``power`` is ``power_spectrogram(y)`` if the caller has it already."""
    power = power_spectrogram(y) if power is None else power
    mel = sparse_mel_filters(sr, N_FFT, n_mels) @ power
    return np.maximum(10.0 * np.log10(mel + 1e-12), floor_db)


def onset_envelope(y: np.ndarray, sr: int, n_mels: int = 128,
                   power: np.ndarray | None = None) -> np.ndarray:
    """Spectral flux of the log-power mel spectrogram: mean positive dB rise per frame."""
    S = log_mel(y, sr, n_mels, floor_db=-80.0, power=power)
    flux = np.maximum(0.0, np.diff(S, axis=1)).mean(axis=0)
    return np.concatenate(([0.0], flux))


def onset_times(y: np.ndarray, sr: int, delta: float, wait_s: float,
                power: np.ndarray | None = None) -> np.ndarray:
    """Onset times (s): peaks of the normalised flux envelope above its local mean + ``delta``."""
    from scipy.signal import find_peaks

    env = onset_envelope(y, sr, power=power)
    if env.max() <= 1e-9:
        return np.zeros(0)
    env = (env - env.min()) / (env.max() - env.min())
    frame_s = HOP / sr
    avg = max(1, int(round(0.1 / frame_s)))
    local = np.convolve(env, np.ones(2 * avg + 1) / (2 * avg + 1), mode="same")
    peaks, _ = find_peaks(env, distance=max(1, int(round(wait_s / frame_s))))
    peaks = peaks[env[peaks] >= local[peaks] + delta]
    # librosa's frame time convention: frame n is centred at n * hop
    return peaks * frame_s


@dataclass(frozen=True)
class Strikes:
    """Strikes heard in a recording: times (s) and peak amplitudes."""

    times_s: np.ndarray
    amplitudes: np.ndarray

    def __len__(self) -> int:
        return len(self.times_s)


def match_strikes(heard: Strikes, reference: Strikes) -> list[tuple[float, float] | None]:
    """Per reference strike, in order: ``(|d_rec - d_ref| / d_ref, |t_rec - t_ref| in s)`` of the
    heard strike with the same index, or ``None`` if fewer strikes were heard (Eq. 5, 6)."""
    return [(abs(heard.amplitudes[i] - reference.amplitudes[i]) / reference.amplitudes[i],
             abs(heard.times_s[i] - reference.times_s[i])) if i < len(heard) else None
            for i in range(len(reference))]


def detect_strikes(y: np.ndarray, sr: int, config: XylophoneConfig,
                   power: np.ndarray | None = None) -> Strikes:
    """Strike times and amplitudes of ``y`` (Eq. 5, 6, 8)."""
    y = np.asarray(y, np.float64)
    times = onset_times(y, sr, config.onset_delta, config.onset_wait_s, power=power)
    keep_t, keep_a = [], []
    for t in times:
        a = max(0, int((t + STRIKE_WINDOW_S[0]) * sr))
        b = min(len(y), int((t + STRIKE_WINDOW_S[1]) * sr))
        if b <= a:
            continue
        window = np.abs(y[a:b])
        peak = float(window.max())
        if peak >= config.strike_min_amplitude:
            # refine to the sample: the first one above 30 % of the strike's peak
            first = int(np.argmax(window >= 0.3 * peak))
            keep_t.append((a + first) / sr)
            keep_a.append(peak)
    return Strikes(np.asarray(keep_t), np.asarray(keep_a))


def dtw_accumulated(X: np.ndarray, Y: np.ndarray) -> float:
    """Exact DTW of feature sequences X (d x n) and Y (d x m) with the Euclidean frame distance:
    the accumulated cost of the best warping path (steps right, down, diagonal), computed row
    by row (vectorised numpy; ~2 ms for 200 x 200 frames)."""
    X = np.asarray(X, float)
    Y = np.asarray(Y, float)
    cost = np.sqrt(np.maximum(0.0, (X * X).sum(0)[:, None] + (Y * Y).sum(0)[None, :]
                              - 2.0 * X.T @ Y))
    # row by row: D[i, j] = min(c[i, j] + min(D[i-1, j], D[i-1, j-1]), D[i, j-1] + c[i, j]);
    # the left recursion is a min-plus prefix scan, D[i] = S + cummin(diag_up - S), S = cumsum(c)
    # (every row's S at once, and the row's steps into reused buffers: the same operations on
    # the same numbers as one row at a time, so the same result to the bit, tested)
    prefixes = np.cumsum(cost, axis=1)
    row = prefixes[0].copy()
    shifted = np.empty_like(row)
    shifted[0] = np.inf
    scan = np.empty_like(row)
    for c, prefix in zip(cost[1:], prefixes[1:]):
        shifted[1:] = row[:-1]
        np.minimum(row, shifted, out=scan)
        np.add(c, scan, out=scan)  # diag_up
        np.subtract(scan, prefix, out=scan)
        np.minimum.accumulate(scan, out=row)
        np.add(prefix, row, out=row)
    return float(row[-1])


def dtw_cost(X: np.ndarray, Y: np.ndarray) -> float:
    """DTW between feature sequences X (d x n) and Y (d x m), Euclidean frame distance, divided
    by n + m (0 for identical sequences): the evaluator's ``dtw_shape_distance``."""
    X = np.asarray(X, float)
    Y = np.asarray(Y, float)
    return float(dtw_accumulated(X, Y) / (X.shape[1] + Y.shape[1]))


@lru_cache(maxsize=4)
def _authors_filterbank(sr: int, nfilt: int, nfft: int) -> np.ndarray:
    """``python_speech_features.get_filterbanks`` (nfilt x nfft/2+1), computed once."""
    from python_speech_features import get_filterbanks

    return np.asarray(get_filterbanks(nfilt, nfft, sr, 0, sr / 2), float)


def log_filterbank(y: np.ndarray, sr: int, nfilt: int = 26, nfft: int = 512,
                   winlen_s: float = 0.025, winstep_s: float = 0.01,
                   preemph: float = 0.97) -> np.ndarray:
    """The authors' shape features, ``python_speech_features.logfbank(y[:2 s], sr)``: 26 natural-
    log mel filterbank energies of 25 ms rectangular frames every 10 ms after pre-emphasis 0.97,
    each frame's first 512 samples through a 512-point FFT (their nfft truncates a 25 ms frame at
    44.1 kHz, as it did for them). Same steps as the library, with strided framing (the library
    takes ~30 ms for 2 s; this ~2 ms; equal to 1e-9, tested). Shape (nfilt, frames)."""
    from python_speech_features.sigproc import preemphasis

    y = preemphasis(np.asarray(y, np.float64)[:2 * sr], preemph)
    frame_len = int(round_half_up(winlen_s * sr))
    step = int(round_half_up(winstep_s * sr))
    n_frames = 1 if len(y) <= frame_len else 1 + int(np.ceil((len(y) - frame_len) / step))
    padded = np.concatenate((y, np.zeros(max(0, (n_frames - 1) * step + frame_len - len(y)))))
    frames = np.lib.stride_tricks.as_strided(
        padded, shape=(n_frames, min(frame_len, nfft)), strides=(padded.strides[0] * step,
                                                                  padded.strides[0]))
    power = np.abs(np.fft.rfft(frames, nfft)) ** 2 / nfft
    energies = power @ _authors_filterbank(sr, nfilt, nfft).T
    energies = np.where(energies == 0, np.finfo(float).eps, energies)
    return np.log(energies).T


def round_half_up(x: float) -> float:
    """Round halves away from zero, as ``python_speech_features`` rounds frame lengths."""
    import decimal

    return float(decimal.Decimal(x).quantize(decimal.Decimal("1"), rounding=decimal.ROUND_HALF_UP))


def shape_features(y: np.ndarray, sr: int, n_mels: int,
                   power: np.ndarray | None = None) -> np.ndarray:
    """Mel filterbank features for Eq. 7: log mel energies / 100, every second frame."""
    return log_mel(y, sr, n_mels, power=power)[:, ::2] / 100.0


class StrikePercepts(PerceptExtractor):
    """Note events of the strikes in a recording: onset, pitch of the bar, peak amplitude.

    ``NoteEvent.intensity`` is unused; ``velocity`` is the strike's peak amplitude scaled to
    1..127 (127 = full scale) and ``loudness_db`` the peak in dB re full scale.
    """

    def __init__(self, config: XylophoneConfig) -> None:
        self.config = config

    def extract(self, audio: Audio) -> list[NoteEvent]:
        """Strikes heard in ``audio``; AudioInputError for empty or silent audio."""
        y = np.asarray(audio.samples, np.float64)
        if len(y) < N_FFT:
            raise AudioInputError(f"audio of {len(y)} samples is too short to hear a strike",
                                  hint="give at least 0.05 s of audio")
        if np.max(np.abs(y)) < 1e-3:
            raise AudioInputError("the audio is silent (peak below -60 dBFS)",
                                  hint="record or choose a file with a strike in it")
        strikes = detect_strikes(y, audio.sample_rate, self.config)
        events = []
        for t, peak in zip(strikes.times_s, strikes.amplitudes):
            pitch = self.pitch_of(y, audio.sample_rate, t)
            events.append(NoteEvent(onset_s=float(t), pitch=pitch,
                                    velocity=float(np.clip(127 * peak, 1, 127)),
                                    loudness_db=float(20 * np.log10(max(peak, 1e-9)))))
        return events

    def pitch_of(self, y: np.ndarray, sr: int, onset_s: float) -> int | None:
        """The bar sounding after ``onset_s``: strongest spectral peak within the bars' range of
        fundamentals, named as MIDI in the xylophone's tuning (A4 = 443 Hz)."""
        a = int((onset_s + 0.03) * sr)
        seg = y[a:a + 8192]
        if len(seg) < 1024:
            return None
        n_fft = 1 << 15
        spectrum = np.abs(np.fft.rfft(seg * np.hanning(len(seg)), n=n_fft))
        freqs = np.fft.rfftfreq(n_fft, 1.0 / sr)
        tuning = 12 * np.log2(self.config.tuning_a4_hz / 440.0)
        lo = 440.0 * 2 ** ((min(self.config.bar_notes) - 0.6 - 69 + tuning) / 12)
        hi = 440.0 * 2 ** ((max(self.config.bar_notes) + 0.6 - 69 + tuning) / 12)
        band = (freqs >= lo) & (freqs <= hi)
        f = float(freqs[band][np.argmax(spectrum[band])])
        return int(round(hz_to_midi(f) - tuning))
