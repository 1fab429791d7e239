"""Write musician_drum_pad/data/target.wav, the default target: a two-bar pattern rendered by
the pad's own audio model (no physics). Run once: ``python make_target.py``."""

from pathlib import Path

import numpy as np
import soundfile

from musician import NoteEvent, Score
from musician_drum_pad.config import DrumPadConfig
from musician_drum_pad.instrument import DrumPad

PATTERN = ((0.5, 100), (0.75, 40), (1.0, 70), (1.25, 40),
           (1.5, 105), (1.875, 55), (2.125, 85), (2.5, 30))
"""(onset s, MIDI velocity) of each hit; velocities 30-105 are pad velocities the finger reaches."""

if __name__ == "__main__":
    pad = DrumPad(DrumPadConfig())
    score = Score(tuple(NoteEvent(t, pad.notes[0], v) for t, v in PATTERN))
    audio = pad.render(score, np.random.default_rng(0), tail_s=1.0)
    path = Path(__file__).parent / "musician_drum_pad" / "data" / "target.wav"
    soundfile.write(path, audio.samples, audio.sample_rate, subtype="PCM_16")
    print(f"wrote {path} ({audio.duration_s:.2f} s, peak {audio.peak():.2f})")
