"""``report.html`` of a sweep directory, and of a verify directory (a sweep plus ``claims.json``).

It reads the files of the agreed sweep format (``sweep.json``, ``results.csv``, ``summary.csv``,
``comparisons.csv``, ``plots/<metric>.png``, ``cells/<cell>/``, and for ``musician verify``
``claims.json``); each missing file leaves its section out. When the sweep wrote no per-metric
plots, the report draws them from ``results.csv`` into ``DIR/report/``.

The sweep and verify commands call :func:`write_sweep_report` (or :func:`write_verify_report`)
once their CSVs are written.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from musician.report.links import Linker, lies_outside, printable_name
from musician.report.run_report import FIGURES_DIR, REPORT_FILE, is_run_dir
from musician.rundir import read_json_object

log = logging.getLogger(__name__)

RESULT_FIXED = ("cell", "learner", "target", "seed", "status", "wall_time_s", "error")
"""Columns of results.csv that are neither overrides (``set.*``) nor metrics."""


@dataclass
class Estimate:
    """A metric of one group: mean and 95 % confidence interval over seeds."""

    mean: float | None
    ci_low: float | None
    ci_high: float | None

    @property
    def half_width(self) -> float | None:
        """Half the confidence interval (the ``±`` of ``mean ± CI``)."""
        if self.ci_low is None or self.ci_high is None:
            return None
        return (self.ci_high - self.ci_low) / 2


def is_sweep_dir(path: Path) -> bool:
    """True for a sweep or verify directory (``sweep.json``, ``results.csv`` or ``claims.json``)."""
    path = Path(path)
    return any((path / name).is_file() for name in ("sweep.json", "results.csv", "claims.json"))


def write_verify_report(verify_dir: Path, out: Path | None = None, *, embed: bool = False) -> Path:
    """Write the report of a ``musician verify`` directory: the claims table with verdicts,
    then everything a sweep report shows. Same as :func:`write_sweep_report`."""
    return write_sweep_report(verify_dir, out, embed=embed)


def write_sweep_report(sweep_dir: Path, out: Path | None = None, *, embed: bool = False) -> Path:
    """Write ``DIR/report.html`` for a sweep directory; returns its path.

    Shows the claims (when ``claims.json`` exists), the summary as mean ± 95 % CI per group,
    the comparisons of learners, a plot per metric with a point per seed, and a table of the
    cells, each linked to its own report. ``embed`` inlines the plots as data URIs.
    """
    from musician.report.render import write_page

    sweep_dir = Path(sweep_dir)
    out = Path(out) if out is not None else sweep_dir / REPORT_FILE
    sweep = _sweep_header(read_json_object(sweep_dir / "sweep.json"))
    results = _read_csv(sweep_dir / "results.csv")
    if not results and not (sweep_dir / "results.csv").exists():
        results = rows_from_cells(sweep_dir)
    summary = _read_csv(sweep_dir / "summary.csv")
    metrics = _metric_names(results, summary)
    specs = _first_specs(sweep_dir, results)
    claims = read_json_object(sweep_dir / "claims.json").get("claims", [])
    cells = [_cell_row(sweep_dir, row) for row in results]
    return write_page(
        "sweep.html", out, sweep=sweep, sweep_dir=sweep_dir,
        claims=[c for c in claims if isinstance(c, dict)] if isinstance(claims, list) else [],
        metrics=metrics, specs=specs, summary=summary,
        estimates={(row.get("group", ""), m): _estimate(row, m) for row in summary for m in metrics},
        group_columns=[c for c in (summary[0] if summary else {}) if c == "learner" or c.startswith("set.") or c == "target"],
        comparisons=_read_csv(sweep_dir / "comparisons.csv"), cells=cells,
        plots=_metric_plots(sweep_dir, results, metrics), link=Linker(out.parent, embed),
        is_verify=(sweep_dir / "claims.json").is_file(),
        page_title=f"musician {'verify' if (sweep_dir / 'claims.json').is_file() else 'sweep'}: "
                   f"{sweep.get('plugin', sweep_dir.name)}")


def rows_from_cells(sweep_dir: Path) -> list[dict[str, str]]:
    """results.csv's rows rebuilt from ``cells/``, for a sweep stopped before it wrote
    results.csv (killed, or its machine went down): each cell's learner, ``set.*`` values, target
    and seed from its folder name (``learner=L__KEY=V__target=T__seed=S``), its status from its
    meta.json (``unfinished`` when it is not finished, :func:`musician.sweep.cell_finished`), and a
    finished cell's metrics as results.csv writes them (:func:`musician.sweep_results.numeric`,
    :func:`~musician.sweep_results.csv_value`). Folders without a meta.json are no cells. ``[]``
    when there are none; otherwise one warning says where the rows came from."""
    from musician.rundir import meta_value, read_json_object
    from musician.sweep import cell_finished
    from musician.sweep_results import csv_value, numeric

    cells_dir = sweep_dir / "cells"
    folders = [p for p in cells_dir.iterdir() if (p / "meta.json").is_file()] \
        if cells_dir.is_dir() else []
    rows: list[dict[str, str]] = []
    metric_names: dict[str, None] = {}
    for folder in folders:
        parts = dict(part.partition("=")[::2] for part in folder.name.split("__"))
        finished = cell_finished(folder)
        status = meta_value(folder, "status")
        row = {"cell": folder.name, "learner": parts.pop("learner", ""),
               **{f"set.{key}": value for key, value in parts.items()
                  if key not in ("target", "seed")},
               "target": parts.get("target", ""), "seed": parts.get("seed", ""),
               "status": "finished" if finished else str(status if status not in (None, "finished")
                                                          else "unfinished"),
               "wall_time_s": "", "error": ""}
        metrics = read_json_object(folder / "metrics.json") if finished else {}
        for key, value in metrics.items():
            if numeric(value) is not None:
                row[str(key)] = csv_value(numeric(value))
                metric_names.setdefault(str(key))
        rows.append(row)
    if rows:
        log.warning("%s has no results.csv (the sweep stopped before writing it): its %d cells "
                    "are listed from their own files; run the same `musician sweep` again to "
                    "finish it", sweep_dir, len(rows))
    rows.sort(key=lambda row: (row["cell"].rsplit("__seed=", 1)[0],
                               int(row["seed"]) if row["seed"].isdigit() else -1))
    sets = sorted({key for row in rows for key in row if key.startswith("set.")})
    columns = ["cell", "learner", *sets, "target", "seed", "status", "wall_time_s", "error"]
    return [{**{c: row.get(c, "") for c in columns}, **{m: row.get(m, "") for m in metric_names}}
            for row in rows]


def _read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV file as text; a cell missing from a short row is ``""``, the extra
    cells of a long row are dropped. ``[]`` (with a warning) for a file that cannot be read."""
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except FileNotFoundError:
        return []
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        log.warning("%s could not be read for the report: %s", path, exc)
        return []
    return [{key: "" if value is None else str(value) for key, value in row.items()
             if isinstance(key, str)} for row in rows]


def _sweep_header(sweep: dict[str, Any]) -> dict[str, Any]:
    """The fields of ``sweep.json`` the page's header shows; an ill-typed one is left out."""
    header: dict[str, Any] = {key: sweep[key] for key in ("plugin", "created")
                              if isinstance(sweep.get(key), str)}
    for key in ("learners", "seeds", "targets"):
        if isinstance(sweep.get(key), list):
            header[key] = sweep[key]
    sets = sweep.get("sets")
    if isinstance(sets, dict):
        header["sets"] = {str(k): v if isinstance(v, list) else [v] for k, v in sets.items()}
    return header


def _cell_row(sweep_dir: Path, row: dict[str, str]) -> dict[str, Any]:
    """A results row as the cells table shows it, with the link to the cell's report; a
    damaged file's row without a status is ``unknown``."""
    cell = dict(row, report=_cell_page(sweep_dir, row.get("cell", "")))
    cell["status"] = row.get("status") or "unknown"
    return cell


def number(text: Any) -> float | None:
    """A CSV cell as a float; ``None`` for empty or non-numeric text."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _metric_names(results: list[dict], summary: list[dict]) -> list[str]:
    if results:
        columns = list(results[0])
        start = columns.index("error") + 1 if "error" in columns else len(columns)
        return columns[start:]
    if summary:
        return [c[: -len(".mean")] for c in summary[0] if c.endswith(".mean")]
    return []


def _estimate(row: dict[str, str], metric: str) -> Estimate:
    return Estimate(number(row.get(f"{metric}.mean")), number(row.get(f"{metric}.ci_low")),
                    number(row.get(f"{metric}.ci_high")))


def _first_specs(sweep_dir: Path, results: list[dict]) -> dict[str, dict[str, Any]]:
    """The metric specs of the first cell that has any: ``{metric: spec object}``; a metric
    whose spec is not an object (a damaged file) is left out, so its unit shows empty."""
    for row in results:
        specs = read_json_object(sweep_dir / "cells" / row.get("cell", "") / "metric_specs.json")
        specs = {name: spec for name, spec in specs.items() if isinstance(spec, dict)}
        if specs:
            return specs
    return {}


def _cell_page(sweep_dir: Path, cell: str) -> Path | None:
    folder = sweep_dir / "cells" / cell
    if cell and (folder / REPORT_FILE).is_file():
        return folder / REPORT_FILE
    return folder if cell and is_run_dir(folder) else None


def group_of(row: dict[str, str]) -> str:
    """The group of a results row: its cell id without the seed (learner, overrides, target)."""
    parts = [f"learner={row.get('learner', '')}"]
    parts += [f"{k[4:]}={v}" for k, v in row.items() if k.startswith("set.")]
    parts.append(f"target={row.get('target', '')}")
    return "__".join(parts)


def _metric_plots(sweep_dir: Path, results: list[dict], metrics: list[str]) -> list[Path]:
    from musician.report.figures import seed_points_png

    plots = []
    for metric in metrics:
        written = sweep_dir / "plots" / f"{metric}.png"
        if written.is_file() and lies_outside(written, sweep_dir):
            log.warning("%s is a link to %s, outside the sweep directory: drawn again from "
                        "results.csv instead", written, printable_name(written.resolve()))
        elif written.is_file():
            plots.append(written)
            continue
        groups: dict[str, list[float]] = {}
        for row in results:
            value = number(row.get(metric))
            if value is not None:
                groups.setdefault(group_of(row), []).append(value)
        if groups:
            safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in metric)
            plots.append(seed_points_png(metric, groups, sweep_dir / FIGURES_DIR / f"{safe}.png"))
    return plots
