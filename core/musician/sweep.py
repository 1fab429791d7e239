"""``musician sweep``: a Cartesian grid of runs (learners x overrides x targets x seeds) on Ray.

Each cell of the grid is one Ray task that calls the ordinary runner (:func:`musician.runner.run`)
and writes an ordinary run directory under ``DIR/cells/<cell_id>/``. By default the sweep starts
an embedded local Ray (``ray.init(num_cpus=workers)``, its temporary files in a fresh directory of
the system temp directory, removed with every Ray process when the sweep ends); ``address``
connects to an existing cluster instead (``auto`` or ``host:port``, started by the user with
``ray start --head`` and ``ray start --address=...`` on other machines, each with musician and the
plugins installed). A plugin declares how many cores one run keeps busy
(``registrar.cpus_per_run``: a number, or a function of the run's config and learner); each task
asks Ray for that many (:func:`cell_cpus`), so cells whose runs use several processes do not
share cores.

A failing cell is recorded with its one-line error and does not stop the others; Ctrl-C cancels
the outstanding tasks and keeps the finished cells; running the same sweep again skips finished
cells (``meta.json`` status ``finished`` with a ``metrics.json``) and reruns the others. When every
cell is finished, Ray is not started at all. The result files are described in
:mod:`musician.sweep_results`.
"""

from __future__ import annotations

import datetime as dt
import itertools
import logging
import os
import re
import secrets
import shutil
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from musician.errors import (AudioInputError, ConfigError, MusicianError, Terminated,
                             exception_line, file_problem, shorten)
from musician.rundir import meta_value, read_json, read_json_object

log = logging.getLogger(__name__)

OBJECT_STORE_BYTES = 128 * 1024 ** 2
"""Shared memory of the embedded Ray's object store (cells return small dicts only)."""


# ---- the grid --------------------------------------------------------------------------------


MAX_SEEDS = 10_000
"""The most seeds one sweep (or verify) takes: more is a typo, not an experiment."""

SEED_PART = re.compile(r"([0-9]+)(?:-([0-9]+))?")
"""One part of ``--seeds``: a number or a range, ASCII digits only."""


def _shown(text: str, limit: int = 40) -> str:
    """``text`` quoted, cut to ``limit`` characters (an error line stays short)."""
    return shorten(repr(text), limit)


def seed_value(digits: str, what: str = "each seed of --seeds") -> int:
    """The seed ``digits`` (ASCII digits) names; ConfigError outside [0, 2^63), as ``run --seed``.

    A number too long to be a seed is refused from its length, before ``int`` reads it."""
    from musician.domains import SEED_LIMIT, check_seed

    if len(digits.lstrip("0")) > len(str(SEED_LIMIT)):
        raise ConfigError(f"{what} must be an integer in [0, 2^63), got {digits[:30]}... "
                          f"({len(digits)} digits)")
    return check_seed(int(digits), what)


def check_seed_count(count: int, what: str) -> None:
    """ConfigError if ``count`` seeds are more than :data:`MAX_SEEDS`."""
    if count > MAX_SEEDS:
        raise ConfigError(f"{what} names {count} seeds; a sweep takes at most {MAX_SEEDS}",
                          hint="give fewer seeds (0-4 is five)")


def _seed_ranges(text: str) -> list[tuple[int, int]]:
    """The ``(low, high)`` ranges of ``--seeds`` text, each bound checked; ConfigError if
    malformed."""
    ranges = []
    for part in (p.strip() for p in str(text).split(",")):
        match = SEED_PART.fullmatch(part)
        if not match:
            raise ConfigError(f"--seeds expects ranges and numbers like 0-4 or 0,2,5 (digits "
                              f"0-9), got {_shown(str(text))}")
        low = seed_value(match.group(1))
        high = seed_value(match.group(2)) if match.group(2) is not None else low
        if high < low:
            raise ConfigError(f"--seeds range {_shown(part)} runs backwards")
        ranges.append((low, high))
    return ranges


def _distinct_count(ranges: list[tuple[int, int]]) -> int:
    """How many distinct integers the inclusive ``ranges`` hold (without listing them)."""
    count, reached = 0, -1
    for low, high in sorted(ranges):
        if high > reached:
            count += high - max(low, reached + 1) + 1
            reached = high
    return count


def parse_seeds(text: str) -> list[int]:
    """``"0-4"``, ``"0,2,5"`` or ``"0-2,7"`` to a sorted list of distinct seeds, each in
    [0, 2^63), at most :data:`MAX_SEEDS` of them (counted before the list is built)."""
    ranges = _seed_ranges(text)
    check_seed_count(_distinct_count(ranges), f"--seeds {_shown(str(text))}")
    seeds: set[int] = set()
    for low, high in ranges:
        seeds.update(range(low, high + 1))
    return sorted(seeds)


def split_values(text: str, keep_empty: bool = False) -> list[str]:
    """Comma-separated values, commas inside brackets kept (``[a,b],[c]`` is two values); empty
    ones dropped unless ``keep_empty``."""
    values, depth, current = [], 0, ""
    for char in text:
        if char in "[(":
            depth += 1
        elif char in "])":
            depth -= 1
        if char == "," and depth == 0:
            values.append(current.strip())
            current = ""
        else:
            current += char
    values.append(current.strip())
    return values if keep_empty else [v for v in values if v != ""]


def parse_grid_sets(items: Sequence[str]) -> dict[str, list[str]]:
    """``["babbling_s=30,60", "legato=true"]`` to ``{"babbling_s": ["30", "60"], ...}``."""
    out: dict[str, list[str]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set expects key=value[,value...], got {item!r}")
        values = split_values(value)
        if not values:
            raise ConfigError(f"--set {key} has no values")
        given = split_values(value, keep_empty=True)
        if "" in given:  # "8,,9": a value left out by mistake, not two values
            raise ConfigError(f"--set {key}: value {given.index('') + 1} of {value.strip()!r} is "
                              "empty", hint=f"--set {key}={','.join(values)}")
        if key in out:  # the last would silently replace the first
            raise ConfigError(f"--set {key} is given twice", hint=f"give its values once: "
                              f"--set {key}={','.join(out[key] + values)}")
        out[key] = values
    return out


def _safe(text: str) -> str:
    """A filesystem-safe, readable piece of a cell id (a negative number keeps its sign as
    ``m``: ``-3`` is ``m3``, not ``3``)."""
    text = re.sub(r"^-(?=[0-9.])", "m", str(text).strip())
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-") or "x"


@dataclass(frozen=True)
class Cell:
    """One run of the grid."""

    learner: str
    sets: tuple[tuple[str, str], ...]
    """Override key and value (as given on the command line), in the sweep's key order."""
    target: str
    """Target audio file, or ``""`` for the plugin's default target."""
    seed: int

    @property
    def target_label(self) -> str:
        """``default`` or the target file's stem."""
        return Path(self.target).stem if self.target else "default"

    @property
    def group_id(self) -> str:
        """The cell id without its seed: the cells of one group differ only in seed."""
        parts = [f"learner={_safe(self.learner)}"]
        parts += [f"{_safe(k)}={_safe(v)}" for k, v in self.sets]
        parts.append(f"target={_safe(self.target_label)}")
        return "__".join(parts)

    @property
    def cell_id(self) -> str:
        """A readable, filesystem-safe name, e.g. ``learner=a__babbling_s=30__target=default__seed=0``."""
        return f"{self.group_id}__seed={self.seed}"

    @property
    def condition(self) -> tuple:
        """Everything but learner and seed: cells of two learners with equal conditions pair up."""
        return (self.sets, self.target)

    def overrides(self) -> dict[str, str]:
        """The cell's config overrides (strings, as ``--set`` gives them)."""
        return dict(self.sets)


@dataclass
class SweepSpec:
    """What to sweep: a plugin, its learners, seeds, override values and targets."""

    plugin: str
    learners: list[str]
    seeds: list[int]
    sets: dict[str, list[str]] = field(default_factory=dict)
    targets: list[str] = field(default_factory=lambda: [""])
    base: dict[str, Any] = field(default_factory=dict)
    """Overrides every cell gets underneath ``sets`` (a config file's, or a claims file's)."""

    def cells(self) -> list[Cell]:
        """The Cartesian grid, ordered learner, overrides, target, seed."""
        keys = list(self.sets)
        combos = list(itertools.product(*(self.sets[k] for k in keys))) if keys else [()]
        return [Cell(learner, tuple(zip(keys, combo)), target, seed)
                for learner in self.learners for combo in combos
                for target in self.targets for seed in self.seeds]

    def to_json(self, created: str) -> dict[str, Any]:
        """``sweep.json``'s content."""
        data = {"plugin": self.plugin, "learners": list(self.learners), "seeds": list(self.seeds),
                "sets": {k: list(v) for k, v in self.sets.items()},
                "targets": [t or "default" for t in self.targets], "created": created}
        if self.base:  # overrides every cell shares (a --config file's), only when there are some
            data["base"] = dict(self.base)
        return data


def validate(spec: SweepSpec, registry: Any) -> Any:
    """Check the plugin, learners, every override combination and every target before anything
    runs; returns the plugin's :class:`~musician.registry.PluginInfo`. Raises MusicianError."""
    if spec.plugin not in registry.plugins:
        raise registry.unknown_plugin(spec.plugin)
    info = registry.get(spec.plugin)
    if not spec.learners:
        spec.learners = [info.learner_name(None)]
    spec.learners = [info.learner_name(name) for name in spec.learners]
    if len(set(spec.learners)) != len(spec.learners):
        raise ConfigError(f"--learner names a learner twice: {','.join(spec.learners)}")
    if not spec.seeds:
        raise ConfigError("a sweep needs at least one seed")
    check_seed_count(len(spec.seeds), "the sweep")
    check_distinct_configs(spec, info)
    check_distinct_cells(spec)
    for target in spec.targets:
        if target:
            check_target(target, info)
    return info


def cell_configs(spec: SweepSpec, info: Any) -> dict[tuple, Any]:
    """The resolved config of every learner and overrides combination of the grid (the
    learner's settings, the sweep's ``base``, the cell's overrides), keyed by
    ``(cell.learner, cell.sets)``: one per combination, not per seed or target."""
    from musician.runner import resolve_config

    configs: dict[tuple, Any] = {}
    for cell in spec.cells():
        key = (cell.learner, cell.sets)
        if key not in configs:
            configs[key] = resolve_config(info, spec.base, cell.overrides(), learner=cell.learner)
    return configs


def check_distinct_configs(spec: SweepSpec, info: Any) -> None:
    """Resolve (and so check) the config of every learner and override combination; ConfigError
    if two combinations give one learner the same config (``trials=2,02``: one run, twice)."""
    from musician.config import to_dict
    from musician.rundir import config_hash

    seen: dict[tuple[str, str], Cell] = {}
    configs = cell_configs(spec, info)
    for cell in {(c.learner, c.sets): c for c in spec.cells()}.values():
        config = configs[(cell.learner, cell.sets)]
        other = seen.setdefault((cell.learner, config_hash(to_dict(config))), cell)
        if other is not cell:
            raise ConfigError(f"--set {_spelling(other)} and {_spelling(cell)} give learner "
                              f"{cell.learner!r} the same config: the sweep would run it twice "
                              "under two names", hint="give each value once")


def _spelling(cell: Cell) -> str:
    """The cell's overrides as the user spelled them."""
    return ", ".join(f"{k}={v!r}" for k, v in cell.sets) or "(none)"


CELL_NAME_MAX_BYTES = 255
"""The longest cell directory name (bytes of UTF-8): what common file systems allow a name."""


def check_distinct_cells(spec: SweepSpec) -> None:
    """ConfigError if two cells of the sweep would share one directory, if a cell's name would
    be longer than a file system allows, or if a target is given twice."""
    twice = [t for i, t in enumerate(spec.targets) if t and t in spec.targets[:i]]
    if twice:
        raise ConfigError(f"target {twice[0]!r} is given twice",
                          hint="name each --target file once")
    seen: dict[str, Cell] = {}
    for cell in spec.cells():
        size = len(cell.cell_id.encode("utf-8"))
        if size > CELL_NAME_MAX_BYTES:
            raise ConfigError(f"a cell's directory name would be {size} bytes, more than the "
                              f"{CELL_NAME_MAX_BYTES} a file system allows: "
                              f"{shorten(cell.cell_id, 80)}",
                              hint="shorten the --set values or the target's file name")
        other = seen.setdefault(cell.cell_id, cell)
        if other is not cell:
            raise ConfigError(f"two cells of the sweep would share one directory, "
                              f"{cell.cell_id!r}: {_describe(other)} and {_describe(cell)}",
                              hint="cell names keep letters, digits and . _ - of each value and "
                                   "a target's file stem: give the values or files other names")


def check_target(target: str, info: Any) -> None:
    """AudioInputError unless ``target`` is an audio file the plugin accepts, read and checked
    as ``musician run`` reads it (:func:`musician.runner.read_target`): it exists, is a file,
    can be read, is not too long, and is neither empty nor silent nor NaN. Once per target,
    before Ray starts: else every cell of it would fail the same way."""
    from musician.runner import read_target

    problem = file_problem(target)
    if problem:
        raise AudioInputError(f"target {target!r} {problem}",
                              hint="give WAV or FLAC files to --target")
    read_target(info, target)


STOPPED_WITH_ITS_WORKER = ("failed: SystemExit", "failed: KeyboardInterrupt")
"""How a cell's own meta.json can record a run that an interrupted sweep stopped: its worker
ended it with a SystemExit (or a KeyboardInterrupt) as the cluster shut down."""


def mark_interrupted_cells(cells_dir: Path, outcomes: Mapping[str, "CellOutcome"]) -> list[str]:
    """Record in each cell's meta.json that the sweep was interrupted while the cell ran (status
    ``interrupted``, as a plain ``musician run`` stopped by Ctrl-C writes, not the ``failed:
    SystemExit: 1`` its worker's shutdown left there), for the cells ``outcomes`` calls
    interrupted; a cell that failed on its own, or finished, is left as it is. Call it once the
    workers are gone. Returns the cells changed."""
    from musician.runner import write_json

    changed = []
    for cell_id, done in outcomes.items():
        meta_path = Path(cells_dir) / cell_id / "meta.json"
        meta = read_json_object(meta_path)
        if done.status != "interrupted" or not str(meta.get("status", "")).startswith(
                STOPPED_WITH_ITS_WORKER):
            continue
        meta["status"] = "interrupted"
        write_json(meta_path, meta)
        changed.append(cell_id)
    return changed


def _describe(cell: Cell) -> str:
    """The cell's settings and target, as the user gave them."""
    parts = [f"{k}={v!r}" for k, v in cell.sets]
    parts.append(f"target {cell.target!r}" if cell.target else "the default target")
    return ", ".join(parts)


def check_earlier_cells(spec: SweepSpec, info: Any, cells_dir: Path,
                        code: Mapping[str, str] | None = None,
                        configs: Mapping[tuple, Any] | None = None) -> None:
    """Refuse a sweep into a directory whose cells were run with other settings.

    A cell directory already there (finished or not) must hold the experience of the run this
    sweep would make: the same plugin, version, resolved config (the learner's settings, the
    sweep's ``base`` and the cell's overrides), seed and learner (its manifest, as
    :func:`musician.runner.run_manifest` makes it), and, if it finished with a target of the
    user's, the same file (meta.json's; a file of the same stem in another folder is another
    target, refused while the recorded file is still there, so that a moved data folder
    resumes; the plugin's default target is its own wherever the plugin is installed).
    Otherwise its results would be reported as this sweep's (a finished cell is not run again)
    or its run would be refused. ConfigError names the first such cell, what differs, and how
    many there are.

    ``code`` (the fingerprints of this installation's code, :mod:`musician.provenance`): finished
    cells whose ``meta.json`` records other code are resumed, not refused (an edit need not change
    a result), with one warning naming how many and which packages differ. ``configs``: the
    grid's resolved configs (:func:`cell_configs`), resolved here when not given."""
    from musician.provenance import code_differences
    from musician.rundir import read_manifest
    from musician.runner import run_manifest

    hint = "choose another --out, or delete those cells' directories to run them again"
    mismatched: list[tuple[str, str]] = []
    other_code: dict[str, list[str]] = {}  # package -> finished cells made with other code
    configs = cell_configs(spec, info) if configs is None else configs
    for cell in spec.cells():
        cell_dir = cells_dir / cell.cell_id
        if not cell_dir.is_dir():
            continue
        differences: list[str] = []
        old = read_manifest(cell_dir, hint=hint)
        if old is not None:
            config = configs[(cell.learner, cell.sets)]
            differences += run_manifest(info, config, cell.seed, cell.learner).differences(old)
        finished = cell_finished(cell_dir)
        if cell.target and finished:
            target = str(Path(cell.target).resolve())
            recorded = _recorded_target(cell_dir)
            if recorded and recorded != target and Path(recorded).is_file():
                differences.append(f"target {recorded!r} (now {target!r})")
        if differences:
            mismatched.append((cell.cell_id, ", ".join(differences)))
        elif code and finished:
            for package in code_differences(meta_value(cell_dir, "code"), code):
                other_code.setdefault(package, []).append(cell.cell_id)
    if mismatched:
        first, why = mismatched[0]
        more = f" (and {len(mismatched) - 1} more cells)" if len(mismatched) > 1 else ""
        raise ConfigError(f"cell {first!r} in {str(cells_dir)!r} was run with {why}{more}; "
                          "its results would be reported as this sweep's", hint=hint)
    if other_code:
        cells = {c for ids in other_code.values() for c in ids}
        log.warning("%d finished cells in %s were run with other code (%s differs; first %s): "
                    "their metrics are reported beside this code's; delete them to run them "
                    "again", len(cells), cells_dir, ", ".join(other_code), min(cells))


def _recorded_target(cell_dir: Path) -> str | None:
    """The target audio meta.json records, ``None`` if it cannot be read."""
    value = meta_value(cell_dir, "target")
    return value if isinstance(value, str) else None


# ---- one cell (runs inside a Ray task) ---------------------------------------------------------


def cell_finished(cell_dir: Path) -> bool:
    """True if ``cell_dir`` holds a finished run: meta.json says so and metrics.json holds a JSON
    object (a damaged or emptied one makes the cell unfinished: it runs again, resuming its
    experience, instead of reporting a finished run without metrics)."""
    return meta_value(cell_dir, "status") == "finished" and _metrics_readable(cell_dir)


def _metrics_readable(cell_dir: Path) -> bool:
    """True if ``cell_dir/metrics.json`` holds a JSON object."""
    return isinstance(read_json(cell_dir / "metrics.json"), dict)


def warn_unreadable_metrics(cells_dir: Path, unfinished: Sequence[Cell]) -> None:
    """Say which of the ``unfinished`` cells (not :func:`cell_finished`) run again although
    their meta.json says finished: their metrics.json cannot be read."""
    damaged = [c.cell_id for c in unfinished
               if meta_value(cells_dir / c.cell_id, "status") == "finished"]
    if damaged:
        log.warning("%d finished cells have a metrics.json that cannot be read (first %s): they "
                    "run again, resuming their experience", len(damaged), min(damaged))


def finished_wall_time_s(cell_dir: Path) -> float | None:
    """The runner's ``wall_time_s`` of a finished cell (meta.json), None if it has none."""
    value = meta_value(cell_dir, "wall_time_s")
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def run_cell(plugin: str, learner: str, base: Mapping[str, Any], overrides: Mapping[str, str],
             seed: int, target: str, cell_dir: str) -> dict[str, Any]:
    """Run one cell with the ordinary runner; returns ``{"status", "wall_time_s", "error"}``.
    Never raises for a failing run: the error comes back as one line."""
    from musician import runner
    from musician.registry import PluginRegistry

    logging.getLogger().setLevel(logging.INFO)
    start = time.perf_counter()
    try:
        runner.run(PluginRegistry(), plugin, [dict(base), dict(overrides)], seed, Path(cell_dir),
                   Path(target) if target else None, None, learner=learner)
    except MusicianError as exc:
        return {"status": "failed", "wall_time_s": time.perf_counter() - start,
                "error": exc.one_line()}
    except Exception as exc:  # a plugin's bug fails its cell, not the sweep: said as run says it
        from musician.failures import plugin_bug

        return {"status": "failed", "wall_time_s": time.perf_counter() - start,
                "error": plugin_bug(exc, plugin, "run").one_line()}
    return {"status": "finished", "wall_time_s": time.perf_counter() - start, "error": ""}


# ---- Ray ----------------------------------------------------------------------------------------


@dataclass
class RayCluster:
    """A connection to Ray: an embedded cluster this process started, or an existing one."""

    embedded: bool
    temp_dir: Path | None
    start_s: float
    """Seconds ``ray.init`` took."""
    token_set: bool = False
    """True if this process pointed RAY_AUTH_TOKEN_PATH at the embedded cluster's token."""
    sigterm: Any = None
    """The SIGTERM handler from before ``ray.init`` (see :func:`terminate_as_interrupt`), put
    back by :meth:`shutdown`; None where none was replaced."""

    def shutdown(self) -> None:
        """Disconnect (and, for an embedded cluster, stop its processes and remove its files,
        even if a signal stops the disconnection); then the SIGTERM handler from before the
        cluster started is put back."""
        import ray

        try:
            ray.shutdown()
        finally:
            if self.token_set:
                os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
            if self.temp_dir is not None:
                shutil.rmtree(self.temp_dir, ignore_errors=True)
            if self.sigterm is not None:
                signal.signal(signal.SIGTERM, self.sigterm)


_TOKEN: list[str] = []


def terminate_as_interrupt(previous: Any) -> Any:
    """From now on (called after ``ray.init``, which installs Ray's own handler) SIGTERM
    (``kill``, ``timeout``, a batch scheduler) stops this process as Ctrl-C does:
    :class:`~musician.errors.Terminated`, a KeyboardInterrupt, so the sweep keeps what it wrote,
    shuts Ray down, removes the embedded cluster's files and says so in one line (Ray's handler
    would print a stack dump and leave them). ``previous``: the handler from before
    ``ray.init`` (``signal.getsignal``). Returns the handler to put back after the cluster (the
    default action where ``previous`` was not set from Python), or None off the main thread,
    where Python sets no handler."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def terminate(signum: int, frame: Any) -> None:
        Terminated.received = True
        raise Terminated

    signal.signal(signal.SIGTERM, terminate)
    return signal.SIG_DFL if previous is None else previous


def _process_token() -> str:
    """One random authentication token per process (Ray keeps the first one it read)."""
    if not _TOKEN:
        _TOKEN.append(secrets.token_hex(32))
    return _TOKEN[0]


LOOPBACK_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's environment switch that, set to 0 before Ray is imported, makes a local node use the
loopback address (127.0.0.1) instead of the machine's network address."""


def _is_loopback(address: str) -> bool:
    """True for ``auto`` and a ``host:port`` whose host is this machine's loopback."""
    host = address.rsplit(":", 1)[0].strip("[]")
    return address == "auto" or host in ("localhost", "::1") or host.startswith("127.")


def start_ray(workers: int, address: str | None = None) -> RayCluster:
    """Connect to the cluster at ``address``, or start an embedded one with ``workers`` CPUs
    whose workers import what this process imports (its ``sys.path`` as their PYTHONPATH).

    Call it before this process imports ray: the loopback switch is read at Ray's import."""
    if address is None or _is_loopback(address):
        # a cluster on this machine listens on loopback only (Ray's own switch for it): nothing
        # binds to, or sends to, the machine's network addresses
        os.environ.setdefault(LOOPBACK_SWITCH, "0")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage reports: nothing leaves
    try:
        import ray
    except ImportError:  # pragma: no cover - the 'sweep' extra (in 'all') installs it
        raise MusicianError("ray is not installed", hint="pip install 'musician[sweep]'") from None
    start = time.perf_counter()
    sigterm = signal.getsignal(signal.SIGTERM)  # before ray.init replaces it
    if address:
        try:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise MusicianError(f"cannot connect to the Ray cluster at {address!r}: "
                                f"{exception_line(exc, 200)}",
                                hint="start one with `ray start --head`, or leave out --address") from None
        return RayCluster(False, None, time.perf_counter() - start,
                          sigterm=terminate_as_interrupt(sigterm))
    temp_dir = Path(tempfile.mkdtemp(prefix="musician-ray-"))
    saved = os.environ.get("PYTHONPATH")
    paths = [p for p in sys.path if p and Path(p).exists()]
    os.environ["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    token_set = not ({"RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH"} & set(os.environ))
    if token_set:
        # the embedded cluster's token lives with its other files, not in ~/.ray
        token = temp_dir / "auth_token"
        token.write_text(_process_token(), encoding="utf-8")
        token.chmod(0o600)
        os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
    try:
        ray.init(num_cpus=workers, include_dashboard=False, _temp_dir=str(temp_dir),
                 object_store_memory=OBJECT_STORE_BYTES, log_to_driver=False,
                 logging_level=logging.WARNING)
    except BaseException:  # a failed start, or Ctrl-C / SIGTERM during it: no files left
        if token_set:
            os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        shutil.rmtree(temp_dir, ignore_errors=True)
        raise
    finally:
        if saved is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = saved
    return RayCluster(True, temp_dir, time.perf_counter() - start, token_set,
                      terminate_as_interrupt(sigterm))


# ---- the sweep ---------------------------------------------------------------------------------

class BackgroundCall(threading.Thread):
    """``fn(*args)`` on a thread; :meth:`join_or_raise` re-raises what it raised."""

    def __init__(self, fn: Callable[..., None], *args: Any) -> None:
        super().__init__(daemon=True, name=f"musician-sweep-{getattr(fn, '__name__', 'task')}")
        self.fn, self.args, self.error = fn, args, None

    def run(self) -> None:
        try:
            self.fn(*self.args)
        except BaseException as exc:  # handed to the joining thread
            self.error = exc

    def join_or_raise(self) -> None:
        """Wait for the thread; raise its exception, if any, in the caller."""
        self.join()
        if self.error is not None:
            raise self.error


@dataclass
class CellOutcome:
    """What became of one cell in this invocation."""

    status: str
    """``finished``, ``failed``, ``interrupted`` or ``skipped`` (finished earlier)."""
    wall_time_s: float | None = None
    error: str = ""


@dataclass
class SweepOutcome:
    """The sweep's cells and what became of each, and the Ray start-up time (None: not started)."""

    spec: SweepSpec
    out_dir: Path
    cells: list[Cell]
    outcomes: dict[str, CellOutcome]
    ray_start_s: float | None = None
    interrupted: bool = False

    def count(self, status: str) -> int:
        """How many cells ended with ``status``."""
        return sum(1 for o in self.outcomes.values() if o.status == status)


Reporter = Callable[[str, CellOutcome, int, int, int], None]
"""Called after each cell: ``(cell_id, outcome, done, failed, total)``."""


def check_earlier_sweep(spec: SweepSpec, out_dir: Path) -> list[str]:
    """A sweep directory belongs to one plugin: ConfigError if its ``sweep.json`` names another
    (its cells' results would be reported under this sweep's title). Another grid of the same
    plugin is resumed: returns what differs of its grid (:func:`warn_other_grid` says so once
    the sweep starts; the earlier cells stay in ``cells/``)."""
    earlier = read_json_object(out_dir / "sweep.json")
    if not earlier:
        return []
    if earlier.get("plugin") != spec.plugin:
        raise ConfigError(f"{str(out_dir)!r} holds a sweep of plugin {earlier.get('plugin')!r}, "
                          f"not {spec.plugin!r}", hint="choose another --out")
    now = spec.to_json("")
    grid = ("learners", "seeds", "sets", "targets", "base")  # base: only when there is one
    return [key for key in grid if earlier.get(key, {}) != now.get(key, {})]


def warn_other_grid(out_dir: Path, changed: Sequence[str]) -> None:
    """Warn that the result files of ``out_dir`` will describe this sweep's grid, which differs
    from the earlier one in ``changed`` (:func:`check_earlier_sweep`)."""
    if changed:
        log.warning("%s held a sweep of other %s: its result files now describe this sweep's "
                    "grid (the earlier cells stay in cells/)", out_dir, ", ".join(changed))


def write_sweep_json(spec: SweepSpec, out_dir: Path) -> None:
    """``DIR/sweep.json`` (its ``created`` time kept from an earlier run of the same directory)."""
    from musician.runner import write_json

    created = (read_json_object(out_dir / "sweep.json").get("created")
               or dt.datetime.now(dt.timezone.utc).isoformat())
    write_json(out_dir / "sweep.json", spec.to_json(str(created)))


def _compile_hearing_kernels() -> None:
    """:func:`musician.hearing.compile_kernels` in the driver, so that the cells' processes find
    librosa's numba kernels cached instead of compiling them side by side (which can leave a
    cache that crashes them). A failure here is logged and the sweep goes on."""
    from musician.hearing import compile_kernels

    try:
        compile_kernels()
    except Exception as exc:  # never a reason to stop a sweep
        log.debug("could not compile the hearing's kernels first: %s", exception_line(exc, 200))


RAY_RESOURCE_LIMIT = 10 ** 14
"""The largest resource quantity Ray takes (``ray.init`` refuses more CPUs than this)."""

SWEEP_MARKERS = {"sweep.json": Path.is_file, "claims.json": Path.is_file, "cells": Path.is_dir}
"""What a sweep (``sweep.json``, ``cells/``) or verify (also ``claims.json``) directory holds
from its first start on: a non-empty directory without any of them is someone else's."""


def embedded_workers_limit() -> int:
    """The most ``--workers`` of an embedded Ray: four per core of this machine, at least 64."""
    return max(64, 4 * (os.cpu_count() or 1))


ADDRESS_WAIT_S = 10.0
"""Seconds :func:`check_address` keeps trying a ``host:port`` that refuses the connection (a head
node that is still starting), as ``ray.init`` would wait for it."""


def check_address(address: str | None) -> None:
    """ConfigError for an ``--address`` that cannot name a Ray cluster (empty, spaces around it,
    ``host:port`` or ``ray://host:port`` without a port in 1-65535); MusicianError when that host
    cannot be reached or nothing answers there within :data:`ADDRESS_WAIT_S`, before Ray is
    started. ``None`` (embedded Ray), Ray's words ``auto`` and ``local`` and other schemes'
    addresses (``anyscale://...``) are left to Ray."""
    if address is None or address in ("auto", "local"):
        return
    if not address.strip():
        raise ConfigError("--address is empty",
                          hint="give HOST:PORT of the cluster's head, or leave out --address")
    if address != address.strip():
        raise ConfigError(f"--address {shorten(repr(address), 80)} has spaces around it",
                          hint="give HOST:PORT without spaces")
    scheme, sep, where = address.partition("://")
    if sep and scheme != "ray":
        return
    where = where if sep else address
    host, _, port = where.rpartition(":")
    if not host or not port.isascii() or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ConfigError(f"--address {shorten(repr(address), 80)} is not HOST:PORT with a port "
                          f"in 1-65535", hint="e.g. --address 10.0.0.5:6379, ray://10.0.0.5:10001 "
                                              "or auto")
    _reach(host.strip("[]"), int(port), address)


def _reach(host: str, port: int, address: str) -> None:
    """MusicianError unless a TCP connection to ``host:port`` opens; a refused one is tried
    again for :data:`ADDRESS_WAIT_S` (a head node that is still starting)."""
    import socket

    deadline = time.monotonic() + ADDRESS_WAIT_S
    while True:
        try:
            socket.create_connection((host, port), timeout=5.0).close()
            return
        except ConnectionRefusedError as exc:
            if time.monotonic() >= deadline:
                raise MusicianError(f"nothing answers at {shorten(repr(address), 80)} (tried for "
                                    f"{ADDRESS_WAIT_S:.0f} s): {exc.strerror}",
                                    hint="start the cluster's head there (`ray start --head`), "
                                         "or leave out --address") from None
            time.sleep(0.5)
        except OSError as exc:  # an unknown host, no route, a timeout
            raise MusicianError(f"cannot reach {shorten(repr(address), 80)}: "
                                f"{exc.strerror or exception_line(exc)}",
                                hint="check the cluster's address, or leave out --address") from None
        except UnicodeError:  # a host name the IDNA codec refuses: an empty or 64+ letter label
            raise MusicianError(f"cannot reach {shorten(repr(address), 80)}: {host!r} is not a "
                                "valid host name (an empty part, or a part over 63 characters)",
                                hint="check the cluster's address, or leave out --address") from None


def check_workers(workers: int, address: str | None) -> None:
    """ConfigError unless ``workers`` lies in [1, :func:`embedded_workers_limit`] (an embedded
    Ray), or in [1, :data:`RAY_RESOURCE_LIMIT`] with ``address`` (a cluster of any size)."""
    if address:
        limit, where = RAY_RESOURCE_LIMIT, "with --address (Ray's largest resource quantity)"
    else:
        limit = embedded_workers_limit()
        where = f"for the embedded Ray on this machine's {os.cpu_count() or 1} cores"
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= limit:
        shown = str(workers) if len(str(workers)) <= 30 else str(workers)[:30] + "..."
        raise ConfigError(f"--workers must be an integer in [1, {limit}] {where}, got {shown}",
                          hint=None if address else "give a cluster with --address for more")


FILE_MANAGER_FILES = frozenset({".DS_Store", "Thumbs.db", "desktop.ini", ".directory"})
"""Files a file manager leaves in any folder it shows (macOS, Windows, KDE)."""


def check_sweep_dir(out_dir: Path) -> None:
    """RunDirectoryError if ``out_dir`` holds files but is no sweep or verify directory (none of
    :data:`SWEEP_MARKERS`): a folder of the user's (results.csv, a thesis) is not written into.
    An empty directory (a file manager's :data:`FILE_MANAGER_FILES` aside), or one a sweep wrote
    before (to resume it), passes."""
    from musician.rundir import RunDirectoryError

    if not out_dir.is_dir():
        return
    cells = out_dir / "cells"
    if cells.exists() and not cells.is_dir():
        raise RunDirectoryError(f"{str(cells)!r} is a file, not the sweep's cells directory",
                                hint="choose a new or empty directory for --out")
    # a file manager's own files (.DS_Store, Thumbs.db, desktop.ini) do not make a folder the user's
    entries = sorted(p.name for p in out_dir.iterdir() if p.name not in FILE_MANAGER_FILES)
    if entries and not any(check(out_dir / name) for name, check in SWEEP_MARKERS.items()):
        shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise RunDirectoryError(f"{str(out_dir)!r} holds files ({shown}) and is not a musician "
                                "sweep directory (it has no sweep.json, cells/ nor claims.json)",
                                hint="choose a new or empty directory for --out")


def run_sweep(spec: SweepSpec, out_dir: Path, workers: int = 2, address: str | None = None,
              registry: Any = None, report: Reporter | None = None) -> SweepOutcome:
    """Run every unfinished cell of ``spec`` as a Ray task and write the result files."""
    from musician import sweep_results
    from musician.registry import PluginRegistry
    from musician.rundir import check_out_dir
    from musician.runner import run_code

    check_workers(workers, address)  # before Ray is imported or started
    registry = registry or PluginRegistry()
    info = validate(spec, registry)
    configs = cell_configs(spec, info)  # one resolution for the two checks below
    cpus = cell_cpus(spec, info, spec.cells(), workers, address, configs)  # a plugin's error: nothing written
    # the topmost folder check_out_dir makes (None: out_dir exists), removed if Ray cannot start
    made = next((p for p in reversed([out_dir, *out_dir.parents]) if not p.exists()), None)
    check_out_dir(out_dir)  # made here, or one line naming why not (a file in the way, read-only)
    check_sweep_dir(out_dir)  # a user's folder that holds other files is never written into
    check_earlier_cells(spec, info, out_dir / "cells", run_code(registry, info),  # before
                        configs)  # sweep.json says anything new
    other_grid = check_earlier_sweep(spec, out_dir)
    try:
        check_address(address)  # the inputs and the directory first, then the cluster
    except MusicianError:
        if made is not None:  # nothing is left of a sweep that never started
            shutil.rmtree(made, ignore_errors=True)
        raise
    warn_other_grid(out_dir, other_grid)  # only now: a refused sweep changes nothing
    (out_dir / "cells").mkdir(exist_ok=True)
    cells = spec.cells()
    outcomes = {c.cell_id: CellOutcome("skipped") for c in cells
                if cell_finished(out_dir / "cells" / c.cell_id)}
    todo = [c for c in cells if c.cell_id not in outcomes]
    warn_unreadable_metrics(out_dir / "cells", todo)
    outcome = SweepOutcome(spec, out_dir, cells, outcomes)
    if todo:
        log.info("%d of %d cells to run (%d finished earlier)", len(todo), len(cells), len(outcomes))
        _run_on_ray(spec, out_dir, todo, cpus, workers, address, outcome, report,
                    prepare=sweep_results.prepare, write=sweep_results.write_all)
    else:
        log.info("all %d cells finished earlier; nothing to run", len(cells))
        write_sweep_json(spec, out_dir)
        sweep_results.write_all(outcome)
    return outcome


def cell_cpus(spec: SweepSpec, info: Any, cells: Sequence[Cell], workers: int,
              address: str | None, configs: Mapping[tuple, Any] | None = None) -> dict[str, float]:
    """The CPU cores each cell asks Ray for, by cell id: the plugin's ``cpus_per_run`` for the
    cell's resolved config and learner (:meth:`~musician.registry.PluginInfo.cpus_for`), at most
    ``workers`` on the embedded Ray (whose cores they are), as asked on a user's cluster.
    ``configs``: the grid's resolved configs (:func:`cell_configs`), resolved here when not given."""
    configs = cell_configs(spec, info) if configs is None else configs
    by_config = {key: info.cpus_for(config, key[0]) for key, config in configs.items()}
    return {cell.cell_id: by_config[(cell.learner, cell.sets)] if address
            else min(by_config[(cell.learner, cell.sets)], float(workers)) for cell in cells}


def fit_largest_node(cpus: Mapping[str, float], nodes: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """``cpus`` (cores per cell id) at most the CPUs of the cluster's largest live node (Ray
    runs a task on one node: a task asking for more would wait for ever), with a warning. A
    cluster with no live CPU node keeps the requests (a node may join: an autoscaler's), with a
    warning that the cells wait for one."""
    largest = max((float((n.get("Resources") or {}).get("CPU") or 0.0) for n in nodes
                   if n.get("Alive")), default=0.0)
    if largest <= 0.0:
        if cpus:
            log.warning("the cluster has no live node with CPUs: the cells wait until one joins "
                        "(Ctrl-C stops the sweep; the finished cells are kept)")
        return dict(cpus)
    if max(cpus.values(), default=0.0) <= largest:
        return dict(cpus)
    log.warning("a cell asks for %g CPU cores, more than the cluster's largest node has (%g): "
                "those cells get %g", max(cpus.values()), largest, largest)
    return {cell_id: min(n, largest) for cell_id, n in cpus.items()}


def _run_on_ray(spec: SweepSpec, out_dir: Path, todo: list[Cell], cpus: Mapping[str, float],
                workers: int, address: str | None, outcome: SweepOutcome,
                report: Reporter | None, prepare: Callable[[], None],
                write: Callable[[SweepOutcome], None]) -> None:
    """Run ``todo`` on Ray, each cell asking for ``cpus[cell_id]`` cores (:func:`cell_cpus`),
    filling ``outcome``; ``prepare()`` runs beside the cells and ``write(outcome)`` (the result
    files) beside the cluster's shut-down, even after Ctrl-C."""
    if len(todo) > 1 and workers > 1:
        _compile_hearing_kernels()  # before several workers compile them at once
    cluster = start_ray(workers, address)  # before this module imports ray (see start_ray)
    import ray

    write_sweep_json(spec, out_dir)  # once the cells can run: a failed start changes nothing

    outcome.ray_start_s = cluster.start_s
    try:
        if address:
            cpus = fit_largest_node(cpus, ray.nodes())
        task = ray.remote(max_retries=0)(run_cell)
        cells_dir = out_dir.resolve() / "cells"  # workers may run in another directory
        pending = {task.options(num_cpus=cpus[c.cell_id]).remote(
            spec.plugin, c.learner, spec.base, c.overrides(), c.seed,
            str(Path(c.target).resolve()) if c.target else "",
            str(cells_dir / c.cell_id)): c for c in todo}
        BackgroundCall(prepare).start()  # the driver is idle while cells run
        total = len(outcome.cells)
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
                for ref in ready:
                    cell = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                        done = CellOutcome(result["status"], result["wall_time_s"], result["error"])
                    except Exception as exc:  # the worker died (killed, out of memory)
                        done = CellOutcome("failed", None, f"{type(exc).__name__}: "
                                                           f"{exception_line(exc, 200)}")
                    outcome.outcomes[cell.cell_id] = done
                    if done.status == "failed":
                        log.warning("cell %s failed: %s", cell.cell_id, done.error)
                    if report is not None:
                        finished = sum(1 for o in outcome.outcomes.values()
                                       if o.status in ("finished", "skipped"))
                        report(cell.cell_id, done, finished, outcome.count("failed"), total)
        except KeyboardInterrupt:
            outcome.interrupted = True
            for ref, cell in pending.items():
                cell_dir = cells_dir / cell.cell_id
                if cell_finished(cell_dir):  # finished on disk; its reply had not come back yet
                    outcome.outcomes[cell.cell_id] = CellOutcome("finished",
                                                                 finished_wall_time_s(cell_dir))
                    continue
                if address:
                    # An embedded cluster's shutdown (below) stops its workers. A force-cancel of
                    # a task whose reply is on its way can abort Ray's core worker ("Tried to
                    # complete task that was not pending"), so only a user's cluster gets one.
                    ray.cancel(ref, force=True)
                outcome.outcomes[cell.cell_id] = CellOutcome("interrupted", None, "interrupted")
            raise
    finally:
        writing = BackgroundCall(write, outcome)  # the result files do not need Ray
        writing.start()
        try:
            cluster.shutdown()
            if outcome.interrupted:  # the workers are gone: nothing writes the cells any more
                mark_interrupted_cells(cells_dir, outcome.outcomes)
        finally:
            writing.join_or_raise()
