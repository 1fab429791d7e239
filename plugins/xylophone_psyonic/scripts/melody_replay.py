"""Replay a melody from the policies a sweep already trained (no training), scored per note.

For every ``learner=ppo__target=REF__seed=S`` cell of a ``musician sweep`` / ``verify`` output
directory this loads the saved policy (``model/``) and plays, closed loop on the realistic hand,
either

* ``--melody twinkle``: the run's own Twinkle (``TWINKLE[:twinkle_notes]``) with the run's own
  note seeds (the runner's perform stream ``SeedSequence(S).spawn(3)[2]`` after the
  ``eval_episodes`` evaluation draws), so that ``--lift-trials 0`` reproduces the cell's
  ``audio/twinkle.wav`` and its ``melody_loudness_error``; or
* ``--melody random:N``: a development melody of ``--notes`` notes drawn uniformly from the bars
  with ``numpy.random.default_rng(N)``, note seeds from ``default_rng([N, S])``;

every note's target the cell's reference strike (peak and time), as Twinkle's. Each cell is
replayed with the configuration it ran with (its ``config.json``). With
``--lift-trials K`` the arm's height over each bar is first calibrated on the policy's own
strikes (``melody.calibrate_lifts`` over ``LIFTS_MM``, its K trial seeds drawn after the note
seeds; one height for the melody, its bars' trials pooled, or ``--lift-per-bar`` one per bar;
tried in session 16 and not kept, so no run does it). Prints one JSON line per cell (the melody
metrics, the lifts in mm, the per-note peaks relative to the target) and, with ``--out FILE``,
writes them all as JSON.

Run: ``python plugins/xylophone_psyonic/scripts/melody_replay.py SWEEP_DIR --targets amp06_013
--seeds 0-4 --melody twinkle`` (the cells' Twinkle again, from their policies).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

LIFTS_MM = (0.0, -12.0, -8.0, -4.0, 4.0)
"""Heights tried by ``--lift-trials`` (mm above the trained posture; the first wins ties)."""


def cell_config(cell: Path):
    """The configuration the cell ran with (its ``config.json``, as the runner wrote it)."""
    from musician.config import build_config
    from musician.errors import ConfigError

    from musician_xylophone_psyonic.config import XylophoneConfig

    path = cell / "config.json"
    try:
        values = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read the cell's configuration {path}: {exc}") from None
    return build_config(XylophoneConfig, values, plugin="xylophone_psyonic")


def check_melody(kind: str) -> None:
    """Refuse (``ConfigError``) a ``--melody`` other than ``twinkle`` or ``random:N``."""
    from musician.errors import ConfigError

    if kind == "twinkle":
        return
    base = kind.split(":", 1)[1] if kind.startswith("random:") else ""
    if not base.isdigit():
        raise ConfigError(f"--melody must be 'twinkle' or 'random:N' (N a seed), got {kind!r}")


def melody_and_rng(kind: str, seed: int, n_notes: int, config) -> tuple[tuple[int, ...], np.random.Generator]:
    """The melody's notes and the generator its note seeds (then the calibration's) come from."""
    from musician_xylophone_psyonic.learner import TWINKLE

    if kind == "twinkle":
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
        for _ in range(config.eval_episodes):  # the evaluation episodes' draws come first
            rng.integers(2 ** 31 - 1)
        return tuple(TWINKLE[:config.twinkle_notes]), rng
    check_melody(kind)
    base = int(kind.split(":", 1)[1])
    notes = np.random.default_rng(base).choice(np.asarray(config.bar_notes), size=n_notes)
    return tuple(int(n) for n in notes), np.random.default_rng([base, seed])


def replay_cell(cell: Path, seed: int, kind: str, n_notes: int, config, lift_trials: int = 0,
                per_bar: bool = False) -> dict:
    """One cell's melody played and scored (see the module)."""
    from musician.audio_io import read_audio

    from musician_xylophone_psyonic.env import XylophoneEnv
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.learner import PPOLearner
    from musician_xylophone_psyonic.melody import calibrate_lifts, play_melody, summary
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm

    sr = config.sample_rate
    reference = np.asarray(read_audio(cell / "audio" / "target.wav", sr).samples, np.float64)
    learner = PPOLearner(config, Xylophone(config), PsyonicArm(config), StrikePercepts(config))
    learner.load(cell / "model")
    env = XylophoneEnv(config=config, target=reference)
    try:
        strikes = env.reference.strikes
        peak = float(strikes.amplitudes[0]) if len(strikes) else 0.5
        time_s = float(strikes.times_s[0]) if len(strikes) else 0.5
        notes, rng = melody_and_rng(kind, seed, n_notes, config)
        seeds = [int(s) for s in rng.integers(2 ** 31 - 1, size=len(notes))]
        trial_seeds = [int(s) for s in rng.integers(2 ** 31 - 1, size=lift_trials)] if lift_trials else []
        lifts = calibrate_lifts(env, learner.episode_actor, notes, [mm / 1000 for mm in LIFTS_MM],
                                trial_seeds, peak, per_bar)
        _, scores = play_melody(env, learner.episode_actor, notes, seeds, peak, time_s, lifts)
    finally:
        env.close()
    return {"cell": cell.name, **summary(scores),
            "lifts_mm": {str(b): round(1000 * v, 3) for b, v in lifts.items()},
            "notes": [[s.note, s.strikes, round(s.peak / peak, 4)] for s in scores]}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep_dir", type=Path)
    parser.add_argument("--targets", required=True, help="reference names, comma-separated")
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--learner", default="ppo")
    parser.add_argument("--melody", default="twinkle", help="'twinkle' or 'random:N'")
    parser.add_argument("--notes", type=int, default=14, help="notes of a random melody")
    parser.add_argument("--lift-trials", type=int, default=0)
    parser.add_argument("--lift-per-bar", action="store_true", help="one height per bar")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    from musician.errors import ConfigError, MusicianError
    from musician.sweep import parse_seeds

    try:
        if args.lift_trials < 0:
            raise ConfigError("--lift-trials must be >= 0")
        if args.notes < 1:
            raise ConfigError("--notes must be >= 1")
        check_melody(args.melody)
        cells = [(args.sweep_dir / "cells" / f"learner={args.learner}__target={t}__seed={s}", s)
                 for t in args.targets.split(",") for s in parse_seeds(args.seeds)]
        missing = [str(c) for c, _ in cells if not (c / "model").is_dir()]
        if missing:
            raise ConfigError(f"no trained cell at {missing[0]}")
        configs = [cell_config(cell) for cell, _ in cells]  # every cell's, before any replay
    except MusicianError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = []
    for (cell, seed), config in zip(cells, configs):
        row = replay_cell(cell, seed, args.melody, args.notes, config, args.lift_trials,
                          args.lift_per_bar)
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.out is not None:
        args.out.write_text(json.dumps(rows, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
