"""Mean ± 95 % t half-width per reference x learner from finished sweep / verify cells.

Reads ``cells/*/metrics.json`` of one or more ``musician sweep`` / ``musician verify`` output
directories (also while a sweep is still running: only finished cells count) and prints a
Markdown table of the strike metrics and the Twinkle figures. A sweep's ``--set`` values are
part of the learner's label (``ppo train_steps=60000 weight_shape=2.0``).

Run: ``python plugins/xylophone_psyonic/scripts/cell_table.py DIR [DIR ...]``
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


def main(dirs: list[str]) -> int:
    groups: dict[tuple[str, str], list[dict]] = {}
    for d in dirs:
        for path in sorted(Path(d).glob("cells/*/metrics.json")):
            match = CELL.match(path.parent.name)
            if match:
                label = match.group(1) + match.group(2).replace("__", " ")
                groups.setdefault((match.group(3), label), []).append(
                    json.loads(path.read_text()))
    print("| reference | learner | n | " + " | ".join(KEYS) + " |")
    print("|---" * (3 + len(KEYS)) + "|")
    for (target, learner), cells in sorted(groups.items()):
        figures = [mean_ci([c[k] for c in cells]) if all(c.get(k) is not None for c in cells)
                   else "-" for k in KEYS]
        print(f"| {target} | {learner} | {len(cells)} | " + " | ".join(figures) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
