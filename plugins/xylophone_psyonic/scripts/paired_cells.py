"""Paired comparison of a candidate configuration against the default, cell by cell.

A *cell* is one reference x seed. Each side's cell is either a finished ``musician run``
directory or a JSON object of figures (for cells whose run directories are gone, e.g. copied
from the README's tables). The study file names them::

    {"default":   {"amp06_05/0": {"amplitude_error": 0.100, ...}, ...},
     "candidate": {"amp06_05/0": "/work/verify/..._amp06_05_s0", ...}}

Printed (Markdown): per cell default / candidate; the mean [95 % interval] of each side
(:func:`musician.stats.mean_interval`) and of the paired difference candidate - default over
the cells both sides have; and, with ``--rule``, the sessions 9-10 acceptance rule: each of
``RULE_METRICS``' paired intervals includes 0 or favours the candidate, and the candidate's mean
amplitude error is at most the default's + ``AMPLITUDE_MARGIN``.

Figures of a run directory: ``metrics.json`` (the strike metrics, Twinkle's
``melody_loudness_error`` and ``melody_one_strike_fraction``, ``selected_env_steps``) and the
kept checkpoint's trial return (mean episode reward of its deterministic trial episodes): the
checkpoint selector's best in ``experience/ppo_checkpoint.pt`` (written when training ends);
where the last policy was kept (its trial comes after that file), the kept policy in
``model/`` is played on the selector's trial episodes here (``--replay`` does so for every cell,
a check of the file's figure).

Run: ``python plugins/xylophone_psyonic/scripts/paired_cells.py STUDY.json [--rule] [--replay]``
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

METRICS = ("amplitude_error", "timing_error_ms", "hit_count_accuracy", "dtw_shape_distance",
           "melody_loudness_error", "melody_one_strike_fraction", "kept_trial_return")
"""Compared figures, in table order."""
LABELS = {"melody_loudness_error": "Twinkle melody_loudness_error",
          "melody_one_strike_fraction": "one strike per note",
          "kept_trial_return": "kept trial return"}
HIGHER_IS_BETTER = {"hit_count_accuracy", "melody_one_strike_fraction", "kept_trial_return"}
RULE_METRICS = ("amplitude_error", "timing_error_ms", "hit_count_accuracy",
                "melody_loudness_error", "melody_one_strike_fraction", "kept_trial_return")
"""Session 10's rule (the shape distance is reported, not part of it)."""
AMPLITUDE_MARGIN = 0.02
"""The candidate's mean amplitude error may exceed the default's by at most this (full scale)."""


def kept_from_checkpoint(run_dir: Path) -> tuple[float, int] | None:
    """The selector's best trial return and its steps in ``experience/ppo_checkpoint.pt``."""
    import torch

    path = run_dir / "experience" / "ppo_checkpoint.pt"
    if not path.is_file():
        return None
    payload = torch.load(io.BytesIO(path.read_bytes()), map_location="cpu", weights_only=True)
    selector = json.loads(payload["meta"])["selector"]
    return float(selector["best_reward"]), int(selector["best_steps"])


def kept_by_replay(run_dir: Path) -> float:
    """Mean reward of the run's kept policy (``model/``) over the checkpoint selector's trial
    episodes, played here (the same seeds as during training)."""
    from musician.registry import PluginRegistry
    from musician.runner import build_components, load_inputs, resolve_config

    from musician_xylophone_psyonic.learner import CheckpointSelector

    meta = json.loads((run_dir / "meta.json").read_text(encoding="utf-8"))
    info = PluginRegistry().get(meta["plugin"])
    config = resolve_config(info, json.loads((run_dir / "config.json").read_text(encoding="utf-8")))
    parts = build_components(PluginRegistry(), info, config, meta.get("learner"))
    try:
        audio, _, _ = load_inputs(info, Path(meta["target"]), None, parts.instrument.sample_rate)
        parts.learner.load(run_dir / "model")
        selector = CheckpointSelector(config, audio, int(meta["seed"]))
        try:
            return selector.trial_reward(parts.learner.policy)
        finally:
            selector.close()
    finally:
        parts.close()


def run_figures(run_dir: Path, replay: bool) -> dict[str, float]:
    """The compared figures of one finished run directory."""
    metrics = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))
    figures = {k: float(metrics[k]) for k in METRICS if k in metrics}
    figures["kept_steps"] = float(metrics["selected_env_steps"])
    saved = kept_from_checkpoint(run_dir)
    if saved is not None and saved[1] == int(metrics["selected_env_steps"]) and not replay:
        figures["kept_trial_return"] = saved[0]
    else:
        figures["kept_trial_return"] = kept_by_replay(run_dir)
        if saved is not None and saved[1] == int(metrics["selected_env_steps"]) \
                and abs(saved[0] - figures["kept_trial_return"]) > 1e-6:
            print(f"warning: {run_dir}: replayed trial return {figures['kept_trial_return']:.4f} "
                  f"differs from the checkpoint's {saved[0]:.4f}", file=sys.stderr)
    return figures


def cell_figures(source: Any, replay: bool) -> dict[str, float]:
    """A cell's figures: a run directory (a path) or the figures themselves (an object)."""
    if isinstance(source, str):
        return run_figures(Path(source), replay)
    return {k: float(v) for k, v in source.items()}


def interval(values: list[float], signed: bool = False) -> str:
    """``mean [low, high]`` (:func:`musician.stats.mean_interval`); ``signed``: with the sign."""
    from musician.stats import mean_interval

    low, high = mean_interval(values)
    f = "{:+.3f}" if signed else "{:.3f}"
    mean = f.format(float(np.mean(values)))
    if low is None:
        return f"{mean} (n=1)"
    return f"{mean} [{low:.3f}, {high:.3f}]"


def worse_beyond_noise(metric: str, differences: list[float]) -> bool:
    """True when the paired interval of candidate - default lies wholly on the worse side."""
    from musician.stats import mean_interval

    low, high = mean_interval(differences)
    if low is None:
        return False
    return high < 0 if metric in HIGHER_IS_BETTER else low > 0


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=Path, help="JSON: {'default': {cell: source}, 'candidate': ...}")
    parser.add_argument("--rule", action="store_true", help="apply the acceptance rule")
    parser.add_argument("--replay", action="store_true",
                        help="replay every run directory's kept policy for its trial return")
    args = parser.parse_args(argv)
    try:
        study = json.loads(args.study.read_text(encoding="utf-8"))
        default = {c: cell_figures(s, args.replay) for c, s in study["default"].items()}
        candidate = {c: cell_figures(s, args.replay) for c, s in study["candidate"].items()}
    except (OSError, KeyError, ValueError) as exc:
        print(f"error: {args.study}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    cells = [c for c in default if c in candidate]
    print("| reference | seed | " + " | ".join(LABELS.get(k, k) for k in METRICS)
          + " | kept checkpoint |")
    print("|---" * (len(METRICS) + 3) + "|")
    for c in cells:
        ref, _, seed = c.partition("/")
        row = [f"{default[c][k]:.3f} / {candidate[c][k]:.3f}" for k in METRICS]
        steps = " / ".join(f"{side[c]['kept_steps'] / 1000:.0f}k" if "kept_steps" in side[c]
                           else "-" for side in (default, candidate))
        print(f"| {ref} | {seed} | " + " | ".join(row) + f" | {steps} |")
    print()
    print(f"| metric (n = {len(cells)}) | default | candidate | paired difference |")
    print("|---|---|---|---|")
    failed = []
    for k in METRICS:
        d = [default[c][k] for c in cells]
        e = [candidate[c][k] for c in cells]
        diff = [b - a for a, b in zip(d, e)]
        print(f"| {LABELS.get(k, k)} | {interval(d)} | {interval(e)} | {interval(diff, signed=True)} |")
        if k in RULE_METRICS and worse_beyond_noise(k, diff):
            failed.append(f"{k}: paired interval on the worse side")
    if args.rule:
        amp_d = float(np.mean([default[c]["amplitude_error"] for c in cells]))
        amp_e = float(np.mean([candidate[c]["amplitude_error"] for c in cells]))
        if amp_e > amp_d + AMPLITUDE_MARGIN:
            failed.append(f"amplitude_error: mean {amp_e:.4f} > default's {amp_d:.4f} + "
                          f"{AMPLITUDE_MARGIN}")
        print()
        print(f"rule over {len(cells)} cells: " + ("ACCEPTED" if not failed else
                                                    "REJECTED (" + "; ".join(failed) + ")"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
