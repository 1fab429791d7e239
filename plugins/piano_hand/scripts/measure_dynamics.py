"""Intensity accuracy of the piano hand's hearing on dynamics it was not built for (issue 14).

Learns once (babbling with the given config and seed, as ``musician run``), then hears variants
of the held-out *development* melodies (or, with ``--heldout``, of the held-out sets
``test_s11_dyn``, ``test_s14_dyn``, ``test_s16_dyn`` or ``test_s17_dyn``, each scored once with the hearing frozen) and reports, for each,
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

Run from the repository root::

    python plugins/piano_hand/scripts/measure_dynamics.py [--seed 0] [--melodies dev|dev2|dev3|dev4|test_s15_dyn] [--play] [--set key=value ...]
    python plugins/piano_hand/scripts/measure_dynamics.py --heldout --melodies test_s16_dyn [--seed 0] ...

``--melodies`` picks the development melodies the variants are rendered from (``dev``, the
default, 48 notes; ``dev2``, ``dev3``, ``dev4`` and ``test_s15_dyn``, 96 notes each; ``test_s15_dyn``
has been development data since session 16 read its notes after its one held-out scoring); the
learner always babbles and plays ``dev`` as before.
With ``--heldout`` it may instead be a held-out set, ``test_s11_dyn`` or its fresh successors
``test_s14_dyn`` and ``test_s16_dyn`` (96 notes each, the design of ``dev2``): a one-time scoring of a frozen hearing,
reported, never used to choose anything.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEVELOPMENT = ("dev", "dev2", "dev3", "dev4", "test_s15_dyn")
"""Development melody sets the variants may be rendered from, for tuning (``test_s15_dyn`` since
session 16: scored once held out in session 15, then read note by note)."""
HELDOUT = ("test_s11_dyn", "test_s14_dyn", "test_s16_dyn", "test_s17_dyn")
"""Held-out melody sets (``--heldout`` only): each scored once with the hearing frozen, never
tuned on (``test_s11_dyn`` by session 11, ``test_s14_dyn`` by session 14, ``test_s16_dyn`` by
session 16, ``test_s17_dyn`` by session 16's s16place; ``test_s15_dyn`` and ``test_s16_dyn`` are development data
now, read note by note after their one scoring)."""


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
        figures[name] = {"intensity": c["intensity"], "note": c["note"]}
        line = f"{name:20s} intensity {c['intensity']:.3f}  notes {c['note']:.3f}"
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
    line = f"{'mean':20s} intensity {mean:.3f}"
    if args.play:
        line += f"  played intensity {np.mean([f['played_intensity'] for f in figures.values()]):.3f}"
    print(line)
    result.components.close()
    if args.json:
        args.json.write_text(json.dumps({"seed": args.seed, "melodies": args.melodies, "figures": figures, "mean": mean}, indent=2))


if __name__ == "__main__":
    main()
