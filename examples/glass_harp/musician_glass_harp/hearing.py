"""Hearing: onsets, and the pitch and loudness of the sound each one adds, with
:mod:`musician.analysis`.

Glasses ring for seconds, so a note usually starts while others still sound: YIN (which hears the
mixture) and broadband levels are misled. The ears therefore compare the spectrum after each
onset with the one before it (``analysis.spectral_rise_at``): a strike is an onset whose risen
power is not far below the level of everything sounding; its loudness is the A-weighted level of
the risen power; its pitch the MIDI note whose partials (a wine glass's, see ``glasses.py``) rose
most.
"""

from __future__ import annotations

import numpy as np

from musician import Audio, AudioInputError, NoteEvent, PerceptExtractor, analysis, dsp
from musician.types import midi_to_hz

from musician_glass_harp.glasses import PARTIAL_RATIOS, PARTIAL_WEIGHTS

FLUX_THRESHOLD_DB = 3.0
"""A strike raises the spectrum by at least this much on average over the bins, dB."""
MAX_BELOW_DB = 25.0
"""An onset is a strike only if its risen power is at most this far below the level of all that
sounds after it (the beating of ringing glasses makes onsets 33-43 dB below), dB."""
CANDIDATES = tuple(range(48, 87))
"""MIDI notes the ears can name (C3-D6, 131-1175 Hz)."""


class GlassEars(PerceptExtractor):
    """Every strike is a note with an onset (s), a pitch (MIDI) and a loudness (dBA re full
    scale of the power it added, over ``config.loudness_window_s``)."""

    def __init__(self, config) -> None:
        self.config = config
        ratios, weights = np.asarray(PARTIAL_RATIOS[:3]), np.asarray(PARTIAL_WEIGHTS[:3])
        self._partials_hz = np.array([midi_to_hz(n) * ratios for n in CANDIDATES])
        self._weights = weights

    def extract(self, audio: Audio) -> list[NoteEvent]:
        if dsp.is_silent(audio.samples):
            raise AudioInputError(f"no glasses can be heard in {audio!r}: it is silent or empty",
                                  hint="give a recording of the glass harp")
        window = self.config.loudness_window_s
        notes = []
        for peak_s in analysis.detect_onsets(audio.samples, audio.sample_rate, sharpen=False,
                                             threshold_db=FLUX_THRESHOLD_DB, min_separation_s=0.1):
            onset = float(peak_s)  # a flux peak, within a hop (5.8 ms) of the strike
            rise = analysis.spectral_rise_at(audio, onset, 100.0, 6000.0, window_s=window)
            if rise.new_dba < analysis.loudness_dba_at(audio, onset, window) - MAX_BELOW_DB:
                continue  # nothing new: the beating of ringing glasses
            scores = rise.rise_at(self._partials_hz.ravel()).reshape(self._partials_hz.shape)
            pitch = CANDIDATES[int(np.argmax(scores @ self._weights))]
            notes.append(NoteEvent(onset, pitch, loudness_db=rise.new_dba))
        return notes
