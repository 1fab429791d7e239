"""Mean ± 95 % t half-width per reference x learner from finished sweep / verify cells.

Reads ``cells/*/metrics.json`` of one or more ``musician sweep`` / ``musician verify`` output
directories (also while a sweep is still running: only finished cells count) and prints a
Markdown table of the strike metrics and the Twinkle figures. A sweep's ``--set`` values are
part of the learner's label (``ppo train_steps=60000 weight_shape=2.0``).

With ``--paired A,B`` it also prints ``A - B`` paired by seed per reference
(:func:`musician.stats.paired_difference`: mean [95 % t interval], two-sided Wilcoxon p), and,
for every learner, the figures over all references: each seed's mean over the references it has
finished, then mean ± 95 % t half-width over the seeds. The paired row over all references
compares, per seed, the two learners' means over the references that both have finished.

Run: ``python plugins/xylophone_psyonic/scripts/cell_table.py DIR [DIR ...] [--paired ppo,scripted]``
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np

KEYS = ("amplitude_error", "timing_error_ms", "hit_count_accuracy", "dtw_shape_distance",
        "melody_loudness_error", "melody_one_strike_fraction", "melody_clipped_notes")
CELL = re.compile(r"learner=(\w+?)((?:__\w+?=[\w.,\[\]-]+?)*)__target=(\w+)__seed=(\d+)$")
"""A cell's directory name: learner, the sweep's ``--set`` values (if any), target, seed."""


def mean_ci(values: list[float]) -> str:
    """``mean ± half-width`` of the 95 % t interval (:func:`musician.stats.mean_interval`;
    ``(n=1)`` for one value)."""
    from musician.stats import mean_interval

    v = np.asarray(values, float)
    low, high = mean_interval(v)
    if low is None:
        return f"{v.mean():.3g} (n=1)"
    return f"{v.mean():.3g} ± {(high - low) / 2:.2g}"


def main(argv: list[str]) -> int:
    paired = argv[argv.index("--paired") + 1].split(",") if "--paired" in argv else None
    dirs = [a for i, a in enumerate(argv) if a != "--paired" and (i == 0 or argv[i - 1] != "--paired")]
    groups: dict[tuple[str, str], list[dict]] = {}
    seeds: dict[tuple[str, str], list[int]] = {}
    for d in dirs:
        for path in sorted(Path(d).glob("cells/*/metrics.json")):
            match = CELL.match(path.parent.name)
            if match:
                label = match.group(1) + match.group(2).replace("__", " ")
                groups.setdefault((match.group(3), label), []).append(
                    json.loads(path.read_text()))
                seeds.setdefault((match.group(3), label), []).append(int(match.group(4)))
    print("| reference | learner | n | " + " | ".join(KEYS) + " |")
    print("|---" * (3 + len(KEYS)) + "|")
    for (target, learner), cells in sorted(groups.items()):
        figures = [mean_ci([c[k] for c in cells]) if all(c.get(k) is not None for c in cells)
                   else "-" for k in KEYS]
        print(f"| {target} | {learner} | {len(cells)} | " + " | ".join(figures) + " |")
    if paired:
        print_paired(groups, seeds, *paired)
    return 0


def by_seed(groups: dict, seeds: dict, target: str, learner: str, key: str) -> dict[int, float]:
    """``{seed: figure}`` of one reference x learner (cells without the figure left out)."""
    return {s: c[key] for s, c in zip(seeds.get((target, learner), []),
                                      groups.get((target, learner), [])) if c.get(key) is not None}


def print_paired(groups: dict, seeds: dict, a: str, b: str) -> None:
    """The ``--paired`` tables (see the module docstring)."""
    from musician.stats import paired_difference

    keys, targets = KEYS[:3], sorted({t for t, _ in groups})
    print(f"\n{a} - {b}, paired by seed: mean [95 % t interval], two-sided Wilcoxon p\n")
    for target in targets:
        parts = []
        for key in keys:
            x, y = by_seed(groups, seeds, target, a, key), by_seed(groups, seeds, target, b, key)
            common = sorted(set(x) & set(y))
            d = paired_difference([x[s] for s in common], [y[s] for s in common])
            if d.ci_low is not None:
                p = "n/a" if d.p_value is None else f"{d.p_value:.3g}"
                parts.append(f"{key} {d.mean_diff:+.3g} [{d.ci_low:+.3g}, {d.ci_high:+.3g}] p={p}")
        if parts:
            print(f"- {target} (n={len(common)}): " + "; ".join(parts))
    print("\nOver all references (each seed's mean over the references, then over the seeds):\n")
    print("| learner | " + " | ".join(keys + ("melody_loudness_error",)) + " |")
    print("|---" * (2 + len(keys)) + "|")
    for learner in sorted({lab for _, lab in groups}):
        row = []
        for key in keys + ("melody_loudness_error",):
            per_seed: dict[int, list[float]] = {}
            for target in targets:
                for s, v in by_seed(groups, seeds, target, learner, key).items():
                    per_seed.setdefault(s, []).append(v)
            row.append(mean_ci([float(np.mean(v)) for v in per_seed.values()]) if per_seed else "-")
        print(f"| {learner} | " + " | ".join(row) + " |")
    row = []
    for key in keys + ("melody_loudness_error",):
        x, y = paired_reference_means(groups, seeds, targets, a, b, key)
        d = paired_difference(x, y)
        row.append("-" if d.ci_low is None else
                   f"{d.mean_diff:+.3g} [{d.ci_low:+.3g}, {d.ci_high:+.3g}]")
    print(f"| {a} - {b} (paired) | " + " | ".join(row) + " |")


def paired_reference_means(groups: dict, seeds: dict, targets: list[str], a: str, b: str,
                           key: str) -> tuple[list[float], list[float]]:
    """Per seed, ``a``'s and ``b``'s mean figure over the references that both finished on that
    seed (seeds where they share none left out), so that the paired difference compares the
    same references even while one learner's sweep is still running."""
    both: dict[int, list[tuple[float, float]]] = {}  # seed -> (a, b) per shared reference
    for target in targets:
        xa, xb = by_seed(groups, seeds, target, a, key), by_seed(groups, seeds, target, b, key)
        for seed in set(xa) & set(xb):
            both.setdefault(seed, []).append((xa[seed], xb[seed]))
    pairs = [np.mean(both[seed], axis=0) for seed in sorted(both)]
    return [float(p[0]) for p in pairs], [float(p[1]) for p in pairs]


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
