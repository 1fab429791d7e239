"""Played intensity accuracy of the generator's level policies (``play_dynamics``) on the
held-out *development* set (never the test set): for each seed the robot babbles, learns and
hears the development melodies once; then the same heard notes are played with each policy,
twice (two draws of the press-to-press noise), and scored against the score.

Run from the repository root::

    python plugins/piano_hand/scripts/compare_play_dynamics.py [SEED ...]   # default: 0 1 2 3

It also prints each seed's heard intensity accuracy (the target's notes as heard, against the
score). ``MUSICIAN_POLICIES=heard,velocity`` chooses the policies compared.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

POLICIES = ("fixed", "class", "heard", "velocity")
PERFORMANCES = 2


def main() -> None:
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.registry import PluginRegistry
    from musician.runner import run_pipeline

    from musician_piano_hand.config import PianoHandConfig
    from musician_piano_hand.evaluator import compare

    import os

    seeds = [int(s) for s in sys.argv[1:]] or [0, 1, 2, 3]
    policies = tuple(os.environ.get("MUSICIAN_POLICIES", ",".join(POLICIES)).split(","))
    registry = PluginRegistry()
    data = Path(__file__).resolve().parents[1] / "musician_piano_hand" / "data" / "heldout"
    config = PianoHandConfig()
    figures: dict[str, list[float]] = {p: [] for p in policies}
    for seed in seeds:
        r = run_pipeline(registry, registry.get("piano_hand"), config, seed,
                         Path(tempfile.mkdtemp()), data / "dev.flac", data / "dev.mid")
        score = list(r.score)
        print(f"seed {seed} heard intensity {compare(score, list(r.target.percepts))['intensity']:.3f}",
              flush=True)
        for policy in policies:
            r.learner.config = dataclasses.replace(config, play_dynamics=policy)
            scores = []
            for k in range(PERFORMANCES):
                r.learner.perform(r.world, r.learner.plan(r.target),
                                  RunContext(seed, np.random.default_rng(k), SILENT, Path(".")))
                inputs = dataclasses.replace(r.evaluation, truth=r.truth.last)
                scores.append(compare(score, r.components.evaluator.performed_notes(inputs))["intensity"])
            figures[policy].append(float(np.mean(scores)))
            print(f"seed {seed} {policy:6s} intensity {np.mean(scores):.3f}", flush=True)
        r.components.close()
    for policy, values in figures.items():
        print(f"mean   {policy:6s} intensity {np.mean(values):.3f}")


if __name__ == "__main__":
    main()
