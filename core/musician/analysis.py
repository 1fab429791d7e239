"""Hearing helpers built on :mod:`musician.dsp`: onsets, and pitch and loudness at an onset.

Conventions as in :mod:`musician.dsp`: ``y`` float mono samples, ``sr`` in Hz, times in seconds,
levels in dB re full scale (a full-scale sine has an RMS level of -3 dB).

- :func:`detect_onsets`: peaks of the spectral flux (``dsp.stft_power``, ``dsp.spectral_flux``,
  ``dsp.pick_peaks``), optionally sharpened to the millisecond on the waveform's attack
  (:func:`sharpen_onset`), with an end-of-audio guard: an onset closer to the end than
  ``end_guard_s`` is dropped (there is not enough sound after it to measure anything, and the
  padding of the last STFT frames makes spurious flux).
- :func:`f0_at`: fundamental frequency (YIN, ``dsp.estimate_pitch_hz``) just after an onset.
- :func:`spectral_rise_at`: where and how much the spectrum rose at an onset, and how loud the
  risen power is (for a struck note that starts while others still ring, where YIN and broadband
  levels hear the mixture).
- :func:`level_db_at`: RMS level after an onset, optionally less the ringing before it.
- :func:`loudness_dba_at`: A-weighted level after an onset (``dsp.a_weighting_db`` over a
  ``scipy.signal.periodogram``), dBA re full scale.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from musician import dsp
from musician.types import Audio


def sharpen_onset(y: np.ndarray, sr: int, approx_s: float, search_s: float = 0.015,
                  hop_s: float = 0.001, fraction: float = 0.5, min_rise: float = 2.0) -> float | None:
    """The attack near ``approx_s``: the first ``hop_s`` hop within ``search_s`` of it whose peak
    of the first difference of ``y`` (the click of a contact) rises ``fraction`` of the way from
    the local minimum (earlier notes' ringing) to the local maximum. When the maximum is not
    ``min_rise`` times the minimum (no clear attack above loud ringing), ``approx_s`` itself.
    Seconds, or ``None`` when no hop lies within ``search_s``."""
    y = np.asarray(y, np.float32)
    clicks, times = dsp.amplitude_envelope(np.diff(y, prepend=y[:1]), sr, hop_s=hop_s)
    near = np.flatnonzero(np.abs(times - approx_s) <= search_s)
    if len(near) == 0:
        return None
    local = clicks[near]
    floor = local.min()  # the ringing of earlier notes, which the attack rises above
    if local.max() < min_rise * floor:
        return float(approx_s)  # no clear attack above the ringing: keep the approximate time
    return float(times[near[np.argmax(local - floor >= fraction * (local.max() - floor))]])


def detect_onsets(y: np.ndarray, sr: int, threshold_db: float = 3.0, min_separation_s: float = 0.1,
                  n_fft: int = 1024, hop_length: int = 256, sharpen: bool = True,
                  end_guard_s: float = 0.02) -> np.ndarray:
    """Onset times in seconds, ascending.

    Parameters
    ----------
    threshold_db:
        A note raises the spectrum by at least this much, in dB averaged over the bins.
    min_separation_s:
        Two onsets are at least this far apart.
    n_fft, hop_length:
        STFT frame and hop in samples (1024/256 at 44.1 kHz: 23 ms frames, 5.8 ms hops).
    sharpen:
        Refine each onset on the waveform's attack (:func:`sharpen_onset`); onsets with no
        attack within 15 ms are dropped.
    end_guard_s:
        Onsets later than ``duration - end_guard_s`` are dropped.
    """
    y = np.asarray(y, np.float32)
    if len(y) < 2:
        return np.zeros(0)
    S, frame_times, _ = dsp.stft_power(y, sr, n_fft=n_fft, hop_length=hop_length)
    flux_db = dsp.spectral_flux(S)
    peaks = dsp.pick_peaks(flux_db, frame_times, min_separation_s=min_separation_s,
                           threshold=threshold_db)
    onsets = []
    for peak_s in peaks:
        onset = sharpen_onset(y, sr, float(peak_s)) if sharpen else float(peak_s)
        if onset is not None:
            onsets.append(onset)
    end_s = len(y) / sr - end_guard_s
    return np.array([t for t in onsets if t <= end_s])


def level_db_at(audio: Audio, onset_s: float, window_s: float = 0.05,
                less_before_s: float = 0.0) -> float:
    """RMS level (dB re full scale) of the ``window_s`` seconds after ``onset_s``.

    With ``less_before_s`` > 0 the mean power of that much audio before the onset (an earlier
    note's ringing) is subtracted first. Silence gives -120 dB.
    """
    after = audio.segment(onset_s, onset_s + window_s).samples
    power = float(np.mean(np.square(after, dtype=np.float64))) if len(after) else 0.0
    if less_before_s > 0:
        before = audio.segment(onset_s - less_before_s, onset_s).samples
        if len(before):
            power -= float(np.mean(np.square(before, dtype=np.float64)))
    return 10.0 * float(np.log10(max(power, 1e-12)))


def _a_weighted_power(samples: np.ndarray, sample_rate: int) -> float:
    """Mean-square power of ``samples`` weighted by IEC 61672 A-weighting (linear)."""
    from scipy.signal import periodogram

    if len(samples) < 2:
        return 0.0
    freqs, power = periodogram(np.asarray(samples, np.float64), fs=sample_rate, window="boxcar",
                               detrend=False, scaling="spectrum")
    return float(np.sum(power * 10.0 ** (dsp.a_weighting_db(freqs) / 10.0)))


def loudness_dba_at(audio: Audio, onset_s: float, window_s: float = 0.05,
                    less_before_s: float = 0.0) -> float:
    """A-weighted level (dBA re full scale) of the ``window_s`` seconds after ``onset_s``:
    the periodogram's power weighted by IEC 61672 A-weighting. A full-scale 1 kHz sine gives
    -3 dBA; silence gives -120 dBA. With ``less_before_s`` > 0 the A-weighted power of that much
    audio before the onset (earlier notes still ringing) is subtracted first."""
    sr = audio.sample_rate
    power = _a_weighted_power(audio.segment(onset_s, onset_s + window_s).samples, sr)
    if less_before_s > 0:
        power -= _a_weighted_power(audio.segment(onset_s - less_before_s, onset_s).samples, sr)
    return 10.0 * float(np.log10(max(power, 1e-12)))


def f0_at(audio: Audio, onset_s: float, fmin_hz: float, fmax_hz: float, window_s: float = 0.1,
          skip_s: float = 0.01) -> float:
    """Fundamental frequency in Hz of the note starting at ``onset_s`` (median YIN over
    ``window_s`` seconds, starting ``skip_s`` after the onset to pass the attack's noise).
    ``nan`` when there is not enough audio for one YIN frame of ``fmin_hz``."""
    seg = audio.segment(onset_s + skip_s, onset_s + skip_s + window_s).samples
    frame = 1 << int(np.floor(np.log2(max(len(seg), 2))))
    if frame < 2 * audio.sample_rate / fmin_hz:
        return float("nan")
    return dsp.estimate_pitch_hz(seg, audio.sample_rate, fmin_hz, fmax_hz, frame_length=frame)


@dataclass(frozen=True)
class SpectralRise:
    """What grew in the spectrum at an onset (see :func:`spectral_rise_at`)."""

    peak_hz: float
    """Frequency of the largest rise in power, Hz (``nan`` if nothing rose)."""
    peak_rise_db: float
    """How much the power at ``peak_hz`` rose, dB (after over before)."""
    new_dba: float
    """A-weighted level of the power that rose (the sum of the rises of all bins), dBA re full
    scale: the loudness of a new note even while louder ones ring on (-120 if none)."""
    freqs_hz: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    """Frequencies of the spectra, Hz."""
    rise: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    """Power after less power before at each frequency (linear, full scale)."""

    def rise_at(self, frequencies_hz) -> np.ndarray:
        """The rise (clipped at 0) at each of ``frequencies_hz``, interpolated between bins."""
        if len(self.freqs_hz) == 0:
            return np.zeros(len(np.atleast_1d(frequencies_hz)))
        return np.interp(frequencies_hz, self.freqs_hz, np.clip(self.rise, 0.0, None))


def spectral_rise_at(audio: Audio, onset_s: float, fmin_hz: float, fmax_hz: float,
                     window_s: float = 0.05) -> SpectralRise:
    """Compare the Hann-windowed power spectra (``scipy.signal.periodogram``) of the ``window_s``
    after ``onset_s`` and the ``window_s`` before it: where power rose most between ``fmin_hz``
    and ``fmax_hz`` (refined by parabolic interpolation), by how much, and how loud the risen
    power is. For a struck note that starts while others still ring, where YIN and broadband
    levels hear the mixture."""
    from scipy.signal import periodogram

    nothing = SpectralRise(float("nan"), 0.0, -120.0)
    sr = audio.sample_rate
    n = int(round(window_s * sr))
    after = audio.segment(onset_s, onset_s + window_s).samples
    if n < 16 or len(after) < n:
        return nothing
    before = np.zeros(n, np.float32)
    tail = audio.segment(max(0.0, onset_s - window_s), onset_s).samples[-n:]
    if len(tail):
        before[n - len(tail):] = tail
    nfft = 1 << int(np.ceil(np.log2(4 * n)))
    freqs, p_after = periodogram(after[:n], fs=sr, window="hann", nfft=nfft, detrend=False,
                                 scaling="spectrum")
    _, p_before = periodogram(before, fs=sr, window="hann", nfft=nfft, detrend=False,
                              scaling="spectrum")
    rise = p_after - p_before
    band = np.flatnonzero((freqs >= fmin_hz) & (freqs <= fmax_hz))
    if len(band) < 3 or rise[band].max() <= 0:
        return nothing
    # Each line of the "spectrum" scaling sums, over the padded bins, to its power times the
    # Hann window's noise bandwidth (1.5 bins of n samples, nfft / n padded bins each).
    weighted = np.clip(rise, 0.0, None) * 10.0 ** (dsp.a_weighting_db(freqs) / 10.0)
    new_dba = 10.0 * float(np.log10(max(float(np.sum(weighted)) / (1.5 * nfft / n), 1e-12)))
    k = int(band[np.argmax(rise[band])])
    peak_hz = float(freqs[k])
    if 0 < k < len(rise) - 1:
        a, b, c = rise[k - 1], rise[k], rise[k + 1]
        denominator = a - 2 * b + c
        if denominator < 0:
            peak_hz += float(np.clip(0.5 * (a - c) / denominator, -0.5, 0.5)) * float(freqs[1] - freqs[0])
    peak_rise_db = 10.0 * float(np.log10(p_after[k] / max(p_before[k], 1e-30)))
    return SpectralRise(peak_hz, peak_rise_db, new_dba, freqs, rise)
