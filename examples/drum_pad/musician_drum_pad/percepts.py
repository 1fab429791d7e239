"""Hearing: onsets from peaks of the spectral flux, sharpened on the waveform, and loudness
in dB (the core's :mod:`musician.analysis`)."""

from __future__ import annotations

from musician import Audio, AudioInputError, NoteEvent, PerceptExtractor, analysis, dsp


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
        onsets = analysis.detect_onsets(y, sr, threshold_db=FLUX_THRESHOLD_DB,
                                        min_separation_s=0.1, n_fft=1024, hop_length=256)
        return [NoteEvent(float(t), self.config.pad_note,
                          loudness_db=analysis.level_db_at(audio, float(t),
                                                           self.config.loudness_window_s,
                                                           less_before_s=0.02))
                for t in onsets]
