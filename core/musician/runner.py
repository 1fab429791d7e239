"""The runner: one plugin, one seed, one run directory.

:func:`build_components` makes the components of a plugin from its resolved config;
:func:`run_pipeline` runs the loop of ``docs/design.md`` (explore, fit, hear, plan, perform,
evaluate) and returns its results without touching the disk; :func:`run` does the same and
writes the run directory::

    runs/<plugin>/<timestamp>/
        config.json    resolved configuration
        meta.json      learner, seed, versions, start/end time, wall time
        metrics.json   the evaluator's metrics (written last, atomically)
        heard.mid      what the plugin's percept extractor heard in an audio target
        audio/         target.wav, performance.wav, and the learner's artifacts
        plots/         the evaluator's figures
        model/         the fitted learner
        experience/    the learner's resumable state
        truth.jsonl    the ground truth of every take, one line each (musician.truth), so that a
                       resumed run's evaluator also judges the takes of earlier sessions
        notes.json     the notes heard in the target and in the performance
        run.log        the log
        report.html    the page to look at and listen to (musician.report), even for a failed run
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import importlib.metadata as md
import json
import logging
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from musician import audio_io, contracts
from musician import inputs as input_checks
from musician import melody_fit
from musician import provenance
from musician.config import build_config, to_dict
from musician.errors import (AudioInputError, OutputError, PluginError, exception_line,
                             out_of_space)
from musician.interfaces import (
    Actuator,
    EvaluationInputs,
    Evaluator,
    Instrument,
    Learner,
    PerceptExtractor,
    PhysicsBackend,
    RunContext,
)
from musician.progress import SILENT, Progress
from musician.registry import PluginInfo, PluginRegistry
from musician.rundir import Manifest, RunDirectory, check_out_dir, config_hash, meta_value
from musician.report.notes import NOTES_FILE, notes_record
from musician.types import Audio, GroundTruth, MetricSpec, NoteEvent, Score, Take, Target
from musician.truth import TruthLog
from musician.world import World

TRUTH_FILE = "truth.jsonl"
"""The run directory's ground truth of every take (:class:`~musician.truth.TruthLog`)."""

log = logging.getLogger(__name__)

KEY_DEPENDENCIES = ("numpy", "scipy", "librosa", "torch", "mujoco", "pybullet", "gymnasium",
                    "stable-baselines3", "scikit-learn", "pluggy")
"""Distributions whose versions meta.json records when installed."""


@dataclass
class Components:
    """The components of one plugin, built from one config."""

    config: Any
    instrument: Instrument
    actuator: Actuator
    extractor: PerceptExtractor
    learner: Learner
    evaluator: Evaluator
    backend: PhysicsBackend

    def close(self) -> None:
        """Close what holds resources; safe twice."""
        for part in (self.backend, self.instrument, self.actuator):
            part.close()


@dataclass
class RunResult:
    """What a pipeline run produced."""

    config: Any
    target: Target
    score: Score | None
    performance: Take
    metrics: dict[str, Any]
    metric_specs: Mapping[str, MetricSpec]
    learner: Learner
    evaluation: EvaluationInputs
    components: Components
    world: World
    artifacts: dict[str, Audio] = field(default_factory=dict)
    truth: TruthLog = field(default_factory=TruthLog)
    """The ground truth of every take of :attr:`world` (the learner never saw it)."""
    heard: tuple = ()
    """The notes heard in an audio target, before transposing (written to heard.mid)."""
    melody: "melody_fit.FittedMelody | None" = None
    """The target melody fitted onto the instrument (shift, skipped notes), if there is one."""


def resolve_config(info: PluginInfo, *layers: Mapping[str, Any], learner: str | None = None) -> Any:
    """The plugin's config dataclass with learner ``learner``'s settings (``None``: the default
    learner's; see :meth:`~musician.registry.Registrar.learner`), then the override layers,
    applied in that order (validated)."""
    if info.config_class is None:
        raise PluginError(f"plugin {info.name!r} registers no config", hint="it cannot be run")
    return build_config(info.config_class, info.learner_config(learner), *layers, plugin=info.name)


def build_components(registry: PluginRegistry, info: PluginInfo, config: Any,
                     learner: str | None = None) -> Components:
    """Instantiate every component of ``info`` with ``config``; ``learner`` names one of the
    plugin's learners (``None``: its default)."""
    if not info.runnable:
        missing = [k for k in ("config", "instrument", "actuator", "percept_extractor", "learner",
                               "evaluator") if k != "config" and k not in info.components]
        raise PluginError(f"plugin {info.name!r} cannot be run: it registers no "
                          f"{', '.join(missing) or 'config'}",
                          hint="it may only provide components to other plugins")
    if info.backend_name is None:
        raise PluginError(f"plugin {info.name!r} names no physics backend (uses_backend)")
    backend_cls = registry.backend_class(info.backend_name)
    instrument = info.component("instrument")(config)
    actuator = info.component("actuator")(config)
    extractor = info.component("percept_extractor")(config)
    learner_cls = info.learner_class(learner)
    learner_obj = learner_cls(config, instrument, actuator, extractor)
    evaluator = info.component("evaluator")(config, instrument)
    return Components(config, instrument, actuator, extractor, learner_obj, evaluator, backend_cls())


def inputs_used(info: PluginInfo, target_path: Path | None,
                score_path: Path | None) -> tuple[Path | None, Path | None]:
    """The target audio and score a run uses: those given, or, when neither is, the plugin's
    defaults (both of them). One given and not the other: the other stays ``None``."""
    if target_path is None and score_path is None:
        return info.default_target_audio, info.default_score
    return target_path, score_path


def run_manifest(info: PluginInfo, config: Any, seed: int, learner: str) -> Manifest:
    """What a run's experience is made with (``experience/manifest.json``): the plugin, its
    version, the SHA-256 of the resolved ``config``, the seed and the learner's name. A rerun
    into the directory, or a sweep resuming its cell, must match it."""
    return Manifest(info.name, info.version, config_hash(to_dict(config)), seed, learner)


def run_code(registry: PluginRegistry, info: PluginInfo) -> dict[str, str]:
    """The fingerprints of the code a run of ``info`` runs (``meta.json``'s ``code``): the core's,
    the plugin's and its backend provider's packages (:func:`musician.provenance.code_fingerprints`)."""
    provider = registry.backend_provider(info.backend_name) if info.backend_name else None
    return provenance.code_fingerprints(info.module, provider.module if provider else None)


def load_inputs(info: PluginInfo, target_path: Path | None, score_path: Path | None,
                sample_rate: int) -> tuple[Audio | None, Score | None, str]:
    """Read the target audio and score, falling back to the plugin's defaults
    (:func:`inputs_used`)."""
    target_path, score_path = inputs_used(info, target_path, score_path)
    audio = read_target(info, target_path, sample_rate) if target_path is not None else None
    score = audio_io.read_score(score_path) if score_path is not None else None
    source = str(target_path) if target_path is not None else (str(score_path) if score_path else "")
    return audio, score, source


def read_target(info: PluginInfo, path: str | Path, sample_rate: int | None = None) -> Audio:
    """The target audio ``path`` of a run of ``info``, at ``sample_rate`` Hz (``None``: the
    file's own rate); AudioInputError if ``info`` cannot take it: refused from its header (it
    cannot be read, or lasts too long) before it is decoded, then if it is empty, silent or not
    finite (:func:`musician.audio_io.read_audio`). ``musician sweep`` checks its targets with
    it before any cell starts."""
    input_checks.check_audio_file(path, info.longest_target_s, info.name)
    if sample_rate is None:
        import soundfile as sf

        sample_rate = int(sf.info(str(path)).samplerate)
    return audio_io.read_audio(path, sample_rate)


def run_pipeline(registry: PluginRegistry, info: PluginInfo, config: Any, seed: int, workdir: Path,
                 target_path: Path | None = None, score_path: Path | None = None,
                 progress: Progress = SILENT, model_dir: Path | None = None,
                 plots_dir: Path | None = None, learner: str | None = None,
                 transpose: str | int = "auto", unplayable: str = "error",
                 truth_path: Path | None = None,
                 before_exploring: Callable[[], None] | None = None) -> RunResult:
    """Run explore, fit, hear, plan, perform and evaluate for one plugin; returns the results.
    ``learner`` names one of the plugin's learners (``None``: its default). ``transpose`` and
    ``unplayable`` fit the target melody onto the instrument (:mod:`musician.melody_fit`).
    ``truth_path``: where the ground truth of every take is kept (and that of earlier sessions
    read from), :class:`~musician.truth.TruthLog`; ``None``: in memory only.
    ``before_exploring()`` is called once the inputs are read and checked (the score fitted, the
    target heard where that needs no training), just before exploring."""
    melody_fit.check_modes(transpose, unplayable)
    parts = build_components(registry, info, config, learner)
    try:
        audio, score, source = load_inputs(info, target_path, score_path, parts.instrument.sample_rate)
        fitted = None  # the reference melody fitted onto the instrument: the score's, else the target's
        if score is not None:  # before any exploration
            score_source = str(score_path or info.default_score or "")
            input_checks.check_score_length(score.end_s, info.longest_target_s, score_source,
                                            info.name)
            fitted = melody_fit.fit_melody(score.notes, parts.instrument, transpose, unplayable,
                                           score_source, "score")
            input_checks.check_playable(fitted.notes, parts.instrument, score_source, "score")
            score = Score(fitted.notes)
        early, early_is_final = hear_before_exploring(parts.extractor, audio, source)
        early_fit = None  # refused now, before any exploration, if it cannot be played
        if early is not None:
            early_fit = fit_target(early, parts.instrument, fitted, transpose, unplayable, source)
        if before_exploring is not None:
            before_exploring()
        streams = np.random.SeedSequence(seed).spawn(3)
        contexts = [RunContext(seed, np.random.default_rng(s), progress, workdir) for s in streams]
        timestep = float(getattr(config, "timestep_s", 0.001))
        truth = TruthLog(truth_path)  # the learner gets the world, never this log
        world = World(parts.backend, parts.instrument, parts.actuator, seed=seed, timestep_s=timestep,
                      truth=truth)
        log.info("exploring")
        experience = parts.learner.explore(world, Target(audio, (), source), contexts[0])
        log.info("fitting")
        parts.learner.fit(experience, contexts[1])
        if model_dir is not None:
            model_dir.mkdir(parents=True, exist_ok=True)
            parts.learner.save(model_dir)
        hearing = parts.learner.extractor() or parts.extractor
        heard: tuple = ()
        if audio is not None:
            if early_fit is not None and (early_is_final or parts.learner.extractor() is None):
                heard, target_fit = early, early_fit
            else:
                log.info("hearing the target once")
                heard = tuple(hearing.extract(audio))
                _require_notes(heard, source)
                target_fit = fit_heard_target(heard, parts.instrument, fitted, transpose,
                                              unplayable, source)
            fitted = fitted or target_fit
            percepts = target_fit.notes
        elif score is not None:
            percepts = tuple(score.notes)
        else:
            percepts = ()
        target = Target(audio, percepts, source)
        plan = contracts.checked_plan(parts.learner.plan(target), parts.learner)
        if percepts and not plan:
            raise AudioInputError(f"none of the {len(percepts)} notes of the target {source!r} "
                                  "can be played", hint="give a target on the instrument's notes")
        log.info("performing %d commands", len(plan))
        performance = parts.learner.perform(world, plan, contexts[2])
        performance_percepts: tuple = ()
        try:
            performance_percepts = tuple(hearing.extract(performance.audio))
        except AudioInputError as exc:
            log.warning("the performance could not be heard: %s", exc.message)
        inputs = EvaluationInputs(target=target, performance=performance,
                                  truth=truth.last if len(truth) else GroundTruth(),
                                  score=score, performance_percepts=performance_percepts,
                                  learner_report=parts.learner.report(),
                                  truth_log=truth.takes, earlier_truth_log=truth.earlier,
                                  earlier_world_seeds=truth.earlier_world_seeds)
        specs: Mapping[str, MetricSpec] = parts.evaluator.metric_specs
        metrics = contracts.checked_metrics(parts.evaluator.evaluate(inputs), parts.evaluator, specs)
        reference = score.notes if score is not None else percepts
        if info.melody_metrics and any(n.pitch is not None for n in reference):  # the core's
            metrics, specs = melody_fit.merge_metrics(metrics, specs, melody_fit.common_melody_metrics(
                reference, performance.audio, fitted))
        if plots_dir is not None:
            draw_plots(parts.evaluator, inputs, metrics, plots_dir)
        return RunResult(config, target, score, performance, metrics, specs,
                         parts.learner, inputs, parts, world, dict(parts.learner.artifacts()), truth,
                         heard, fitted)
    except BaseException:
        parts.close()
        raise


def draw_plots(evaluator: Evaluator, inputs: EvaluationInputs, metrics: Mapping[str, float],
               plots_dir: Path) -> None:
    """The evaluator's plots, into ``plots_dir``. A plot that cannot be drawn (a plotting bug, a
    full disk) is one warning, not the run's end: the metrics are measured, and are written."""
    try:
        plots_dir.mkdir(parents=True, exist_ok=True)
        evaluator.plot(inputs, metrics, plots_dir)
    except Exception as exc:  # noqa: BLE001 (anything a plugin's plotting raises)
        log.warning("the plots could not be drawn (%s: %s); the run's results are kept",
                    type(exc).__name__, exception_line(exc, 200))


def _shift(fitted: "melody_fit.FittedMelody | None", transpose: str | int) -> str | int:
    """The score's shift once a score fixed it (heard notes move with the score), else the mode."""
    return fitted.transposition.shift_semitones if fitted is not None else transpose


def fit_target(heard: Sequence[NoteEvent], instrument: Instrument,
               fitted: "melody_fit.FittedMelody | None", transpose: str | int, unplayable: str,
               source: str, heard_by: str | None = None) -> "melody_fit.FittedMelody":
    """The notes ``heard`` in the target, fitted onto the instrument (:func:`_shift`: by the
    score's shift once a score ``fitted`` it); AudioInputError (or, with ``heard_by``,
    PluginError) as :func:`~musician.melody_fit.fit_melody` says it."""
    return melody_fit.fit_melody(heard, instrument, _shift(fitted, transpose), unplayable, source,
                                 "target", shift_from="the score" if fitted is not None else None,
                                 heard_by=heard_by)


def fit_heard_target(heard: Sequence[NoteEvent], instrument: Instrument,
                     fitted: "melody_fit.FittedMelody | None", transpose: str | int,
                     unplayable: str, source: str) -> "melody_fit.FittedMelody":
    """:func:`fit_target` of the notes the learner's own hearing heard in the target after
    exploring. When not one of them can be played though the shift was not the user's own
    number (``auto``, or the score's), that hearing, learnt while exploring, is what failed: a
    PluginError that says so, not a hint at --transpose, which neither causes nor mends it."""
    users_shift = fitted is None and transpose != "auto"  # then the user's number may be the cause
    return fit_target(heard, instrument, fitted, transpose, unplayable, source,
                      None if users_shift else "the learner's hearing")


def _require_notes(heard: tuple, source: str) -> None:
    if not heard:
        raise AudioInputError(f"no notes were heard in the target {source!r}",
                              hint="is it a recording of this instrument's notes?")


def hear_before_exploring(extractor: PerceptExtractor, audio: Audio | None, source: str
                          ) -> tuple[tuple | None, bool]:
    """The target's notes heard before any exploration, cheaply, and whether they are final.

    Heard by the core's transcriber when the plugin's ears decline the target
    (:meth:`PerceptExtractor.hears_target`): those notes are the ones the learner plans from.
    Otherwise heard by the plugin's own untrained ears, unless they need training (PluginError):
    then ``(None, False)``, and the notes are checked after fitting."""
    if audio is None:
        return None, False
    if not extractor.hears_target(audio):
        from musician.hearing import transcribe

        log.info("hearing the target once, with the core's transcriber")
        heard = tuple(transcribe(audio).notes)
        _require_notes(heard, source)
        return heard, True
    try:
        heard = tuple(extractor.extract(audio))
    except PluginError:
        return None, False
    _require_notes(heard, source)
    return heard, False


def default_run_dir(plugin: str) -> Path:
    """``runs/<plugin>/<timestamp>/`` in the current directory."""
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / plugin / stamp


def versions(plugin: PluginInfo) -> dict[str, str]:
    """Versions of the core, the plugin's distribution and key dependencies."""
    out = {"musician": _version("musician"), plugin.distribution: plugin.version,
           "python": platform.python_version()}
    for name in KEY_DEPENDENCIES:
        v = _version(name)
        if v != "not installed":
            out[name] = v
    return out


def _version(dist: str) -> str:
    try:
        return md.version(dist)
    except md.PackageNotFoundError:
        return "not installed"


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically, sorted keys, two-space indent."""
    audio_io.atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def run(registry: PluginRegistry, plugin: str, overrides: list[Mapping[str, Any]], seed: int,
        out_dir: Path | None, target_path: Path | None = None, score_path: Path | None = None,
        progress: Progress = SILENT, force: bool = False,
        learner: str | None = None, transpose: str | int = "auto",
        unplayable: str = "error") -> tuple[Path, RunResult]:
    """Run a plugin and write its run directory; returns ``(run_dir, result)``. ``learner``
    names one of the plugin's learners (``None``: its default); meta.json records it.

    The directory is guarded by :class:`~musician.rundir.RunDirectory` (one run at a time, a
    rerun only with the same plugin, version, learner, config and seed; ``force`` moves it
    aside)."""
    info = registry.get(plugin)
    learner_name = info.learner_name(learner)
    config = resolve_config(info, *overrides, learner=learner_name)
    run_dir = check_out_dir(out_dir if out_dir is not None else default_run_dir(plugin))
    provider = registry.backend_provider(info.backend_name) if info.backend_name else None
    target_path, score_path = inputs_used(info, target_path, score_path)
    code = run_code(registry, info)
    guard = RunDirectory(run_dir, force=force)
    guard.open(run_manifest(info, config, seed, learner_name), clean=False)
    earlier_run = guard.holds_earlier_run()  # kept as it was if this run's inputs are refused
    other_code = provenance.code_differences(meta_value(run_dir, "code"), code) if earlier_run else []
    handler = logging.FileHandler(run_dir / "run.log", encoding="utf-8", delay=True,
                                  errors="backslashreplace")  # an odd name in a message
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    start_wall = time.time()
    start = dt.datetime.now(dt.timezone.utc)
    meta: dict[str, Any] = {"plugin": plugin, "learner": learner_name, "seed": seed,
                            "versions": versions(info), "code": code,
                            "start_time": start.isoformat(), "status": "running",
                            "target": str(target_path or ""), "score": str(score_path or ""),
                            "pid": os.getpid(), "after_interrupted_run": guard.was_interrupted}
    if provider is not None:
        meta["backend"] = {"name": info.backend_name, "plugin": provider.name,
                           "distribution": provider.distribution, "version": provider.version}
    if guard.moved_aside is not None:
        meta["previous_run_moved_to"] = str(guard.moved_aside)
    started = False

    def begin_outputs() -> None:
        """The inputs are accepted: clear the last run's outputs, record this run's (meta.json,
        config.json, run.log from here on; a rerun refused before this adds nothing to them)."""
        nonlocal started
        if started:
            return
        started = True  # from here on, meta.json says how this run ended
        write_json(run_dir / "meta.json", meta)
        write_json(run_dir / "config.json", to_dict(config))
        guard.remove_stale_outputs()
        root.addHandler(handler)
        (run_dir / "run.log").touch()  # there even where logging's level lets no record through
        log.info("running plugin %s with seed %d into %s", plugin, seed, run_dir)
        if other_code:
            log.warning("the earlier run in %s was made with other code (%s differs): what this "
                        "run reuses of its experience comes from that code", run_dir,
                        ", ".join(other_code))

    try:
        if not earlier_run:
            begin_outputs()
        result = run_pipeline(registry, info, config, seed, run_dir / "experience", target_path,
                              score_path, progress, model_dir=run_dir / "model",
                              plots_dir=run_dir / "plots", learner=learner_name,
                              transpose=transpose, unplayable=unplayable,
                              truth_path=run_dir / TRUTH_FILE, before_exploring=begin_outputs)
        try:
            write_json(run_dir / "metrics.json", result.metrics)  # first: what was measured
            audio_dir = run_dir / "audio"
            target_audio = result.target.audio
            if target_audio is None and result.target.percepts:
                log.info("the target is a score: audio/target.wav is that score rendered by the "
                         "instrument's audio model, for listening")
                target_audio = result.components.instrument.render(
                    Score(result.target.percepts), np.random.default_rng(seed))
            if target_audio is not None:
                audio_io.write_audio(audio_dir / "target.wav", target_audio)
            if result.target.audio is not None:  # what the robot heard in it, through its ears
                audio_io.write_score(run_dir / "heard.mid", Score(result.heard))
            audio_io.write_audio(audio_dir / "performance.wav", result.performance.audio)
            for name, audio in result.artifacts.items():
                audio_io.write_audio(audio_dir / f"{name}.wav", audio)
            write_json(run_dir / "metric_specs.json",
                       {k: dataclasses.asdict(v) for k, v in result.metric_specs.items()})
            write_json(run_dir / NOTES_FILE, notes_record(
                result.target.percepts, result.evaluation.performance_percepts))
        finally:
            result.components.close()
        meta["status"] = "finished"
        return run_dir, result
    except BaseException as exc:
        # Ctrl-C or SIGTERM (Terminated) stop a run; a SystemExit is a failure (a plugin's own
        # sys.exit(1)); an interrupted sweep marks the cells it stopped itself
        meta["status"] = ("interrupted" if isinstance(exc, KeyboardInterrupt)
                          else f"failed: {type(exc).__name__}: {exc}")
        if out_of_space(exc):  # the machine's state, not a bug: say where, and how to go on
            raise OutputError(f"cannot write the run's files in {str(run_dir)!r}: "
                              f"{exc.strerror or exception_line(exc)}",
                              hint="free space on that device; the same command then goes on "
                                   "from the run's experience") from exc
        raise
    finally:
        if started:  # a rerun refused before exploring leaves the earlier run's files as they were
            end = dt.datetime.now(dt.timezone.utc)
            meta["end_time"] = end.isoformat()
            meta["wall_time_s"] = round(time.time() - start_wall, 3)
            write_json(run_dir / "meta.json", meta)
            write_report(run_dir, info)
        root.removeHandler(handler)
        handler.close()
        guard.close()


def write_report(run_dir: Path, info: PluginInfo) -> None:
    """Write ``run_dir/report.html`` and log its time; a failure only logs a warning."""
    started, started_cpu = time.perf_counter(), time.process_time()
    try:
        from musician.report import write_run_report

        write_run_report(run_dir, plugin=info)
    except Exception as exc:  # the report must never mask the run's own result or error
        log.warning("report.html could not be written: %s", exception_line(exc))
        return
    log.info("report written in %.2f s (%.2f s of CPU)", time.perf_counter() - started,
             time.process_time() - started_cpu)
