"""Render the multi-instrument melody fixtures of ``tests/fixtures/hearing/`` (run once, offline).

Seeded random monophonic melodies (tempos 60-160 BPM, dynamics pp to ff) are written as MIDI with
pretty_midi and rendered by the FluidSynth command line with the FluidR3 General-MIDI soundfont
(Debian: ``apt-get install -y fluidsynth fluid-soundfont-gm``). The renders are mixed to mono,
resampled to 22.05 kHz and written as 16-bit FLAC beside their MIDI ground truth, so the tests
need neither FluidSynth nor the soundfont.

Usage: ``python scripts/render_hearing_fixtures.py [--out tests/fixtures/hearing] [--seed 13]``

A fresh test split (session 11: the split of ``--seed 13`` had been scored deliberately three
times, so it tested nothing unseen): ``python scripts/render_hearing_fixtures.py --test-seed 301``
renders, from that seed, one melody per instrument at each test tempo (110 and 160 BPM) as
``<instrument>_<tempo>bpm_t<seed>`` into the fixtures' folder, and retires the test split its
``index.json`` listed before: those entries stay in the index with split ``retired``, their files
are removed. The development split, its files and the chords are left as they are. The folder as
committed is ``--seed 13`` followed by ``--test-seed 301``.

More development melodies, never committed (the hearing's settings are tuned on them and on the
fixtures' development split, never on the test split): ``python scripts/render_hearing_fixtures.py
--dev-seeds 101,102,103,104 --out /tmp/hearing_dev`` renders, from each seed, one melody per
instrument per tempo exactly as the fixtures are, as ``<instrument>_<tempo>bpm_x<seed>`` (split
``xdev`` in that folder's ``index.json``). Seeds the fixtures use (``--seed`` to ``--seed`` + 2,
and every seed of a test or retired split in the fixtures' index) are refused: they would render
test melodies again.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path
from typing import Sequence

import numpy as np

SOUNDFONT = Path("/usr/share/sounds/sf2/FluidR3_GM.sf2")
SAMPLE_RATE_HZ = 22050

# name: (General-MIDI program, lowest pitch, highest pitch)
INSTRUMENTS: dict[str, tuple[int, int, int]] = {
    "piano": (0, 48, 84),
    "marimba": (12, 48, 84),
    "xylophone": (13, 65, 96),
    "violin": (40, 55, 88),
    "flute": (73, 60, 93),
    "koto": (107, 55, 84),
}
TEMPOS_BPM = (60, 110, 160)
"""One melody per tempo per instrument; the first (60 BPM) is the development melody."""
DYNAMICS = {"pp": 20, "p": 38, "mp": 56, "mf": 74, "f": 96, "ff": 120}
"""MIDI velocity of each dynamic marking."""
MAJOR = np.array([0, 2, 4, 5, 7, 9, 11])
NOTES_PER_MELODY = 12
LEAD_IN_S = 0.5


def random_melody(rng: np.random.Generator, low: int, high: int, tempo_bpm: float
                  ) -> list[tuple[float, float, int, int]]:
    """Notes ``(start_s, end_s, pitch, velocity)``: a random walk on a random major scale, note
    values of an eighth to a half note, held 85 % of their value; every dynamic occurs."""
    tonic = int(rng.integers(0, 12))
    scale = [p for p in range(low, high + 1) if (p - tonic) % 12 in MAJOR]
    index = int(rng.integers(len(scale) // 4, 3 * len(scale) // 4))
    beat_s = 60.0 / tempo_bpm
    values = np.array([0.5, 0.5, 1.0, 1.5]) if tempo_bpm < 100 else np.array([0.5, 1.0, 1.0, 2.0])
    dynamics = list(DYNAMICS.values())
    order = list(rng.permutation(dynamics))  # every dynamic at least once
    notes, t = [], LEAD_IN_S
    while len(notes) < NOTES_PER_MELODY:
        value_s = float(rng.choice(values)) * beat_s
        velocity = int(order.pop()) if order else int(rng.choice(dynamics))
        velocity = int(np.clip(velocity + rng.integers(-4, 5), 1, 127))
        notes.append((t, t + 0.85 * value_s, scale[index], velocity))
        step = int(rng.choice([-3, -2, -1, -1, 1, 1, 2, 3, 4]))
        index = int(np.clip(index + step, 0, len(scale) - 1))
        t += value_s
    return notes


def random_chords(rng: np.random.Generator, tempo_bpm: float, count: int = 8
                  ) -> list[tuple[float, float, int, int]]:
    """Notes of ``count`` C-major triads (root position or first inversion, C3 to C6), one per
    beat, held 85 %, each at one random dynamic: the transcriber must hear their top voices."""
    beat_s = 60.0 / tempo_bpm
    notes = []
    for k in range(count):
        root = int(rng.choice([48, 50, 52, 53, 55, 57, 59, 60, 62, 64, 65, 67]))
        triad = [p for p in range(root, root + 12) if p % 12 in MAJOR][::2][:3]
        if rng.random() < 0.5:
            triad = triad[1:] + [triad[0] + 12]
        velocity = int(rng.choice(list(DYNAMICS.values())))
        t = LEAD_IN_S + k * beat_s
        notes += [(t, t + 0.85 * beat_s, p, velocity) for p in triad]
    return notes


def write_midi(path: Path, notes: list[tuple[float, float, int, int]], program: int,
               tempo_bpm: float) -> None:
    import pretty_midi

    midi = pretty_midi.PrettyMIDI(initial_tempo=tempo_bpm)
    inst = pretty_midi.Instrument(program=program)
    inst.notes = [pretty_midi.Note(v, p, s, e) for s, e, p, v in notes]
    midi.instruments.append(inst)
    midi.write(str(path))


def render(midi_path: Path, flac_path: Path, end_s: float) -> float:
    """Render with FluidSynth (reverb on, chorus off), write mono 16-bit FLAC; the peak level."""
    import librosa
    import soundfile as sf

    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "render.wav"
        subprocess.run(["fluidsynth", "-ni", "-q", "-C", "0", "-R", "1", "-g", "1.0",
                        "-r", "44100", "-F", str(wav), str(SOUNDFONT), str(midi_path)],
                       check=True, capture_output=True)
        y, sr = sf.read(str(wav), dtype="float32", always_2d=True)
    y = librosa.resample(y.mean(axis=1), orig_sr=sr, target_sr=SAMPLE_RATE_HZ)
    y = y[: int((end_s + 0.8) * SAMPLE_RATE_HZ)]  # FluidSynth renders a long reverb tail
    peak = float(np.max(np.abs(y)))
    if peak > 0.99:
        raise SystemExit(f"{flac_path.name}: render clips (peak {peak:.2f}); lower the gain")
    sf.write(str(flac_path), y, SAMPLE_RATE_HZ, format="FLAC", subtype="PCM_16")
    return peak


FIXTURES = Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "hearing"
FIXTURE_SEED = 13
"""The committed development fixtures' seed: they come from it and the next two."""
TEST_TEMPOS_BPM = TEMPOS_BPM[1:]
"""Tempos of the test split's melodies (the 60 BPM melodies are development)."""


def fixture_test_seeds(fixtures: Path = FIXTURES) -> set[int]:
    """Seeds of the test (and retired test) splits the fixtures' ``index.json`` lists."""
    path = fixtures / "index.json"
    if not path.exists():
        return set()
    return {int(v["seed"]) for v in json.loads(path.read_text()).values()
            if v.get("split") in ("test", "retired") and "seed" in v}


def render_test_split(out: Path, seed: int) -> None:
    """From ``seed``, one melody per instrument per test tempo (the fixtures' generator and
    render) as ``<instrument>_<tempo>bpm_t<seed>``, split ``test`` in ``out/index.json``; the
    test split listed there before becomes ``retired`` (entries kept, files removed)."""
    index_path = out / "index.json"
    index = json.loads(index_path.read_text()) if index_path.exists() else {}
    for stem, info in index.items():
        if info["split"] == "test":
            info.update(split="retired", seed=info.get("seed", FIXTURE_SEED),
                        retired=f"replaced by the test split of seed {seed}; files removed")
            for suffix in (".mid", ".flac"):
                (out / f"{stem}{suffix}").unlink(missing_ok=True)
    render_seeded_melodies(out, index, seed, TEST_TEMPOS_BPM, f"t{seed}", "test")
    index_path.write_text(json.dumps(index, indent=1) + "\n")


def render_seeded_melodies(out: Path, index: dict, seed: int, tempos: Sequence[int], tag: str,
                           split: str) -> None:
    """From ``seed``, one melody per instrument per tempo (BPM) (the fixtures' generator and
    render), written to ``out`` as ``<instrument>_<tempo>bpm_<tag>`` and entered in ``index``
    with its ``split``."""
    rng = np.random.default_rng(seed)
    for name, (program, low, high) in INSTRUMENTS.items():
        for tempo in tempos:
            stem = f"{name}_{tempo}bpm_{tag}"
            notes = random_melody(rng, low, high, tempo)
            write_midi(out / f"{stem}.mid", notes, program, tempo)
            peak = render(out / f"{stem}.mid", out / f"{stem}.flac", notes[-1][1])
            index[stem] = {"instrument": name, "program": program, "tempo_bpm": tempo,
                           "notes": len(notes), "split": split, "peak": round(peak, 3),
                           "seed": seed}
            print(f"{stem}: {len(notes)} notes, peak {peak:.2f}")


def render_development_melodies(out: Path, seeds: list[int]) -> None:
    """From each seed, one melody per instrument per tempo (the fixtures' generator and render),
    written to ``out`` as ``<instrument>_<tempo>bpm_x<seed>``; ``out/index.json`` lists them
    (merged with what it listed before, split ``xdev``)."""
    out.mkdir(parents=True, exist_ok=True)
    index_path = out / "index.json"
    index = json.loads(index_path.read_text()) if index_path.exists() else {}
    for seed in seeds:
        render_seeded_melodies(out, index, seed, TEMPOS_BPM, f"x{seed}", "xdev")
    index_path.write_text(json.dumps(index, indent=1) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None,
                        help=f"output folder (default {FIXTURES}; required with --dev-seeds)")
    parser.add_argument("--seed", type=int, default=FIXTURE_SEED,
                        help="seed of the fixtures (it, and the next two, are theirs)")
    parser.add_argument("--dev-seeds", default=None, metavar="S1,S2,...",
                        help="render more development melodies from these seeds instead of the "
                             "fixtures (e.g. 101,102,103,104)")
    parser.add_argument("--test-seed", type=int, default=None, metavar="S",
                        help="render only a fresh test split from this seed into the fixtures' "
                             "folder (or --out), retiring the test split listed there")
    args = parser.parse_args()
    if args.test_seed is not None:
        if args.dev_seeds is not None:
            parser.error("--test-seed and --dev-seeds are exclusive: render one split at a time")
        out = args.out or FIXTURES
        if args.test_seed < 0:
            parser.error(f"--test-seed takes a non-negative integer, not {args.test_seed}")
        used = ({FIXTURE_SEED + k for k in range(3)} | {args.seed + k for k in range(3)}
                | fixture_test_seeds(FIXTURES) | fixture_test_seeds(out))
        if args.test_seed in used:
            parser.error(f"--test-seed {args.test_seed}: a seed the fixtures already use "
                         f"({sorted(used)}); a fresh split needs a fresh seed")
        if not (out / "index.json").exists():
            parser.error(f"--test-seed needs a folder with the development fixtures' index.json "
                         f"(render them first with --seed {FIXTURE_SEED}), not {out}")
        render_test_split(out, args.test_seed)
        return
    if args.dev_seeds is not None:
        try:
            seeds = [int(x) for x in args.dev_seeds.split(",") if x.strip()]
        except ValueError:
            parser.error(f"--dev-seeds takes integers separated by commas, not {args.dev_seeds!r}")
        if not seeds or min(seeds) < 0:
            parser.error(f"--dev-seeds takes one or more non-negative integers, not {args.dev_seeds!r}")
        fixture_seeds = ({FIXTURE_SEED + k for k in range(3)} | {args.seed + k for k in range(3)}
                         | fixture_test_seeds())
        taken = sorted(set(seeds) & fixture_seeds)
        if taken:
            parser.error(f"--dev-seeds {taken}: the fixtures' seeds (they would render the test "
                         "split's melodies again)")
        if args.out is None or args.out.resolve() == FIXTURES:
            parser.error("--dev-seeds needs --out, a folder other than the fixtures' (e.g. /tmp/hearing_dev)")
        render_development_melodies(args.out, seeds)
        return
    args.out = args.out or FIXTURES
    args.out.mkdir(parents=True, exist_ok=True)
    index = {}
    # the main set (60 BPM for development, the rest for testing), then more development
    # melodies at the faster tempos from their own seed
    for seed, tempos, suffix in ((args.seed, TEMPOS_BPM, ""), (args.seed + 1, TEMPOS_BPM[1:], "_dev")):
        rng = np.random.default_rng(seed)
        for name, (program, low, high) in INSTRUMENTS.items():
            for tempo in tempos:
                stem = f"{name}_{tempo}bpm{suffix}"
                notes = random_melody(rng, low, high, tempo)
                write_midi(args.out / f"{stem}.mid", notes, program, tempo)
                peak = render(args.out / f"{stem}.mid", args.out / f"{stem}.flac", notes[-1][1])
                split = "dev" if suffix or tempo == TEMPOS_BPM[0] else "test"
                index[stem] = {"instrument": name, "program": program, "tempo_bpm": tempo,
                               "notes": len(notes), "split": split, "peak": round(peak, 3),
                               "seed": seed}
                print(f"{stem}: {len(notes)} notes, peak {peak:.2f}")
    rng = np.random.default_rng(args.seed + 2)
    for name in ("piano", "koto"):
        program, tempo, stem = INSTRUMENTS[name][0], 100, f"{name}_chords"
        notes = random_chords(rng, tempo)
        write_midi(args.out / f"{stem}.mid", notes, program, tempo)
        peak = render(args.out / f"{stem}.mid", args.out / f"{stem}.flac", notes[-1][1])
        index[stem] = {"instrument": name, "program": program, "tempo_bpm": tempo,
                       "notes": len(notes), "split": "chords", "peak": round(peak, 3),
                       "seed": args.seed + 2}
        print(f"{stem}: {len(notes)} notes, peak {peak:.2f}")
    (args.out / "index.json").write_text(json.dumps(index, indent=1) + "\n")


if __name__ == "__main__":
    main()
