"""The papers' claims, checkable: ``claims.toml``, verdicts, and ``musician verify``'s sweep.

A plugin ships ``claims.toml`` next to its ``plugin.py``::

    [sweep]                      # what every verify cell runs
    seeds = 5                    # default of --seeds
    set = { babbling_s = 60 }    # config overrides of every cell (optional)
    learners = ["random"]        # learners to run besides those the claims name (optional)

    [[claims]]
    id = "onset_timing"
    paper = "the robot's notes are within 60 ms of the target's"     # the paper's words
    paper_figure = "Fig. 6: 130-260 ms for the paper's robot"         # the paper's figure
    where = "Results, Fig. 6"
    metric = "onset_time_diff_ms"
    test = "onset_time_diff_ms <= 60"      # a threshold: METRIC OP NUMBER
    learner = "play_by_ear"                # optional: whose runs (default learner)

    [[claims]]
    id = "avpe_beats_random"
    metric = "iou_at_70"
    test = "avpe > random"                 # a comparison of two learners on `metric`
    ...
    # or a comparison of two metrics of one learner's runs: "iou_at_70 > iou_at_70_random"

A key other than these (``seed`` for ``seeds``, ``learnr`` for ``learner``) is refused with the
nearest keys, and ``musician verify`` refuses a claim on a metric the plugin's runs never report
(:func:`reportable_metrics`: its evaluator's ``metric_specs`` and the core's common melody
metrics) before any cell runs.

Verdicts (95 % level, seeds 0..n-1, :mod:`musician.stats`):

* a threshold **holds** when the whole t confidence interval of the mean lies on the claimed side
  of the number, **fails** when it lies wholly on the other side, and is **inconclusive**
  otherwise (or with fewer than two finished seeds);
* a comparison ``A > B`` (``<``, ``>=``, ``<=``) pairs the seeds finished by both and **holds**
  when the one-sided exact Wilcoxon signed-rank test in the claimed direction gives p < 0.05,
  **fails** when the one-sided test in the opposite direction does, and is **inconclusive**
  otherwise. One-sided, because a claim has a direction: with 5 seeds the two-sided test can
  never reach p < 0.05 (its minimum is 0.0625), the one-sided one reaches 0.03125 when all 5
  differences agree. The reported ``p_value`` is that of the claimed direction.
"""

from __future__ import annotations

import difflib
import logging
import math
import operator
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Collection, Iterable, Mapping

from musician import stats
from musician.config import plain_number
from musician.errors import ConfigError, exception_line, file_problem, shorten

log = logging.getLogger(__name__)

CLAIMS_FILE = "claims.toml"
FILE_KEYS = ("sweep", "claims")
"""The top-level keys of a claims file: a ``[sweep]`` table and ``[[claims]]`` tables."""
SWEEP_KEYS = ("seeds", "set", "learners")
"""The keys of ``[sweep]``."""
CLAIM_KEYS = ("id", "paper", "paper_figure", "where", "metric", "test", "learner")
"""The keys of a ``[[claims]]`` table."""
LISTED_METRICS = 20
"""An unknown metric with no near name lists at most this many of the plugin's metrics."""
OPERATORS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt}
TEST_PATTERN = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(>=|<=|>|<)\s*(\S+)\s*$")
NAME_PATTERN = re.compile(r"[A-Za-z_][\w.]*")
"""A metric or learner name on a test's right-hand side (its left-hand side's pattern)."""
DEFAULT_SEEDS = 5


@dataclass(frozen=True)
class Claim:
    """One claim of a paper, in a form a sweep can test."""

    id: str
    paper: str
    paper_figure: str
    where: str
    metric: str
    test: str
    kind: str
    """``threshold`` or ``comparison``."""
    left: str
    op: str
    right: str
    """Threshold: metric, op, number. Comparison: learner or metric names on either side."""
    learner: str | None = None
    """The learner whose runs a threshold or a metric comparison reads (None: the default)."""

    @property
    def threshold(self) -> float:
        """The number of a threshold claim."""
        return float(self.right)


@dataclass
class ClaimsFile:
    """A plugin's claims and the sweep they need."""

    claims: list[Claim]
    seeds: int = DEFAULT_SEEDS
    sets: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    extra_learners: list[str] = field(default_factory=list)
    """``[sweep] learners``: learners to run besides those the claims read (baselines whose
    comparisons.csv rows are worth having)."""

    def learners(self, known: list[str], default: str) -> list[str]:
        """Every learner the claims read (and ``extra_learners``), the default first, in
        ``known``'s order."""
        wanted = {default, *self.extra_learners}
        for c in self.claims:
            if c.kind == "comparison" and c.left in known:
                wanted.update((c.left, c.right))
            else:
                wanted.add(c.learner or default)
        return [default] + [name for name in known if name in wanted and name != default]


def nearest(name: str, known: Iterable[str]) -> list[str]:
    """The names of ``known`` closest to ``name`` (at most three, closest first), as an
    unknown config key's error names them."""
    return difflib.get_close_matches(name, list(known), n=3, cutoff=0.6)


def check_keys(table: Mapping[str, Any], known: tuple[str, ...], where: str) -> None:
    """ConfigError if ``table`` holds a key not in ``known`` (a misspelt key would be ignored):
    ``WHERE has no key 'seed' (the nearest: seeds)``, every unknown key of the table named."""
    unknown = [key for key in table if key not in known]
    if not unknown:
        return
    parts = []
    for key in unknown:
        near = nearest(key, known)
        told = f"the nearest: {', '.join(near)}" if near else f"keys: {', '.join(known)}"
        parts.append(f"no key {_shown(key)} ({told})")
    raise ConfigError(f"{where} has {', '.join(parts)}",
                      hint="the README's `musician verify` section shows a claims file")


def parse_claim(entry: Mapping[str, Any], learners: list[str], source: str) -> Claim:
    """One ``[[claims]]`` table; ConfigError naming the claim if malformed or if it holds a key
    a claim has not (:data:`CLAIM_KEYS`)."""
    cid = str(entry.get("id", "")).strip()
    where = f"{source}: claim {cid or '?'}"
    check_keys(entry, CLAIM_KEYS, where)
    for key in ("id", "metric", "test"):
        if not str(entry.get(key, "")).strip():
            raise ConfigError(f"{where} has no {key!r}")
    match = TEST_PATTERN.match(str(entry["test"]))
    if not match:
        _refuse_number_on_the_left(str(entry["test"]), where)
        raise ConfigError(f"{where}: test {entry['test']!r} is not 'A OP B' with OP one of "
                          ">=, <=, >, <")
    left, op, right = match.groups()
    if left == right:
        raise ConfigError(f"{where}: test {_shown(entry['test'])} compares {left!r} with "
                          "itself (its verdict could only be inconclusive)",
                          hint="compare two learners, two metrics, or a metric with a number")
    metric = str(entry["metric"])
    learner = entry.get("learner")
    if learner is not None and learner not in learners:
        raise ConfigError(f"{where}: no learner named {learner!r} (learners: {', '.join(learners)})")
    if _is_number(right):
        kind = "threshold"
        if left != metric:
            raise ConfigError(f"{where}: a threshold test must be on its metric {metric!r}, "
                              f"got {left!r}")
        if not math.isfinite(float(right)):
            raise ConfigError(f"{where}: the threshold of test {entry['test']!r} must be a finite "
                              f"number, got {right!r}")
    else:
        kind = "comparison"
        if not NAME_PATTERN.fullmatch(right):
            raise ConfigError(f"{where}: {right!r} in test {_shown(entry['test'])} is neither a "
                              f"number nor a metric or learner name",
                              hint=f"write a plain number, e.g. {left} {op} 0.5")
        if (left in learners) != (right in learners):
            raise ConfigError(f"{where}: compare two learners or two metrics, got {left!r} "
                              f"and {right!r} (learners: {', '.join(learners)})")
    return Claim(cid, str(entry.get("paper", "")), str(entry.get("paper_figure", "")),
                 str(entry.get("where", "")), metric, str(entry["test"]).strip(), kind, left, op,
                 right, learner)


FLIPPED = {">=": "<=", "<=": ">=", ">": "<", "<": ">"}
"""Each operator with its sides swapped (``0.5 < x`` is ``x > 0.5``)."""


def _refuse_number_on_the_left(test: str, where: str) -> None:
    """ConfigError for a threshold test written with its number on the left (``0.5 <
    note_accuracy``), showing it written the other way; nothing for any other test."""
    match = re.fullmatch(r"\s*(\S+?)\s*(>=|<=|>|<)\s*([A-Za-z_][\w.]*)\s*", test)
    if match and _is_number(match.group(1)):
        number, op, name = match.groups()
        raise ConfigError(f"{where}: test {_shown(test)} has its number on the left; write the "
                          f"metric on the left", hint=f"test = \"{name} {FLIPPED[op]} {number}\"")


def _is_number(text: str) -> bool:
    """True if ``text`` reads as a float (a threshold), ``nan`` and ``inf`` included, written as
    a config value is (ASCII digits, no ``_``)."""
    if not plain_number(text):
        return False
    try:
        float(text)
    except ValueError:
        return False
    return True


def _shown(value: Any, limit: int = 40) -> str:
    """``value``'s repr, cut to ``limit`` characters (an error line stays short)."""
    return shorten(repr(value), limit)


def read_claims_text(path: Path) -> str:
    """The text of the claims file ``path``; ConfigError if it is missing, a directory, or not
    UTF-8."""
    shown = repr(str(path))
    hint = "give a claims.toml file (UTF-8 TOML)"
    problem = file_problem(path)
    if problem:
        raise ConfigError(f"claims file {shown} {problem}", hint=hint)
    try:
        return path.read_text(encoding="utf-8-sig")  # a byte-order mark (Notepad's) is no error
    except UnicodeDecodeError as exc:
        raise ConfigError(f"claims file {shown} is not UTF-8 text (byte {exc.start} is "
                          f"{exc.object[exc.start:exc.start + 1]!r})", hint=hint) from None
    except OSError as exc:
        raise ConfigError(f"cannot read claims file {shown}: "
                          f"{exc.strerror or exception_line(exc)}", hint=hint) from None


def _sweep_table(data: Mapping[str, Any], source: str) -> Mapping[str, Any]:
    """``[sweep]`` (empty if absent); ConfigError if it is not a table."""
    sweep = data.get("sweep", {})
    if not isinstance(sweep, dict):
        raise ConfigError(f"{source}: 'sweep' must be a [sweep] table, got {_shown(sweep)}",
                          hint="write [sweep] on a line of its own, its keys below it")
    return sweep


def _claim_tables(data: Mapping[str, Any], source: str) -> list[Mapping[str, Any]]:
    """The ``[[claims]]`` tables; ConfigError if ``claims`` is not a list of tables."""
    entries = data.get("claims", [])
    hint = "declare each claim as a [[claims]] table"
    if not isinstance(entries, list):
        raise ConfigError(f"{source}: 'claims' must be [[claims]] tables, got {_shown(entries)}",
                          hint=hint)
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ConfigError(f"{source}: claims[{i}] must be a [[claims]] table, got "
                              f"{_shown(entry)}", hint=hint)
    return entries


def _seed_count(sweep: Mapping[str, Any], source: str) -> int:
    """``[sweep] seeds``: a count of seeds in [1, MAX_SEEDS] (default :data:`DEFAULT_SEEDS`)."""
    from musician.sweep import MAX_SEEDS

    seeds = sweep.get("seeds", DEFAULT_SEEDS)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
        raise ConfigError(f"{source}: [sweep] seeds must be a count of seeds, an integer in "
                          f"[1, {MAX_SEEDS}], got {_shown(seeds)}",
                          hint="seeds = 5 runs seeds 0-4; verify --seeds picks others")
    return seeds


def _set_table(sweep: Mapping[str, Any], source: str) -> dict[str, Any]:
    """``[sweep] set``: a table of config overrides (empty if absent)."""
    sets = sweep.get("set", {})
    if not isinstance(sets, dict):
        raise ConfigError(f"{source}: [sweep] set must be a table of config overrides, got "
                          f"{_shown(sets)}", hint="write set = { key = value }")
    return dict(sets)


def _extra_learners(sweep: Mapping[str, Any], learners: list[str], source: str) -> list[str]:
    """``[sweep] learners``: a list of the plugin's learner names (empty if absent)."""
    extra = sweep.get("learners", [])
    if not isinstance(extra, list) or not all(isinstance(name, str) for name in extra):
        raise ConfigError(f"{source}: [sweep] learners must be a list of learner names, got "
                          f"{_shown(extra)}", hint='write learners = ["name", ...]')
    unknown = [name for name in extra if name not in learners]
    if unknown:
        raise ConfigError(f"{source}: [sweep] learners names no learner {unknown[0]!r} (learners: "
                          f"{', '.join(learners)})")
    return extra


def read_claims(path: Path, learners: list[str]) -> ClaimsFile:
    """Read and check a ``claims.toml``; ConfigError naming the file and the field if malformed."""
    path = Path(path)
    try:
        data = tomllib.loads(read_claims_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"cannot read claims file {str(path)!r}: {exc}",
                          hint="fix the TOML there (the README's `musician verify` section shows "
                               "a claims file)") from None
    source = str(path)
    check_keys(data, FILE_KEYS, source)
    sweep = _sweep_table(data, source)
    check_keys(sweep, SWEEP_KEYS, f"{source}: [sweep]")
    claims = [parse_claim(entry, learners, source) for entry in _claim_tables(data, source)]
    if not claims:
        raise ConfigError(f"{path} declares no [[claims]]")
    ids = [c.id for c in claims]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{path}: claim ids must be unique")
    return ClaimsFile(claims, _seed_count(sweep, source), _set_table(sweep, source), source,
                      _extra_learners(sweep, learners, source))


def plugin_claims_path(info: Any) -> Path:
    """``claims.toml`` of a plugin's package (next to the module its entry point names)."""
    import importlib.util

    module = info.module.split(":")[0]
    package = module.rsplit(".", 1)[0] if "." in module else module
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        origin = importlib.util.find_spec(module)
        folder = Path(origin.origin).parent if origin and origin.origin else Path(".")
    else:
        folder = Path(list(spec.submodule_search_locations)[0])
    return folder / CLAIMS_FILE


# ---- the metrics a run reports ------------------------------------------------------------------


def reportable_metrics(info: Any, configs: Iterable[Any]) -> set[str] | None:
    """Every metric name a run of plugin ``info`` with one of ``configs`` can report: its
    evaluator's ``metric_specs`` (which document every metric it returns), and where the core
    adds its common melody metrics (``info.melody_metrics``) those and ``plugin_<name>`` for a
    plugin metric of a common name (:func:`musician.melody_fit.merge_metrics`). None if they
    cannot be listed for certain (an evaluator that cannot be built, or that documents no
    metric)."""
    from musician.melody import MELODY_METRIC_SPECS
    from musician.melody_fit import PLUGIN_PREFIX

    names: set[str] = set()
    for config in configs:
        documented = evaluator_metrics(info, config)
        if not documented:
            return None
        names |= documented
    if not names:
        return None
    if getattr(info, "melody_metrics", True):
        common = set(MELODY_METRIC_SPECS)
        names |= {PLUGIN_PREFIX + name for name in names & common} | common
    return names


def evaluator_metrics(info: Any, config: Any) -> set[str] | None:
    """The names of the metrics the evaluator of ``info`` built with ``config`` documents; None
    (with a warning) if it cannot be built or asked."""
    try:
        instrument = info.component("instrument")(config)
    except Exception as exc:  # a plugin's own error: its runs will say it in their words
        _cannot_list(info, exc)
        return None
    try:
        return set(info.component("evaluator")(config, instrument).metric_specs)
    except Exception as exc:
        _cannot_list(info, exc)
        return None
    finally:
        try:
            instrument.close()
        except Exception as exc:
            log.debug("closing the instrument of %s: %s", info.name, exc)


def _cannot_list(info: Any, exc: BaseException) -> None:
    """The one warning that the metrics of ``info`` could not be listed (so none is checked)."""
    log.warning("cannot list the metrics of plugin %s (%s: %s): the claims' metric names are "
                "checked only once the runs report them", info.name, type(exc).__name__,
                exception_line(exc, 120))


def claim_metrics(claim: Claim, learners: Collection[str]) -> list[str]:
    """The metric names ``claim`` reads: its ``metric``, and both sides of a comparison of two
    metrics (a comparison of two ``learners`` reads its ``metric`` only)."""
    names = [claim.metric]
    if claim.kind == "comparison" and claim.left not in learners:
        names += [claim.left, claim.right]
    return list(dict.fromkeys(names))


def check_metrics(claims: ClaimsFile, known: Collection[str], learners: Collection[str],
                  plugin: str) -> None:
    """ConfigError naming the file, the claim and the metric if a claim reads a metric not in
    ``known`` (the plugin's runs never report it: the sweep would run for nothing), with the
    nearest known names."""
    for claim in claims.claims:
        for name in claim_metrics(claim, learners):
            if name not in known:
                raise ConfigError(f"{claims.source}: claim {claim.id} names metric "
                                  f"{_shown(name)}, which plugin {plugin!r} does not report "
                                  f"({_known_text(name, known)})",
                                  hint="a run's metric_specs.json lists every metric it reports")


def _known_text(name: str, known: Collection[str]) -> str:
    """What an unknown-metric error says of the known names: the nearest, else the first
    :data:`LISTED_METRICS` of them."""
    near = nearest(name, sorted(known))
    if near:
        return f"the nearest: {', '.join(near)}"
    listed = sorted(known)
    more = f", ... ({len(listed)} in all)" if len(listed) > LISTED_METRICS else ""
    return f"it reports {', '.join(listed[:LISTED_METRICS])}{more}"


# ---- verdicts -----------------------------------------------------------------------------------


def _fmt(x: float | None) -> str:
    return "?" if x is None else f"{x:.3g}"


def threshold_verdict(values: list[float], op: str, threshold: float) -> dict[str, Any]:
    """Mean, 95 % interval and verdict of ``mean OP threshold`` over ``values`` (one per seed)."""
    s = stats.summarise(values)
    entry: dict[str, Any] = {"mean": s.mean, "ci_low": s.ci_low, "ci_high": s.ci_high, "n": s.n,
                             "p_value": None}
    if s.n == 0:
        return {**entry, "ours": "no finished runs (n=0)", "status": "inconclusive"}
    half = (s.ci_high - s.ci_low) / 2 if s.ci_low is not None else None
    entry["ours"] = (f"{_fmt(s.mean)} ± {_fmt(half)} (n={s.n})" if half is not None
                     else f"{_fmt(s.mean)} (n={s.n}, no interval)")
    if s.ci_low is None:
        return {**entry, "status": "inconclusive"}
    compare = OPERATORS[op]
    if op in (">=", ">"):
        holds, fails = compare(s.ci_low, threshold), not compare(s.ci_high, threshold)
    else:
        holds, fails = compare(s.ci_high, threshold), not compare(s.ci_low, threshold)
    return {**entry, "status": "holds" if holds else "fails" if fails else "inconclusive"}


def comparison_verdict(a: list[float], b: list[float], op: str) -> dict[str, Any]:
    """Paired ``a - b`` (same seeds, same order) against the claimed direction ``a OP b``."""
    diff = stats.paired_difference(a, b)
    entry: dict[str, Any] = {"mean": diff.mean_diff, "ci_low": diff.ci_low,
                             "ci_high": diff.ci_high, "n": diff.n}
    if diff.n == 0:
        return {**entry, "p_value": None, "ours": "no paired runs (n=0)", "status": "inconclusive"}
    claimed, opposite = ("greater", "less") if op in (">", ">=") else ("less", "greater")
    d = [x - y for x, y in zip(a, b)]
    p = stats.wilcoxon_p(d, claimed)
    p_wrong = stats.wilcoxon_p(d, opposite)
    half = (diff.ci_high - diff.ci_low) / 2 if diff.ci_low is not None else None
    entry["p_value"] = p
    entry["ours"] = (f"diff {diff.mean_diff:+.3g}" + (f" ± {_fmt(half)}" if half is not None else "")
                     + f" (n={diff.n}, p={_fmt(p)})")
    if p is not None and p < stats.ALPHA:
        status = "holds"
    elif p_wrong is not None and p_wrong < stats.ALPHA:
        status = "fails"
    else:
        status = "inconclusive"
    return {**entry, "status": status}


def judge(claim: Claim, runs: Mapping[str, Mapping[int, Mapping[str, float]]],
          default_learner: str) -> dict[str, Any]:
    """The claims.json entry of ``claim`` given ``runs[learner][seed][metric]`` (finished runs
    only)."""
    base = {"id": claim.id, "paper": claim.paper, "paper_figure": claim.paper_figure,
            "where": claim.where, "metric": claim.metric, "test": claim.test, "kind": claim.kind}
    learner = claim.learner or default_learner
    if claim.kind == "threshold":
        mine = runs.get(learner, {})
        values = [m[claim.metric] for _, m in sorted(mine.items()) if claim.metric in m]
        return _unreported({**base, **threshold_verdict(values, claim.op, claim.threshold)},
                           list(mine.values()), [claim.metric])
    if claim.left in runs or claim.right in runs:  # two learners on one metric
        left, right = runs.get(claim.left, {}), runs.get(claim.right, {})
        seeds = sorted(s for s in set(left) & set(right)
                       if claim.metric in left[s] and claim.metric in right[s])
        a = [left[s][claim.metric] for s in seeds]
        b = [right[s][claim.metric] for s in seeds]
        finished, names = [*left.values(), *right.values()], [claim.metric]
    else:  # two metrics of one learner's runs
        mine = runs.get(learner, {})
        seeds = sorted(s for s, m in mine.items() if claim.left in m and claim.right in m)
        a = [mine[s][claim.left] for s in seeds]
        b = [mine[s][claim.right] for s in seeds]
        finished, names = list(mine.values()), [claim.left, claim.right]
    return _unreported({**base, **comparison_verdict(a, b, claim.op)}, finished, names)


def _unreported(entry: dict[str, Any], finished: list[Mapping[str, float]],
                metrics: list[str]) -> dict[str, Any]:
    """``entry`` of a claim judged on no run, saying why when runs finished but none reports one
    of ``metrics`` (a misspelt metric name reads as "no finished runs" otherwise)."""
    if entry.get("n") or not finished:
        return entry
    missing = [m for m in metrics if not any(m in run for run in finished)]
    if not missing:
        return entry
    known = sorted({k for run in finished for k in run})
    shown = ", ".join(known[:8]) + (", ..." if len(known) > 8 else "")
    return {**entry, "ours": f"no finished run reports {', '.join(repr(m) for m in missing)} "
                             f"({len(finished)} runs finished; they report {shown})"}


def finished_runs(rows: list[Any]) -> dict[str, dict[int, dict[str, float]]]:
    """``{learner: {seed: metrics}}`` of the finished rows of a sweep (one condition)."""
    out: dict[str, dict[int, dict[str, float]]] = {}
    for row in rows:
        if row.status == "finished":
            out.setdefault(row.cell.learner, {})[row.cell.seed] = dict(row.metrics)
    return out
