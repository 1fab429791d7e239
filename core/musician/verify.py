"""``musician verify``: run the sweep a plugin's claims need and judge every claim.

The sweep directory gets, besides the sweep's files, ``claims.json``:
``{"plugin": str, "claims": [{"id", "paper", "paper_figure", "where", "metric", "test", "kind",
"ours", "mean", "ci_low", "ci_high", "n", "p_value", "status"}, ...]}`` (see
:mod:`musician.claims` for the verdict rules).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from musician.claims import (
    ClaimsFile, check_metrics, finished_runs, judge, plugin_claims_path, read_claims,
    reportable_metrics,
)
from musician.errors import ConfigError, MusicianError, PluginError
from musician.sweep import SweepSpec


@dataclass
class Verification:
    """The claims file, the sweep's outcome and one claims.json entry per claim."""

    claims: ClaimsFile
    outcome: Any
    entries: list[dict[str, Any]]

    @property
    def all_hold(self) -> bool:
        """True if every claim holds."""
        return all(e["status"] == "holds" for e in self.entries)


def _set_string(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def verify_seeds(text: str | int | None, default: int) -> list[int]:
    """``--seeds`` of ``musician verify``: a count ``N`` (seeds 0..N-1, ASCII digits), or seeds
    as ``musician sweep`` takes them (``0-4``, ``0,2,5``); None gives seeds 0..default-1. At most
    :data:`~musician.sweep.MAX_SEEDS` seeds, counted before they are listed."""
    from musician.sweep import check_seed_count, parse_seeds, seed_value

    if text is None:
        text = default
    if isinstance(text, int):
        n = text
    elif re.fullmatch(r"[0-9]+", str(text).strip()):
        n = seed_value(str(text).strip(), "--seeds (a count)")
    else:
        return parse_seeds(str(text))
    if n < 1:
        raise ConfigError(f"--seeds must be at least 1, got {n}")
    check_seed_count(n, f"--seeds {n}")
    return list(range(n))


def verify_spec(plugin: str, info: Any, claims: ClaimsFile,
                seeds: str | int | None) -> SweepSpec:
    """The sweep the claims need: their learners, the seeds (see :func:`verify_seeds`), the
    claims' overrides (scalar ones as one-valued grid keys, so that they name the cells)."""
    seed_list = verify_seeds(seeds, claims.seeds)
    scalars = {k: [_set_string(v)] for k, v in claims.sets.items()
               if isinstance(v, (bool, int, float, str))}
    others = {k: v for k, v in claims.sets.items() if k not in scalars}
    return SweepSpec(plugin, claims.learners(list(info.learners), info.default_learner),
                     seed_list, scalars, [""], others)


def claims_file(plugin: str, info: Any, claims_path: Path | None) -> Path:
    """The user's ``--claims`` file (checked when read), or the plugin's own; PluginError if the
    plugin ships none."""
    if claims_path is not None:
        return Path(claims_path)
    path = plugin_claims_path(info)
    if not path.is_file():
        raise PluginError(f"plugin {plugin!r} ships no claims file ({path})",
                          hint="write a claims.toml next to its plugin.py, or pass --claims FILE")
    return path


def check_claimed_metrics(plugin: str, info: Any, claims: ClaimsFile, spec: SweepSpec) -> None:
    """ConfigError if a claim reads a metric that no run of the sweep ``spec`` can report (before
    any cell runs). The names are those the evaluator documents under each cell's config; where
    those configs or names cannot be had, nothing is checked here (the sweep refuses a bad
    override in its own words; a claim's ``ours`` names a metric no finished run reports)."""
    from musician.sweep import cell_configs

    try:
        configs = list(cell_configs(spec, info).values())
    except MusicianError:
        return
    known = reportable_metrics(info, configs)
    if known is not None:
        check_metrics(claims, known, list(info.learners), plugin)


def verify(plugin: str, out_dir: Path, run_sweep: Callable[[SweepSpec, Path], Any],
           seeds: str | int | None = None, claims_path: Path | None = None,
           registry: Any = None) -> Verification:
    """Read the plugin's claims (and check that the plugin reports every metric they read), run
    their sweep with ``run_sweep(spec, out_dir)``, judge each claim and write
    ``out_dir/claims.json``."""
    from musician.registry import PluginRegistry
    from musician.runner import write_json
    from musician.sweep_results import collect_rows, write_sweep_page

    registry = registry or PluginRegistry()
    info = registry.get(plugin)
    claims = read_claims(claims_file(plugin, info, claims_path), list(info.learners))
    spec = verify_spec(plugin, info, claims, seeds)
    check_claimed_metrics(plugin, info, claims, spec)
    outcome = run_sweep(spec, out_dir)
    runs = finished_runs(collect_rows(outcome))
    entries = [judge(c, runs, info.default_learner) for c in claims.claims]
    write_json(out_dir / "claims.json", {"plugin": plugin, "claims": entries})
    write_sweep_page(out_dir)  # again, now with the claims table
    return Verification(claims, outcome, entries)


def claims_table(entries: list[dict[str, Any]]) -> Any:
    """A rich table: claim, paper's figure, test, ours, verdict. The claims' own text is shown as
    written (a citation such as "[12]" is not rich markup)."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(show_lines=False)
    for column in ("claim", "paper", "test", "ours (mean ± 95 % CI)", "status"):
        table.add_column(column)
    colours = {"holds": "green", "fails": "red", "inconclusive": "yellow"}
    for e in entries:
        table.add_row(*(escape(str(e[k])) for k in ("id", "paper_figure", "test", "ours")),
                      f"[{colours[e['status']]}]{e['status']}[/]")
    return table


def claims_markdown(entries: list[dict[str, Any]]) -> str:
    """The claims as a Markdown table (for a README)."""
    lines = ["| claim | paper | test | ours (mean ± 95 % CI, n) | status |", "|---|---|---|---|---|"]
    for e in entries:
        lines.append(f"| {e['id']} | {e['paper_figure']} | `{e['test']}` | {e['ours']} | "
                     f"{e['status']} |")
    return "\n".join(lines)


def load_claims_json(path: Path) -> list[dict[str, Any]]:
    """The entries of a claims.json."""
    return list(json.loads(Path(path).read_text(encoding="utf-8"))["claims"])
