"""A sweep's result files, read back from its cells' run directories.

``DIR/results.csv``
    One row per cell: ``cell``, ``learner``, ``set.<key>``..., ``target``, ``seed``, ``status``
    (``finished``/``failed``/``interrupted``), ``wall_time_s``, ``error`` (one line), then one
    column per numeric metric (bools as 0/1; empty when missing).
``DIR/summary.csv``
    One row per group (cells equal in everything but seed): ``group``, ``learner``,
    ``set.<key>``..., ``target``, ``n`` (finished cells), then per metric M ``M.mean``, ``M.std``,
    ``M.ci_low``, ``M.ci_high`` (95 % t interval of the mean), ``M.min``, ``M.max``.
``DIR/comparisons.csv``
    One row per pair of groups that differ only in learner, per metric: ``group_a``, ``group_b``,
    ``learner_a``, ``learner_b``, ``metric``, ``n`` (seeds finished in both), ``mean_diff``
    (a - b), ``ci_low``, ``ci_high``, ``p_value`` (two-sided Wilcoxon signed-rank; empty when
    undefined), ``better`` (``a``/``b`` by the metric's direction in metric_specs.json, ``none``
    when p >= 0.05, undefined, or the metric has no direction). Note: with n seeds the smallest
    two-sided p is 2 / 2**n, so ``better`` needs at least 6 seeds.
``DIR/plots/<metric>.png``
    Per metric: each seed a point, groups side by side, the mean and its 95 % interval.
"""

from __future__ import annotations

import csv
import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from musician import stats
from musician.rundir import read_json, read_json_object

log = logging.getLogger(__name__)

SUMMARY_FIELDS = ("mean", "std", "ci_low", "ci_high", "min", "max")


@dataclass
class Row:
    """One cell as results.csv shows it."""

    cell: Any
    status: str
    wall_time_s: float | None
    error: str
    metrics: dict[str, float] = field(default_factory=dict)


def numeric(value: Any) -> float | None:
    """A metric value as a number (bools 0/1), or None for strings, None and non-finite values."""
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float)) and math.isfinite(float(value)):
        return float(value)
    return None


def collect_rows(outcome: Any) -> list[Row]:
    """Every cell of the sweep with its status, wall time, error and metrics (from disk for
    finished cells)."""
    from musician.sweep import cell_finished

    rows = []
    for cell in outcome.cells:
        cell_dir = outcome.out_dir / "cells" / cell.cell_id
        this_time = outcome.outcomes.get(cell.cell_id)
        if cell_finished(cell_dir):
            meta = read_json_object(cell_dir / "meta.json")
            metrics = read_json_object(cell_dir / "metrics.json")
            values = {k: v for k, v in ((k, numeric(v)) for k, v in metrics.items()) if v is not None}
            rows.append(Row(cell, "finished", meta.get("wall_time_s"), "", values))
        elif this_time is not None and this_time.status == "failed":
            rows.append(Row(cell, "failed", this_time.wall_time_s, _one_line(this_time.error)))
        else:
            error = this_time.error if this_time is not None else "not run"
            rows.append(Row(cell, "interrupted", None, _one_line(error)))
    return rows


def metric_specs(outcome: Any) -> dict[str, dict[str, Any]]:
    """metric_specs.json of the first finished cell that has one (``{}`` if none)."""
    for cell in outcome.cells:
        specs = read_json(outcome.out_dir / "cells" / cell.cell_id / "metric_specs.json")
        if isinstance(specs, dict):
            return specs
    return {}


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def csv_value(value: Any) -> str:
    """A value as results.csv writes it: empty for None, a float to 10 decimals."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(round(value, 10))
    return str(value)


def metric_names(rows: Iterable[Row]) -> list[str]:
    """Every numeric metric any finished cell reported, sorted."""
    return sorted({k for r in rows for k in r.metrics})


def groups(rows: list[Row]) -> dict[str, list[Row]]:
    """Rows by group id, in sweep order."""
    out: dict[str, list[Row]] = {}
    for row in rows:
        out.setdefault(row.cell.group_id, []).append(row)
    return out


def write_results(path: Path, rows: list[Row], keys: list[str], metrics: list[str]) -> None:
    """results.csv."""
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["cell", "learner", *[f"set.{k}" for k in keys], "target", "seed", "status",
                    "wall_time_s", "error", *metrics])
        for r in rows:
            sets = dict(r.cell.sets)
            w.writerow([r.cell.cell_id, r.cell.learner, *[sets.get(k, "") for k in keys],
                        r.cell.target_label, r.cell.seed, r.status, csv_value(r.wall_time_s), r.error,
                        *[csv_value(r.metrics.get(m)) for m in metrics]])


def write_summary(path: Path, rows: list[Row], keys: list[str], metrics: list[str]) -> None:
    """summary.csv."""
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["group", "learner", *[f"set.{k}" for k in keys], "target", "n",
                    *[f"{m}.{s}" for m in metrics for s in SUMMARY_FIELDS]])
        for group, members in groups(rows).items():
            finished = [r for r in members if r.status == "finished"]
            cell = members[0].cell
            sets = dict(cell.sets)
            values = []
            for m in metrics:
                summary = stats.summarise([r.metrics[m] for r in finished if m in r.metrics])
                values += [csv_value(getattr(summary, s)) for s in SUMMARY_FIELDS]
            w.writerow([group, cell.learner, *[sets.get(k, "") for k in keys], cell.target_label,
                        len(finished), *values])


def better_side(mean_diff: float | None, p_value: float | None, higher_is_better: Any) -> str:
    """``a``, ``b`` or ``none``: which side of ``a - b`` is better by the metric's direction,
    when the two-sided test is significant."""
    if mean_diff is None or p_value is None or p_value >= stats.ALPHA or higher_is_better is None:
        return "none"
    if mean_diff == 0:
        return "none"
    return "a" if (mean_diff > 0) == bool(higher_is_better) else "b"


def comparison_rows(rows: list[Row], learners: list[str], metrics: list[str],
                    specs: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of comparisons.csv (see the module docstring)."""
    by_condition: dict[tuple, dict[str, list[Row]]] = {}
    for row in rows:
        by_condition.setdefault(row.cell.condition, {}).setdefault(row.cell.learner, []).append(row)
    out = []
    for per_learner in by_condition.values():
        present = [name for name in learners if name in per_learner]
        for i, a in enumerate(present):
            for b in present[i + 1:]:
                rows_a = {r.cell.seed: r for r in per_learner[a] if r.status == "finished"}
                rows_b = {r.cell.seed: r for r in per_learner[b] if r.status == "finished"}
                seeds = sorted(set(rows_a) & set(rows_b))
                for m in metrics:
                    paired = [s for s in seeds if m in rows_a[s].metrics and m in rows_b[s].metrics]
                    if not paired:
                        continue
                    diff = stats.paired_difference([rows_a[s].metrics[m] for s in paired],
                                                   [rows_b[s].metrics[m] for s in paired])
                    out.append({
                        "group_a": per_learner[a][0].cell.group_id,
                        "group_b": per_learner[b][0].cell.group_id,
                        "learner_a": a, "learner_b": b, "metric": m, "n": diff.n,
                        "mean_diff": diff.mean_diff, "ci_low": diff.ci_low,
                        "ci_high": diff.ci_high, "p_value": diff.p_value,
                        "better": better_side(diff.mean_diff, diff.p_value,
                                              specs.get(m, {}).get("higher_is_better")),
                    })
    return out


COMPARISON_FIELDS = ("group_a", "group_b", "learner_a", "learner_b", "metric", "n", "mean_diff",
                     "ci_low", "ci_high", "p_value", "better")


def write_comparisons(path: Path, comparisons: list[dict[str, Any]]) -> None:
    """comparisons.csv."""
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(COMPARISON_FIELDS)
        for c in comparisons:
            w.writerow([csv_value(c[k]) for k in COMPARISON_FIELDS])


def write_plots(plots_dir: Path, rows: list[Row], metrics: list[str],
                specs: dict[str, dict[str, Any]]) -> list[Path]:
    """One PNG per metric: seeds as points, groups side by side, mean and 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plots_dir.mkdir(parents=True, exist_ok=True)
    grouped = groups(rows)
    names = list(grouped)
    written = []
    for m in metrics:
        fig, ax = plt.subplots(figsize=(max(4.5, 1.2 * len(names) + 2), 3.8))
        for x, name in enumerate(names):
            points = [(r.cell.seed, r.metrics[m]) for r in grouped[name]
                      if r.status == "finished" and m in r.metrics]
            if not points:
                continue
            ys = [y for _, y in points]
            offsets = [0.0] if len(ys) == 1 else [0.25 * (i / (len(ys) - 1) - 0.5) for i in range(len(ys))]
            ax.scatter([x + o for o in offsets], ys, s=18, color="tab:blue", zorder=3)
            summary = stats.summarise(ys)
            ax.hlines(summary.mean, x - 0.3, x + 0.3, color="black", zorder=4)
            if summary.ci_low is not None:
                ax.vlines(x + 0.33, summary.ci_low, summary.ci_high, color="black", lw=2)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels([n.replace("__", "\n") for n in names], fontsize=7)
        spec = specs.get(m, {})
        unit = spec.get("unit", "")
        ax.set_ylabel(f"{m} ({unit})" if unit else m)
        ax.set_title(f"{m}\nseeds (points), mean (line), 95 % CI (bar)", fontsize=8)
        fig.tight_layout()
        path = plots_dir / f"{re.sub(r'[^A-Za-z0-9._-]+', '_', m)}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written


def prepare() -> None:
    """Import what writing the results needs (scipy.stats, matplotlib's Agg pyplot: about 2 s),
    so that a sweep can do it while its cells run instead of after the last one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    import scipy.stats  # noqa: F401


def write_all(outcome: Any) -> None:
    """results.csv, summary.csv, comparisons.csv and plots/ of a sweep."""
    rows = collect_rows(outcome)
    keys = list(outcome.spec.sets)
    metrics = metric_names(rows)
    specs = metric_specs(outcome)
    out = outcome.out_dir
    write_results(out / "results.csv", rows, keys, metrics)
    write_summary(out / "summary.csv", rows, keys, metrics)
    write_comparisons(out / "comparisons.csv",
                      comparison_rows(rows, list(outcome.spec.learners), metrics, specs))
    try:
        write_plots(out / "plots", rows, metrics, specs)
    except Exception as exc:  # plots are a convenience; the CSVs are the results
        log.warning("sweep plots could not be written: %s", exc)
    write_sweep_page(out)


def write_sweep_page(out_dir: Path) -> None:
    """``out_dir/report.html`` of a sweep or verify directory (musician.report); a failure only
    logs a warning: the CSVs and claims.json are the results."""
    try:
        from musician.report import write_sweep_report

        write_sweep_report(out_dir)
    except Exception as exc:
        log.warning("report.html of %s could not be written: %s", out_dir, exc)
