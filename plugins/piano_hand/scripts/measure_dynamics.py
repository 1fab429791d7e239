"""Intensity accuracy of the piano hand's hearing on dynamics it was not built for (issue 14).

Learns once (babbling with the given config and seed, as ``musician run``), then hears variants
of the held-out *development* melodies (or, with ``--heldout``, of the held-out sets
``test_s11_dyn`` or ``test_s14_dyn``, each scored once with the hearing frozen, or ``test_s24_dyn``,
reserved, not yet rendered or scored) and reports, for each,
``percept_intensity_accuracy`` (heard intensity level against the score's) and
``percept_note_accuracy``:

- loudness laws ``(v/127)^p`` for p = 1, 1.5, 2, 3 (dry);
- 1 s of reverb (RT60 1 s, -6 dB wet);
- all soft (velocities 20-45) and all loud (100-127), each normalised to the same peak;
- continuous random velocities (uniform 1-127, note by note);
- white noise at 30 dB SNR added to the development render.

With ``--play`` the robot also plays what it heard of each variant (the generator G with the
configured ``play_dynamics``) and the played ``intensity_accuracy`` (key strikes against the
variant's score) is reported next to the heard one.

The column ``one dynamic`` is the intensity accuracy the learner's own heard notes (the same onsets
and the same matching, so the same missed and extra notes) would get if every one of them were
heard at one level, the level of the four that scores best on that case. Choosing that level
reads the score, so the column is an upper bound of the "always one dynamic" strategy: where the
learner does not beat it, its hearing adds nothing to a constant. The summary line also gives
the best single level held for all nine cases at once (chosen with the scores of all nine: the
bound of a listener that always answers the same level).

Run from the repository root::

    python plugins/piano_hand/scripts/measure_dynamics.py [--seed 0] [--melodies dev|dev2|dev3|dev4|test_s15_dyn|test_s16_dyn|test_s17_dyn|test_s18_dyn|test_s19_dyn|test_s20_dyn|test_s21_dyn|test_s22_dyn|test_s23_dyn] [--play] [--set key=value ...]
    python plugins/piano_hand/scripts/measure_dynamics.py --heldout --melodies test_s24_dyn [--seed 0] ...   # once, after a freeze

``--melodies`` picks the development melodies the variants are rendered from (``dev``, the
default, 48 notes; ``dev2``, ``dev3``, ``dev4``, ``test_s15_dyn``, ``test_s16_dyn``,
``test_s17_dyn``, ``test_s18_dyn``, ``test_s19_dyn`` and ``test_s20_dyn``, 96 notes each; the last six
are development data since their one held-out scoring, in sessions 15, 16, 16, 18, 18 and 19, after
which sessions 16, 17 and 18 read the first four note by note); the
learner always babbles and plays ``dev`` as before.
With ``--heldout`` it may instead be a held-out set, ``test_s11_dyn``, ``test_s14_dyn`` or
the fresh ``test_s24_dyn`` (96 notes each, the design of ``dev2``; reserved in session 26, not
rendered, not scored; render it alone with ``render_heldout.py --sets test_s24_dyn``): a one-time
scoring of a frozen hearing, reported, never used to choose anything.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from musician.types import NoteEvent

HERE = Path(__file__).resolve().parent
LEVEL_NAMES = ("pp/p", "mp", "mf", "f/ff")
"""The four intensity levels (MIDI velocity 1-47, 48-73, 74-99, 100-127; `evaluator.velocity_level`)."""
DEVELOPMENT = ("dev", "dev2", "dev3", "dev4", "test_s15_dyn", "test_s16_dyn", "test_s17_dyn",
               "test_s18_dyn", "test_s19_dyn", "test_s20_dyn", "test_s21_dyn", "test_s22_dyn",
               "test_s23_dyn")
"""Development melody sets the variants may be rendered from, for tuning (``test_s15_dyn``,
``test_s16_dyn``, ``test_s17_dyn``, ``test_s18_dyn``, ``test_s19_dyn``, ``test_s20_dyn``,
``test_s21_dyn``, ``test_s22_dyn`` and ``test_s23_dyn``: each scored once held out, in sessions 15, 16,
16 (s16place), 18 (frozen a483b1f), 18 (main 57ca579), 19 (s19piano, frozen 6e8f08a), 21 (s21piano,
frozen 277f7a7), 22 (the lead, main a33f7ff) and 26 (the lead, main 0a1a5b2), the first four then read
note by note in sessions 16, 17 and 18; development data since)."""
HELDOUT = ("test_s11_dyn", "test_s14_dyn", "test_s24_dyn")
"""Held-out melody sets (``--heldout`` only): each scored once with the hearing frozen, never
tuned on (``test_s11_dyn`` by session 11, ``test_s14_dyn`` by session 14). ``test_s24_dyn``
(generator seeds 10000-10007) is the fresh set reserved in session 26: **not rendered, not scored
yet**; its one scoring comes after the next freeze."""


def level_shares(score: Sequence[NoteEvent], heard: Sequence[NoteEvent]) -> np.ndarray:
    """For each of the four intensity levels, the intensity accuracy (as
    :func:`~musician_piano_hand.evaluator.compare` counts it: matched notes heard at the score's
    level, over the score's notes plus the extra heard ones) that ``heard`` (note events) would
    get with every heard note at that level: (4,)."""
    from musician_piano_hand.evaluator import match_notes, velocity_level

    pairs = match_notes(score, heard)
    denominator = len(score) + len(heard) - len(pairs)
    if denominator == 0:
        return np.zeros(4)
    counts = np.bincount([velocity_level(score[i].velocity) for i, _ in pairs], minlength=4)
    return counts / denominator


def one_dynamic(score: Sequence[NoteEvent], heard: Sequence[NoteEvent]) -> float:
    """The "always one dynamic" baseline of one recording: :func:`level_shares` at the level
    that scores best against ``score``. The choice reads the score: an upper bound of hearing
    every note at one constant dynamic."""
    return float(level_shares(score, heard).max())


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def variants(notes, samples, heldout) -> dict[str, tuple[list, np.ndarray]]:
    """name -> (notes, audio) of every variant."""
    rng = np.random.default_rng(0)

    def with_velocities(v):
        return [dataclasses.replace(n, velocity=int(x)) for n, x in zip(notes, v)]

    out = {}
    for p in (1.0, 1.5, 2.0, 3.0):
        out[f"law v^{p:g}"] = (notes, heldout.render(notes, samples, p, 0.05, -80.0))
    out["reverb 1 s"] = (notes, heldout.render(notes, samples, rt60_s=1.0, wet_db=-6.0))
    soft = with_velocities(rng.uniform(20, 45, len(notes)).round())
    out["all soft"] = (soft, heldout.render(soft, samples))
    loud = with_velocities(rng.uniform(100, 127, len(notes)).round())
    out["all loud"] = (loud, heldout.render(loud, samples))
    rand = with_velocities(rng.uniform(1, 127, len(notes)).round())
    out["random velocities"] = (rand, heldout.render(rand, samples))
    clean = heldout.render(notes, samples)
    noise = rng.standard_normal(len(clean))
    noise *= np.sqrt(np.mean(clean ** 2) / np.mean(noise ** 2)) * 10 ** (-30 / 20)
    out["noise 30 dB SNR"] = (notes, (clean + noise).astype(np.float32))
    return out


def main() -> None:
    from musician.config import build_config, parse_set_options
    from musician.registry import PluginRegistry
    from musician.runner import run_pipeline
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.types import Audio, NoteEvent, Target

    from musician_piano_hand.config import PianoHandConfig
    from musician_piano_hand.evaluator import compare
    from musician_piano_hand.heldout import melody_set

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--melodies", default="dev", choices=DEVELOPMENT + HELDOUT,
                        help="the melodies the variants are rendered from: development melodies "
                             f"({', '.join(DEVELOPMENT)}), or with --heldout the held-out set "
                             f"({', '.join(HELDOUT)}), which is scored once, with the hearing frozen")
    parser.add_argument("--heldout", action="store_true",
                        help="allow a held-out set in --melodies: a one-time scoring after the "
                             "hearing is frozen, never for tuning")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("--play", action="store_true", help="also play each heard variant")
    args = parser.parse_args()
    if (args.melodies in HELDOUT) != args.heldout:
        parser.error(f"--melodies {args.melodies} is held out: it needs --heldout (a one-time scoring)"
                     if args.melodies in HELDOUT else "--heldout needs a held-out set in --melodies "
                     f"({', '.join(HELDOUT)})")
    config = build_config(PianoHandConfig, parse_set_options(args.set))
    registry = PluginRegistry()
    data = HERE.parent / "musician_piano_hand" / "data" / "heldout"
    result = run_pipeline(registry, registry.get("piano_hand"), config, args.seed,
                          Path(tempfile.mkdtemp()), data / "dev.flac", data / "dev.mid")
    hearing = result.learner.extractor()
    heldout, melodies = _script("render_heldout"), _script("render_melodies")
    notes = melody_set(args.melodies)
    samples = melodies.voice(melodies.load_samples({n.pitch for n in notes}))
    figures = {}
    for name, (ns, audio) in variants(notes, samples, heldout).items():
        score = [NoteEvent(n.onset_s, n.pitch, float(n.velocity), n.duration_s) for n in ns]
        heard = hearing.extract(Audio(audio, 44100))
        c = compare(score, heard)
        shares = level_shares(score, heard)
        constant = float(shares.max())
        figures[name] = {"intensity": c["intensity"], "note": c["note"], "one_dynamic": constant,
                         "level_shares": [float(v) for v in shares]}
        line = (f"{name:20s} intensity {c['intensity']:.3f}  notes {c['note']:.3f}"
                f"  one dynamic {constant:.3f}")
        if args.play:
            plan = result.learner.plan(Target(Audio(audio, 44100), tuple(heard)))
            result.learner.perform(result.world, plan, RunContext(args.seed, np.random.default_rng(0),
                                                                  SILENT, Path(tempfile.mkdtemp())))
            inputs = dataclasses.replace(result.evaluation, truth=result.truth.last)
            played = compare(score, result.components.evaluator.performed_notes(inputs))
            figures[name].update(played_intensity=played["intensity"], played_note=played["note"])
            line += f"  played intensity {played['intensity']:.3f}  notes {played['note']:.3f}"
        print(line, flush=True)
    mean = float(np.mean([f["intensity"] for f in figures.values()]))
    constant = float(np.mean([f["one_dynamic"] for f in figures.values()]))
    fixed = np.mean([f["level_shares"] for f in figures.values()], axis=0)
    line = (f"{'mean':20s} intensity {mean:.3f}  {'':12s}  one dynamic {constant:.3f}"
            f"  (one level for all nine cases: best {LEVEL_NAMES[int(np.argmax(fixed))]} "
            f"{fixed.max():.3f})")
    if args.play:
        line += f"  played intensity {np.mean([f['played_intensity'] for f in figures.values()]):.3f}"
    print(line)
    result.components.close()
    if args.json:
        args.json.write_text(json.dumps({"seed": args.seed, "melodies": args.melodies, "figures": figures,
                                          "mean": mean, "one_dynamic_mean": constant,
                                          "one_level_for_all": float(fixed.max())}, indent=2))


if __name__ == "__main__":
    main()
