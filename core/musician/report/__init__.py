"""HTML reports to look at and listen to: one static page per run, comparison, sweep or claim check.

Every page is one HTML file rendered from Jinja2 templates with autoescape (every string from a
user or a plugin is escaped). It uses no script, no CDN and no external font, so it works from
``file://``. Images and audio are referenced by relative paths, or inlined as data URIs with
``embed=True``.

Public functions (for the runner, ``musician report`` and the sweep and verify commands):

* :func:`write_run_report` ``(run_dir, out=None, *, embed=False, plugin=None)``: ``run_dir/report.html``.
* :func:`write_compare_report` ``(run_dirs, out, *, embed=False)``: several runs side by side.
* :func:`write_sweep_report` ``(sweep_dir, out=None, *, embed=False)``: ``sweep_dir/report.html``
  (summary, comparisons, per-seed plots, links to the cells' reports).
* :func:`write_verify_report` ``(verify_dir, out=None, *, embed=False)``: the same with the
  claims table of ``claims.json`` first.
* :func:`write_report` ``(dirs, out=None, *, embed=False)``: whichever of those fits ``dirs``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from musician.errors import MusicianError
from musician.report.run_report import is_run_dir, write_compare_report, write_run_report
from musician.report.sweep_report import is_sweep_dir, write_sweep_report, write_verify_report

__all__ = ["write_report", "write_run_report", "write_compare_report", "write_sweep_report",
           "write_verify_report", "is_run_dir", "is_sweep_dir", "ReportError"]

class ReportError(MusicianError):
    """A directory that cannot be reported (missing, or neither a run nor a sweep)."""


COMPARE_FILE = "compare.html"
"""Default name of a comparison page, in the current directory."""


def _refuse_duplicates(dirs: Sequence[Path]) -> None:
    """ReportError if one directory is given twice (also as ``a`` and ``./a``, or through a
    link): a run compared with itself shows nothing."""
    seen: dict[Path, Path] = {}
    for d in dirs:
        try:
            key = d.resolve()
        except (OSError, RuntimeError):  # a symbolic-link loop: refused below as no directory
            key = d
        if key in seen:
            what = (f"{d} is given twice" if str(seen[key]) == str(d)
                    else f"{seen[key]} and {d} are the same directory")
            raise ReportError(what, hint="give each directory once; compare different runs")
        seen[key] = d


def write_report(dirs: Sequence[Path], out: Path | None = None, *, embed: bool = False) -> Path:
    """Write the report that fits ``dirs``: a sweep or verify report for one sweep directory, a
    run report for one run directory, a comparison for several run directories (each given
    once: ReportError for a directory given twice)."""
    dirs = [Path(d) for d in dirs]
    _refuse_duplicates(dirs)
    for d in dirs:
        if d.exists() and not d.is_dir():
            raise ReportError(f"{d} is a file, not a run, sweep or verify directory",
                              hint="give the directory of a run, a sweep or a verify")
        if not d.is_dir():
            raise ReportError(f"no such directory: {d}")
        if not (is_sweep_dir(d) or is_run_dir(d)):
            raise ReportError(f"{d} is not a run, sweep or verify directory",
                                hint="a run directory has meta.json; a sweep directory has "
                                     "sweep.json or results.csv; a verify one claims.json")
    if len(dirs) == 1:
        if is_sweep_dir(dirs[0]):
            return write_sweep_report(dirs[0], out, embed=embed)
        return write_run_report(dirs[0], out, embed=embed)
    sweeps = [str(d) for d in dirs if is_sweep_dir(d) and not is_run_dir(d)]
    if sweeps:
        raise ReportError(f"only run directories can be compared; {', '.join(sweeps)} is a sweep",
                            hint="report a sweep on its own: musician report SWEEP_DIR")
    return write_compare_report(dirs, out if out is not None else Path(COMPARE_FILE), embed=embed)
