"""Note F1 of musician.hearing on the real xylophone recordings of paper 002 (single strikes).

Each file of ``../shared/data/xylophone_psyonic`` (and its ``dev/``) is one human strike of key B,
fundamental near 1989 Hz (MIDI 95, B6, +12 cents); its name gives the strike time
(``amp043_05`` = 0.5 s, ``amp06_013`` = 0.13 s). The reference is that one note, at the first
sample above a tenth of the peak; ``double06`` (two strikes) is left out. ``dev/`` is the
development set: settings may be tuned on it, not on the others. Usage:
``python scripts/evaluate_hearing_xylophone.py [DATA_DIR]``
"""

from __future__ import annotations

import sys
from pathlib import Path

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "xylophone_psyonic"
KEY_B = 95


def strike_time_s(samples, sample_rate: int) -> float:
    """The reference onset: the first sample above a tenth of the peak (the names' rounded times,
    e.g. ``_05`` for 0.5 s, differ from it by up to 30 ms)."""
    import numpy as np

    magnitude = np.abs(samples)
    return float(np.nonzero(magnitude >= 0.1 * magnitude.max())[0][0] / sample_rate)


def main() -> None:
    from musician.audio_io import read_audio
    from musician.hearing import transcribe
    from musician.matching import transcription_f1 as note_f1
    from musician.types import NoteEvent, Score

    data = Path(sys.argv[1]) if len(sys.argv) > 1 else DATA
    f1s = []
    for path in sorted(data.glob("amp*.wav")) + sorted((data / "dev").glob("amp*.wav")):
        audio = read_audio(path)
        strike_s = strike_time_s(audio.samples, audio.sample_rate)
        heard = transcribe(audio)
        f1 = note_f1(Score((NoteEvent(strike_s, KEY_B, 64.0, 0.5),)), heard)
        f1s.append(f1)
        print(f"{path.parent.name}/{path.stem:10s} strike {strike_s:.2f} s  F1 {f1:.3f}  heard "
              + ", ".join(f"{n.pitch}@{n.onset_s:.3f}s" for n in heard))
    print(f"mean F1 {sum(f1s) / len(f1s):.3f} over {len(f1s)} recordings")


if __name__ == "__main__":
    main()
