"""The keyboard's audio model: inharmonic, velocity-dependent, damped piano-like tones at 44.1 kHz.

A note of MIDI pitch p struck at MIDI velocity v sums partials n = 1..N at

    f_n = n f0 sqrt(1 + B n^2)                    (stiff-string inharmonicity)

with amplitude ``loud(v) * sin(pi n x_h) / n * exp(-(n - 1) / n_c(v))``: the hammer position
``x_h = 1/7`` shapes the spectrum, ``loud(v) = (v / 127)^2`` is the General-MIDI loudness curve
(40 log10(v / 127) dB) and the brightness ``n_c(v) = 1.5 + 8 v / 127`` grows with velocity. Partial
n decays with time constant ``decay_s / n^decay_exponent`` (higher partials die faster); once the
key is released the damper adds a fast decay (``release_decay_s``). A short noise burst, louder for
harder strikes, models the hammer thump, and optional white room noise is added.
Everything is vectorised with numpy over partials and samples.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from musician.types import midi_to_hz

from musician_piano_hand.config import PianoHandConfig

HAMMER_POSITION = 1.0 / 7.0
"""Strike point as a fraction of the speaking length of the string."""

ATTACK_S = 0.002


def synthesize(notes: Sequence[tuple[float, int, float, float | None]], duration_s: float,
               config: PianoHandConfig, rng: np.random.Generator) -> np.ndarray:
    """Mono float32 audio of ``notes`` = [(onset_s, midi_pitch, midi_velocity, release_s)]."""
    sr = int(config.sample_rate)
    n_total = int(round(duration_s * sr))
    out = np.zeros(n_total, np.float64)
    n = np.arange(1, config.n_partials + 1, dtype=np.float64)[:, None]
    max_len_s = 5.0 * config.decay_s
    for onset_s, pitch, velocity, release_s in sorted(notes, key=lambda x: x[0]):
        start = int(round(onset_s * sr))
        if start >= n_total or start < 0:
            continue
        end_s = max_len_s if release_s is None else min(max_len_s, release_s - onset_s
                                                        + 6 * config.release_decay_s)
        length = min(n_total - start, max(1, int(round(end_s * sr))))
        out[start:start + length] += _tone(pitch, velocity, None if release_s is None
                                           else release_s - onset_s, length, sr, config, n, rng)
    if np.isfinite(config.room_noise_db):
        out += rng.standard_normal(n_total) * 10.0 ** (config.room_noise_db / 20.0)
    return out.astype(np.float32)


def _tone(pitch: int, velocity: float, release_after_s: float | None, length: int, sr: int,
          config: PianoHandConfig, n: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(length, dtype=np.float64)[None, :] / sr
    f0 = midi_to_hz(pitch)
    freqs = n * f0 * np.sqrt(1.0 + config.inharmonicity * n * n)
    v = float(np.clip(velocity, 1.0, 127.0)) / 127.0
    brightness = 1.5 + 8.0 * v
    amps = np.abs(np.sin(np.pi * n * HAMMER_POSITION)) / n * np.exp(-(n - 1.0) / brightness)
    amps[freqs[:, 0] > 0.45 * sr] = 0.0
    taus = config.decay_s / n ** config.decay_exponent
    envelope = np.exp(-t / taus)
    if release_after_s is not None:
        after = np.maximum(0.0, t - max(0.0, release_after_s))
        envelope = envelope * np.exp(-after / config.release_decay_s)
    phases = rng.uniform(0, 2 * np.pi, size=(len(n), 1))
    partials = (amps * envelope * np.sin(2 * np.pi * freqs * t + phases)).sum(axis=0)
    attack = np.minimum(1.0, t[0] / ATTACK_S)
    tone = partials * attack
    thump_len = min(length, int(0.006 * sr))
    thump = rng.standard_normal(thump_len) * np.exp(-np.arange(thump_len) / (0.0015 * sr))
    tone[:thump_len] += 0.15 * v * thump
    return config.output_gain * v * v * tone
