"""Reference audio made by the core, not by any plugin: decaying harmonic tones at known pitches
and onsets.

The conformance kit hears these to test a plugin's percept extractor on audio its own audio model
did not make (an extractor tuned to its own renders would pass a self-test and fail on a
recording). A tone is a plucked/struck sound: a short broadband transient (seeded noise, the
contact of a plectrum or a mallet), a 2 ms attack, then partials ``k = 1..n`` of the note's
equal-tempered fundamental with amplitudes ``1/k`` that decay exponentially, the higher the faster
(time constant ``decay_s / k``).
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from musician.types import Audio, NoteEvent, midi_to_hz

ATTACK_S = 0.002
"""Linear attack of every tone, in seconds."""


def harmonic_tones(notes: Iterable[NoteEvent], sample_rate: int = 44100,
                   duration_s: float | None = None, partials: int = 6, decay_s: float = 0.6,
                   peak: float = 0.5, transient_s: float = 0.005, transient_level: float = 0.3,
                   seed: int = 0) -> Audio:
    """Float32 mono audio of ``notes`` as decaying harmonic tones.

    Parameters
    ----------
    notes:
        The notes; a note's ``pitch`` (MIDI) sets the fundamental, its ``velocity`` (1-127) the
        amplitude, its ``onset_s`` the start in seconds. A note without a pitch sounds as its
        transient and a decaying 1 kHz partial (an unpitched strike).
    sample_rate:
        Hz.
    duration_s:
        Length in seconds; default: the last onset plus ``4 * decay_s``.
    partials:
        Harmonics per tone, below the Nyquist frequency.
    decay_s:
        Time constant (s) of the fundamental's exponential decay.
    peak:
        Peak amplitude of the whole signal (full scale), at most 1.
    transient_s, transient_level:
        Length (s) of the noise burst at each onset, and its amplitude relative to the tone's
        (it decays linearly to 0).
    seed:
        Seeds the noise of the transients.
    """
    rng = np.random.default_rng(seed)
    notes = sorted(notes, key=lambda n: n.onset_s)
    end = max((n.onset_s for n in notes), default=0.0) + 4.0 * decay_s
    n_samples = int(round((duration_s if duration_s is not None else end) * sample_rate))
    y = np.zeros(n_samples, np.float64)
    for note in notes:
        start = int(round(note.onset_s * sample_rate))
        if start >= n_samples:
            continue
        t = np.arange(n_samples - start) / sample_rate
        f0 = midi_to_hz(note.pitch) if note.pitch is not None else 1000.0
        tone = np.zeros_like(t)
        for k in range(1, partials + 1 if note.pitch is not None else 2):
            if k * f0 >= sample_rate / 2:
                break
            tone += np.sin(2 * np.pi * k * f0 * t) * np.exp(-t * k / decay_s) / k
        tone *= np.minimum(1.0, t / ATTACK_S)
        n_burst = min(len(t), int(round(transient_s * sample_rate)))
        tone[:n_burst] += (transient_level * rng.uniform(-1.0, 1.0, n_burst)
                           * np.linspace(1.0, 0.0, n_burst))
        y[start:] += tone * (np.clip(note.velocity, 1, 127) / 127.0)
    top = float(np.max(np.abs(y))) if len(y) else 0.0
    if top > 0:
        y *= min(peak, 1.0) / top
    return Audio(y.astype(np.float32), int(sample_rate))
