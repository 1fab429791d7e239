"""``report.html`` of one run directory, and a page comparing several runs side by side.

Everything comes from the run directory's files (``meta.json``, ``config.json``,
``metrics.json``, ``metric_specs.json``, ``notes.json``, ``audio/*.wav``, ``plots/*.png``,
``run.log``); a missing file leaves its section out. A damaged JSON file (not valid JSON, not
UTF-8, not an object), or a finished run without ``metrics.json``, is one warning and a note on
the page where its section would be, so that a damaged run does not read as one without metrics.
The report's own figures (spectrograms, piano roll) are written to ``report/`` inside the run
directory.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from musician.errors import utf8_name
from musician.report.claims import Claim, plugin_claims_file, read_claims
from musician.report.links import Linker, lies_outside, printable_name
from musician.report.notes import NOTES_FILE, note_lists
from musician.rundir import read_json_saying_why

log = logging.getLogger(__name__)

REPORT_FILE = "report.html"
FIGURES_DIR = "report"
LOG_TAIL_LINES = 80
FIRST_AUDIO = ("target", "performance")
"""Audio shown first, in this order; the learner's artifacts follow by name."""
RUN_JSON_FILES = ("meta.json", "metrics.json", "metric_specs.json", "config.json")
"""The JSON files of a run the report reads, in this order."""
SHOWN_INSTEAD = {"meta.json": "the run's plugin, learner, seed and status as unknown",
                 "metrics.json": "no metrics", "metric_specs.json": "no units or descriptions "
                 "of the metrics", "config.json": "no config",
                 NOTES_FILE: "no heard or played notes in the piano roll"}
"""What the page shows in place of each JSON file of a run when that file is damaged."""
JSON_KINDS = {list: "a list", str: "a string", int: "a number", float: "a number",
              bool: "true or false", type(None): "null"}
"""How a warning names a JSON value that is not an object."""


@dataclass
class AudioItem:
    """One audio file of a run with its spectrogram."""

    name: str
    path: Path
    duration_s: float
    spectrogram: Path | None


@dataclass
class MetricRow:
    """One line of the metrics table."""

    name: str
    value: Any
    unit: str
    direction: str
    description: str
    claims: list[tuple[Claim, str]] = field(default_factory=list)


@dataclass
class ConfigRow:
    """One resolved config value and its default."""

    key: str
    value: Any
    default: Any
    changed: bool


@dataclass
class RunView:
    """What a run report shows, read from one run directory."""

    run_dir: Path
    meta: dict[str, Any]
    metrics: dict[str, Any]
    metric_rows: list[MetricRow]
    config_rows: list[ConfigRow]
    audio: list[AudioItem]
    plots: list[Path]
    piano_roll: Path | None
    log_tail: list[str]
    has_claims: bool
    damaged: dict[str, str] = field(default_factory=dict)
    """What is wrong with each damaged JSON file of the run (``{"metrics.json": "is not valid
    JSON (line 1 column 31)"}``): the page says it where the file's section would be."""

    @property
    def learner(self) -> str:
        """The learner that ran (``meta.json``'s ``learner``; ``"default"`` when absent)."""
        return str(self.meta.get("learner") or "default")

    @property
    def status(self) -> str:
        """``finished``, ``failed``, ``running`` or ``interrupted`` (the first word of meta's)."""
        text = str(self.meta.get("status", "unknown"))
        return text.split(":", 1)[0].strip() or "unknown"

    @property
    def error(self) -> str:
        """The run's error line, empty when it did not fail."""
        text = str(self.meta.get("status", ""))
        return text.split(":", 1)[1].strip() if self.status == "failed" and ":" in text else ""

    @property
    def versions(self) -> dict[str, str] | None:
        """``meta.json``'s package versions, or ``None`` (shown as unknown) when they are
        missing or not an object of names."""
        versions = self.meta.get("versions")
        if not isinstance(versions, dict) or not versions:
            return None
        return {str(name): str(version) for name, version in versions.items()}

    @property
    def code(self) -> dict[str, str] | None:
        """``meta.json``'s code fingerprints (:mod:`musician.provenance`), each shortened to its
        first 12 hex digits, or ``None`` when the run recorded none."""
        code = self.meta.get("code")
        if not isinstance(code, dict) or not code:
            return None
        return {str(name): str(sha)[:12] for name, sha in code.items()}

    @property
    def title(self) -> str:
        """A short name of the run: plugin, learner, seed."""
        return f"{self.meta.get('plugin', '?')} · {self.learner} · seed {self.meta.get('seed', '?')}"


def is_run_dir(path: Path) -> bool:
    """True for a directory the runner wrote (it has ``meta.json``)."""
    return (Path(path) / "meta.json").is_file()


def write_run_report(run_dir: Path, out: Path | None = None, *, embed: bool = False,
                     plugin: Any = None) -> Path:
    """Write the report of one run directory; returns its path (``run_dir/report.html``).

    ``plugin`` is the run's :class:`~musician.registry.PluginInfo` when the caller has it (for
    the config defaults and the plugin's ``claims.toml``); otherwise it is looked up in the
    installed plugins by ``meta.json``'s name, and left out when it is not installed. ``embed``
    inlines images and audio as data URIs (one file to mail).
    """
    from musician.report.render import write_page

    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / REPORT_FILE
    view = read_run(run_dir, plugin)
    return write_page("run.html", out, run=view, link=Linker(out.parent, embed),
                      page_title=f"musician run: {view.title}")


def write_compare_report(run_dirs: Sequence[Path], out: Path, *, embed: bool = False) -> Path:
    """Write one page comparing runs side by side: metrics in columns, audio players in rows."""
    from musician.report.render import write_page

    views = [read_run(Path(d), None) for d in run_dirs]
    out = Path(out)
    metric_names = sorted({name for v in views for name in v.metrics})
    audio_names = _ordered({a.name for v in views for a in v.audio})
    units = {row.name: row for v in views for row in v.metric_rows}
    config_keys = sorted({row.key for v in views for row in v.config_rows})
    config = {v.run_dir: {row.key: row.value for row in v.config_rows} for v in views}
    differing = [k for k in config_keys if len({json.dumps(config[v.run_dir].get(k), default=str)
                                                for v in views}) > 1]
    reports = {v.run_dir: v.run_dir / REPORT_FILE for v in views}
    return write_page("compare.html", out, runs=views, metric_names=metric_names,
                      audio_names=audio_names, units=units, differing=differing, config=config,
                      reports=reports, link=Linker(out.parent, embed),
                      page_title=f"musician: {len(views)} runs compared")


def read_run(run_dir: Path, plugin: Any = None) -> RunView:
    """Read a run directory and draw its figures into ``run_dir/report/``; one warning per
    damaged JSON file (:func:`read_run_json`)."""
    damaged: dict[str, str] = {}
    meta, metrics, specs, config = (read_run_json(run_dir, name, damaged)
                                    for name in RUN_JSON_FILES)
    if "metrics.json" not in damaged and _finished_without_metrics(run_dir, meta):
        damaged["metrics.json"] = "is missing, though meta.json says the run finished"
        _warn_damaged(run_dir, "metrics.json", damaged["metrics.json"])
    if plugin is None:
        plugin = _installed_plugin(str(meta.get("plugin", "")))
    defaults = _config_defaults(plugin, meta.get("learner"))
    claims = _claims(plugin)
    figures = run_dir / FIGURES_DIR
    notes = note_lists(read_run_json(run_dir, NOTES_FILE, damaged))
    audio = [_audio_item(p, figures) for p in _audio_files(run_dir / "audio")]
    return RunView(
        run_dir=run_dir, meta=meta, metrics=metrics,
        metric_rows=[_metric_row(k, v, specs.get(k), claims) for k, v in sorted(metrics.items())],
        config_rows=_config_rows(config, defaults), audio=audio,
        plots=_files(run_dir / "plots", "*.png"),
        piano_roll=_piano_roll(meta, notes, figures), log_tail=_log_tail(run_dir / "run.log"),
        has_claims=bool(claims), damaged=damaged)


def read_run_json(run_dir: Path, name: str, damaged: dict[str, str]) -> dict[str, Any]:
    """The JSON object of ``run_dir/name``: ``{}`` when the file is missing (an unfinished run
    has not written it yet), and ``{}`` with a warning and ``damaged[name]`` set to the reason
    when it cannot be read as a JSON object."""
    path = run_dir / name
    if not path.exists() and not path.is_symlink():
        return {}
    data, problem = _json_object(path)
    if problem is not None:
        damaged[name] = problem
        _warn_damaged(run_dir, name, problem)
    return data


def _json_object(path: Path) -> tuple[dict[str, Any], str | None]:
    """``path``'s JSON object and None, or ``{}`` and why it holds none (the end of a sentence:
    ``"is not valid JSON (line 1 column 31)"``)."""
    data, problem = read_json_saying_why(path)
    if problem is not None:
        return {}, problem
    if not isinstance(data, dict):
        return {}, f"holds {JSON_KINDS.get(type(data), 'a value')}, not a JSON object"
    return data, None


def _warn_damaged(run_dir: Path, name: str, problem: str) -> None:
    """The one warning of a damaged file ``name`` of ``run_dir``: what is wrong, what the page
    shows instead."""
    log.warning("%s of %s %s: the page shows %s", name, run_dir, problem, SHOWN_INSTEAD[name])


def _finished_without_metrics(run_dir: Path, meta: Mapping[str, Any]) -> bool:
    """True if meta.json says the run finished but it has no metrics.json (the runner writes
    it before it marks a run finished; an unfinished run has none yet)."""
    status = str(meta.get("status", "")).split(":", 1)[0].strip()
    path = run_dir / "metrics.json"
    return status == "finished" and not path.exists() and not path.is_symlink()


def _installed_plugin(name: str) -> Any:
    if not name:
        return None
    try:
        from musician.registry import PluginRegistry

        return PluginRegistry().get(name)
    except Exception as exc:  # an uninstalled or broken plugin: report without its defaults
        log.info("plugin %r not available for the report (%s)", name, exc)
        return None


def _config_defaults(plugin: Any, learner: Any = None) -> dict[str, Any] | None:
    """The config the run's learner gets when the user sets nothing (the config class's
    defaults under the learner's own settings: ``musician run --keys --learner NAME``), flat;
    the class's defaults if the learner is not the plugin's (any more)."""
    cls = getattr(plugin, "config_class", None)
    if cls is None:
        return None
    try:
        from musician.config import flatten, to_dict
        from musician.runner import resolve_config

        if isinstance(learner, str) and learner in getattr(plugin, "learners", {}):
            return flatten(to_dict(resolve_config(plugin, learner=learner)))
        return flatten(to_dict(cls()))
    except Exception as exc:
        log.info("no config defaults for the report (%s)", exc)
        return None


def _claims(plugin: Any) -> dict[str, list[Claim]]:
    module = getattr(plugin, "module", None)
    by_metric: dict[str, list[Claim]] = {}
    for claim in read_claims(plugin_claims_file(module) if module else None):
        by_metric.setdefault(claim.metric, []).append(claim)
    return by_metric


def _ordered(names: set[str]) -> list[str]:
    return [n for n in FIRST_AUDIO if n in names] + sorted(names - set(FIRST_AUDIO))


def _files(folder: Path, pattern: str) -> list[Path]:
    """The regular files (or links to one inside the run directory, ``folder``'s parent) in
    ``folder`` matching ``pattern``, sorted. Left out, each with one warning: a directory, a
    dangling link or a link loop of that name, a name that is not UTF-8 (no page or audio
    library takes it), and a link to a file outside the run directory (the page, and above all
    one made with ``--embed``, would show or inline whatever file it points at)."""
    if not folder.is_dir():
        return []
    files = []
    for path in sorted(folder.glob(pattern)):
        problem = _file_problem(path, folder.parent)
        if problem is None:
            files.append(path)
        else:
            log.warning("%s %s: left out of the report", printable_name(path), problem)
    return files


def _file_problem(path: Path, run_dir: Path) -> str | None:
    """Why the report leaves file ``path`` of ``run_dir`` out (the end of a sentence), or None."""
    if not utf8_name(path.name):
        return "has a name that is not UTF-8 (rename it)"
    if not path.is_file():
        return "is not a readable file"
    if lies_outside(path, run_dir):
        return f"is a link to {printable_name(path.resolve())}, outside the run directory"
    return None


def _audio_files(folder: Path) -> list[Path]:
    files = {p.stem: p for p in _files(folder, "*.wav")}
    return [files[name] for name in _ordered(set(files))]


def _audio_item(wav: Path, figures: Path) -> AudioItem:
    from musician.report.figures import spectrogram_png

    png = figures / f"spectrogram_{_safe(wav.stem)}.png"
    try:
        if png.is_file() and png.stat().st_mtime >= wav.stat().st_mtime:
            import soundfile as sf

            return AudioItem(wav.stem, wav, float(sf.info(str(wav)).duration), png)
        png, duration = spectrogram_png(wav, png)
        return AudioItem(wav.stem, wav, duration, png)
    except Exception as exc:  # an unreadable file is listed without its spectrogram
        log.warning("no spectrogram of %s: %s", wav.name, exc)
        return AudioItem(wav.stem, wav, 0.0, None)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _direction(spec: Mapping[str, Any] | None) -> str:
    better = (spec or {}).get("higher_is_better")
    return "higher is better" if better is True else "lower is better" if better is False else ""


def _metric_row(name: str, value: Any, spec: Mapping[str, Any] | None,
                claims: Mapping[str, list[Claim]]) -> MetricRow:
    spec = spec if isinstance(spec, Mapping) else {}
    metrics = {name: value}
    return MetricRow(name, value, str(spec.get("unit", "")), _direction(spec),
                     str(spec.get("description", "")),
                     [(c, c.judge(metrics)) for c in claims.get(name, [])])


def _config_rows(config: Mapping[str, Any], defaults: Mapping[str, Any] | None) -> list[ConfigRow]:
    from musician.config import flatten

    flat = flatten(config)
    rows = []
    for key in sorted(flat):
        default = defaults.get(key) if defaults is not None else None
        changed = defaults is not None and (key not in defaults or defaults[key] != flat[key])
        rows.append(ConfigRow(key, flat[key], default, changed))
    return rows


def _piano_roll(meta: Mapping[str, Any], notes: Mapping[str, list[dict]],
                figures: Path) -> Path | None:
    """The piano roll of the run's score and of ``notes`` (:func:`note_lists`), drawn into
    ``figures``; None when no lane holds a pitched note or it cannot be drawn."""
    from musician.report.figures import piano_roll_png

    lanes: dict[str, list[dict]] = {}
    score_path = Path(str(meta.get("score") or ""))
    if meta.get("score") and score_path.is_file():
        try:
            from dataclasses import asdict

            from musician.audio_io import read_score

            lanes["score"] = [asdict(n) for n in read_score(score_path)]
        except Exception as exc:  # the run's own error already says it: no second line then
            level = logging.DEBUG if _failed_on(meta, str(meta["score"])) else logging.WARNING
            log.log(level, "the score %s could not be read for the piano roll: %s", score_path, exc)
    if notes["target"]:
        lanes["heard"] = notes["target"]
    if notes["performance"]:
        lanes["played"] = notes["performance"]
    if not any(n.get("pitch") is not None for notes in lanes.values() for n in notes):
        return None
    try:
        return piano_roll_png(lanes, figures / "piano_roll.png")
    except Exception as exc:
        log.warning("no piano roll: %s", exc)
        return None


def _failed_on(meta: Mapping[str, Any], path: str) -> bool:
    """True if the run failed on input ``path`` (meta's status is a failure naming it, as the
    run was given it)."""
    status = str(meta.get("status", ""))
    return status.startswith("failed") and (path in status or str(Path(path)) in status)


def _log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> list[str]:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return []
    return text.splitlines()[-lines:]
