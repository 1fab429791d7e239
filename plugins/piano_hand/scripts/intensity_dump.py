"""Per-note dump of the intensity chain on a *development* set (issue 14, tenth pass).

Runs the pipeline (as ``musician run``) on ``data/heldout/<set>.flac`` with its score, then
writes, per note, what the score asked, what the hand heard (level, velocity, class), and what it
played (the key strikes' velocities), twice: the same plan performed again with another noise
draw (the realistic hardware's trial-to-trial noise; the replay's draw is the fixed
``default_rng(12345)`` for every seed, the one the tenth pass's figures were made with). It also hears the extra development sets
given with ``--hear`` with the same ears. Read the result with ``intensity_confusion.py``.

Run from the repository root (development sets only, never a test set)::

    python plugins/piano_hand/scripts/intensity_dump.py SEED OUT.json [--heldout dev] [--hear dev2] [--config key=value ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent / "musician_piano_hand" / "data" / "heldout"


def main() -> None:
    from musician.audio_io import read_audio, read_score
    from musician.config import build_config, parse_set_options
    from musician.errors import MusicianError
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.registry import PluginRegistry
    from musician.runner import run_pipeline

    from musician_piano_hand.config import PianoHandConfig
    from musician_piano_hand.heldout import SET_SEEDS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seed", type=int)
    parser.add_argument("out", type=Path)
    development = sorted(name for name in SET_SEEDS if not name.startswith("test"))
    parser.add_argument("--heldout", dest="name", default="dev", choices=development,
                        help="the development set played (a test set is scored by `musician verify`, once)")
    parser.add_argument("--hear", nargs="*", default=["dev2"], choices=development)
    parser.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                        help="a config override, as `musician run --set`")
    args = parser.parse_args()
    try:
        config = build_config(PianoHandConfig, parse_set_options(args.config))
    except MusicianError as exc:
        parser.error(str(exc))
    registry = PluginRegistry()
    r = run_pipeline(registry, registry.get("piano_hand"), config, args.seed,
                     Path(tempfile.mkdtemp()), DATA / f"{args.name}.flac", DATA / f"{args.name}.mid")
    evaluator = r.components.evaluator
    played = evaluator.performed_notes(r.evaluation)
    again = r.learner.plan(r.target)
    r.learner.perform(r.world, again, RunContext(args.seed, np.random.default_rng(12345), SILENT,
                                                 Path(tempfile.mkdtemp())))
    replayed = evaluator.performed_notes(dataclasses.replace(r.evaluation, truth=r.truth.last))

    def note(n):
        return {"t": n.onset_s, "pitch": n.pitch, "v": n.velocity, "cls": n.intensity,
                "db": n.loudness_db}

    ears = r.learner.extractor()
    law = ears.models.loudness_law
    out = {"seed": args.seed, "set": args.name,
           "metrics": {k: r.metrics[k] for k in ("intensity_accuracy", "percept_intensity_accuracy",
                                                 "note_accuracy", "onset_time_diff_ms")},
           "score": [note(n) for n in r.score.notes], "heard": [note(n) for n in r.target.percepts],
           "played1": [note(n) for n in played], "played2": [note(n) for n in replayed],
           "law": law.to_json() if law else None, "extra": {}}
    for name in args.hear:
        audio = read_audio(DATA / f"{name}.flac")
        out["extra"][name] = {"score": [note(n) for n in read_score(DATA / f"{name}.mid").notes],
                              "heard": [note(n) for n in ears.extract(audio)]}
    args.out.write_text(json.dumps(out))
    print(args.seed, out["metrics"])
    r.components.close()


if __name__ == "__main__":
    main()
