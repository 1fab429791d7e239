"""Render the pentatonic melodies of ``tests/fixtures/cross_instrument/`` (run once, offline).

Melodies a guzheng (D-major pentatonic) can play once transposed, on other instruments: a piano
melody on F-major pentatonic (3 semitones down fits the guzheng), a koto melody on C-major
pentatonic (2 up), and a short piano melody of E4 and G4 only (2 up: the guzheng's F#4 and A4
strings, for a small test run; its pitches are fixed, G4 E4 G4 E4 ...). Notes are at least
0.6 s apart (a quarter note at 100 BPM): the robot's pluck takes about 0.5 s, and no note repeats
the one before it (a re-plucked ringing string hardly changes the level the core's transcriber
hears). Every dynamic from pp to ff occurs in each. Rendered like
``tests/fixtures/hearing`` (FluidSynth, FluidR3 soundfont, mono 22.05 kHz 16-bit FLAC), with
the functions of ``scripts/render_hearing_fixtures.py``.

Usage: ``python scripts/render_cross_instrument_fixtures.py [--out tests/fixtures/cross_instrument]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from render_hearing_fixtures import DYNAMICS, LEAD_IN_S, render, write_midi  # noqa: E402

PENTATONIC = (0, 2, 4, 7, 9)

# stem: (General-MIDI program, tonic pitch class, lowest, highest, tempo, notes, seed)
MELODIES = {
    "piano_f_pentatonic": (0, 5, 60, 81, 100, 16, 31),
    "koto_c_pentatonic": (107, 0, 60, 84, 100, 16, 32),
    "piano_e4_g4": (0, None, 64, 67, 100, 8, 33),
}


def melody(rng: np.random.Generator, tonic: int | None, low: int, high: int, tempo_bpm: float,
           count: int) -> list[tuple[float, float, int, int]]:
    """``(start_s, end_s, pitch, velocity)``: a random walk on the pentatonic scale of ``tonic``
    (``None``: E4 and G4 in turn), turned back at the range's ends (never a repeated note),
    quarter to half notes held 85 %, every dynamic once."""
    fixed = [67, 64] * (count // 2) if tonic is None else None
    scale = [p for p in range(low, high + 1) if tonic is not None and (p - tonic) % 12 in PENTATONIC]
    index = len(scale) // 2
    beat_s = 60.0 / tempo_bpm
    order = list(rng.permutation(list(DYNAMICS.values())))
    notes, t = [], LEAD_IN_S
    while len(notes) < count:
        value_s = float(rng.choice([1.0, 1.0, 1.5, 2.0])) * beat_s
        velocity = int(order.pop()) if order else int(rng.choice(list(DYNAMICS.values())))
        notes.append((t, t + 0.85 * value_s, fixed[len(notes)] if fixed else scale[index],
                      velocity))
        step = int(rng.choice([-2, -1, 1, 1, 2]))
        index += step if 0 <= index + step < len(scale) else -step  # turned back at the ends
        t += value_s
    return notes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("tests/fixtures/cross_instrument"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for stem, (program, tonic, low, high, tempo, count, seed) in MELODIES.items():
        notes = melody(np.random.default_rng(seed), tonic, low, high, tempo, count)
        write_midi(args.out / f"{stem}.mid", notes, program, tempo)
        peak = render(args.out / f"{stem}.mid", args.out / f"{stem}.flac", notes[-1][1])
        print(f"{stem}: {len(notes)} notes, {notes[-1][1]:.1f} s, peak {peak:.2f}")


if __name__ == "__main__":
    main()
