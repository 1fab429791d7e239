"""Hearing: onsets from peaks of the spectral flux, sharpened on the waveform, and loudness
in dB."""

from __future__ import annotations

import numpy as np

from musician import Audio, AudioInputError, NoteEvent, PerceptExtractor, dsp


FLUX_THRESHOLD_DB = 3.0
"""A hit raises the spectrum by at least this much on average over the bins."""


class DrumOnsets(PerceptExtractor):
    """Every hit is a note of the pad's pitch with an onset (s) and a loudness (dB re full
    scale: the RMS level of ``config.loudness_window_s`` seconds after the onset, less the ringing
    of earlier hits)."""

    def __init__(self, config) -> None:
        self.config = config

    def extract(self, audio: Audio) -> list[NoteEvent]:
        y, sr = audio.samples, audio.sample_rate
        if dsp.is_silent(y):
            raise AudioInputError(f"no drum hits can be heard in {audio!r}: it is silent or empty",
                                  hint="give a recording of the drum pad")
        S, frame_times, freqs = dsp.stft_power(y, sr, n_fft=1024, hop_length=256)
        flux_db = dsp.spectral_flux(S)
        peaks = dsp.pick_peaks(flux_db, frame_times, min_separation_s=0.1,
                               threshold=FLUX_THRESHOLD_DB)
        # The flux frame is 23 ms long; the click of the contact (the high-passed waveform)
        # gives the onset to the millisecond.
        clicks, times = dsp.amplitude_envelope(np.diff(y, prepend=y[:1]), sr, hop_s=0.001)
        notes = []
        for peak_s in peaks:
            near = np.flatnonzero(np.abs(times - peak_s) <= 0.015)
            if len(near) == 0:
                continue
            local = clicks[near]
            onset_s = float(times[near[np.argmax(local >= 0.5 * local.max())]])
            notes.append(NoteEvent(onset_s, self.config.pad_note,
                                   loudness_db=self._loudness_db(audio, onset_s)))
        return notes

    def _loudness_db(self, audio: Audio, onset_s: float) -> float:
        """RMS level after the onset, less the power of the ringing before it (an earlier hit's
        tail), in dB re full scale."""
        after = audio.segment(onset_s, onset_s + self.config.loudness_window_s).samples
        before = audio.segment(onset_s - 0.02, onset_s).samples
        power = np.mean(np.square(after, dtype=np.float64))
        if len(before):
            power -= np.mean(np.square(before, dtype=np.float64))
        return 10.0 * float(np.log10(max(power, 1e-12)))
