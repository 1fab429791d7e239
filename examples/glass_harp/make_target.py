"""Write the default target: data/target.mid (a melody on the three glasses) and data/target.wav
(the glasses' own audio model playing it). Run once by the author: ``python make_target.py``."""

from pathlib import Path

import numpy as np

from musician import NoteEvent, Score
from musician.audio_io import write_audio, write_score
from musician_glass_harp.config import GlassHarpConfig
from musician_glass_harp.glasses import GlassRow

DATA = Path(__file__).parent / "musician_glass_harp" / "data"
MELODY = ((72, 90), (76, 60), (79, 110), (76, 40), (72, 75), (79, 50), (76, 100), (72, 120))
"""(MIDI note, velocity), one every 0.45 s from 0.3 s."""


def main() -> None:
    score = Score(tuple(NoteEvent(0.3 + 0.45 * i, p, float(v), 0.4) for i, (p, v) in enumerate(MELODY)))
    write_score(DATA / "target.mid", score)
    write_audio(DATA / "target.wav", GlassRow(GlassHarpConfig()).render(score, np.random.default_rng(0)))


if __name__ == "__main__":
    main()
