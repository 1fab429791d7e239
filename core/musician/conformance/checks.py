"""The conformance checks: plain functions over a :class:`CheckContext`.

Each check raises :class:`AssertionError` (or any exception) to fail and :class:`CheckSkipped` to
be skipped. :func:`generate_checks` picks the checks that apply to what a plugin declares, as
scikit-learn's ``check_estimator`` does per estimator capability: a plugin that only provides
backends gets the backend checks; a runnable plugin gets the full set.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from musician.config import build_config
from musician.errors import AudioInputError, ConfigError, MusicianError, SimulationError
from musician.interfaces import Instrument, Learner, ModelPart, PhysicsBackend
from musician.registry import COMPONENT_KINDS, PluginInfo, PluginRegistry
from musician.types import Audio, GroundTruth, NoteEvent, Score, Take

ONSET_TOLERANCE_S = 0.020
"""How far a recovered onset may be from the rendered one, in seconds."""


class CheckSkipped(Exception):
    """Raised by a check that does not apply."""


@dataclass
class CheckContext:
    """What checks share: the plugin, and the (cached) results of small pipeline runs."""

    registry: PluginRegistry
    info: PluginInfo
    workdir: Path
    _runs: dict[Any, Any] = field(default_factory=dict)

    def config(self) -> Any:
        """The plugin's config with its check overrides (small and fast)."""
        return build_config(self.info.config_class, self.info.check_overrides)

    def pipeline(self, index: int = 0, learner: str | None = None) -> Any:
        """A pipeline run with seed 0 on the check config (run ``index`` is a fresh repeat) with
        learner ``learner`` (``None``: the plugin's default learner)."""
        name = self.info.learner_name(learner)
        key = index if name == self.info.default_learner else (index, name)
        if key not in self._runs:
            from musician.runner import run_pipeline

            workdir = self.workdir / (f"run{index}" if key == index else f"run{index}-{name}")
            workdir.mkdir(parents=True, exist_ok=True)
            self._runs[key] = run_pipeline(self.registry, self.info, self.config(), seed=0,
                                           workdir=workdir / "experience", learner=name)
        return self._runs[key]

    def close(self) -> None:
        """Close every component the runs built."""
        for result in self._runs.values():
            result.components.close()


Check = Callable[[CheckContext], None]


# ---- registration ---------------------------------------------------------------------------


def check_components_registered(ctx: CheckContext) -> None:
    """Every component is registered and implements its interface."""
    for kind, interface in COMPONENT_KINDS.items():
        cls = ctx.info.components.get(kind)
        assert cls is not None, f"no {kind} registered"
        assert issubclass(cls, interface), f"{kind} {cls!r} is not a {interface.__name__}"
    assert ctx.info.config_class is not None, "no config registered"
    assert ctx.info.backend_name, "no backend named with uses_backend()"
    ctx.registry.backend_class(ctx.info.backend_name)


def check_config_validation(ctx: CheckContext) -> None:
    """The config builds from its defaults, and bad keys or values raise ConfigError."""
    cls = ctx.info.config_class
    build_config(cls)
    try:
        build_config(cls, {"no_such_key_for_conformance": 1})
    except ConfigError as exc:
        assert "valid keys" in exc.message, "an unknown key must list the valid keys"
    else:
        raise AssertionError("an unknown config key was accepted")
    numeric = [f for f in dataclasses.fields(cls) if f.type in (int, float, "int", "float")]
    if numeric:
        try:
            build_config(cls, {numeric[0].name: "not-a-number"})
        except ConfigError as exc:
            assert numeric[0].name in exc.message, "a type error must name the key"
        else:
            raise AssertionError(f"config key {numeric[0].name!r} accepted 'not-a-number'")


# ---- instrument ----------------------------------------------------------------------------


def _small_score(instrument: Instrument, n: int = 3, spacing_s: float = 1.0) -> Score:
    notes = list(instrument.notes)
    picks = [notes[int(i)] for i in np.linspace(0, len(notes) - 1, min(n, len(notes)))]
    return Score(tuple(NoteEvent(0.5 + i * spacing_s, p, 90.0, 0.5) for i, p in enumerate(picks)))


def check_instrument_declares_notes_and_limits(ctx: CheckContext) -> None:
    """The instrument names its notes (ascending MIDI integers) and a positive force limit."""
    instrument = ctx.pipeline().components.instrument
    notes = instrument.notes
    assert len(notes) > 0, "no notes"
    assert all(isinstance(n, (int, np.integer)) and 0 <= n <= 127 for n in notes), notes
    assert list(notes) == sorted(set(notes)), "notes must be ascending and unique"
    assert len(instrument.note_names) == len(notes)
    assert math.isfinite(instrument.safety.max_contact_force_n) and instrument.safety.max_contact_force_n > 0


def check_instrument_audio(ctx: CheckContext) -> None:
    """The audio model gives finite float32 mono audio at the declared rate."""
    instrument = ctx.pipeline().components.instrument
    audio = instrument.render(_small_score(instrument), np.random.default_rng(0))
    assert isinstance(audio, Audio), f"render returned {type(audio).__name__}"
    assert audio.samples.dtype == np.float32 and audio.samples.ndim == 1
    assert audio.sample_rate == instrument.sample_rate, (audio.sample_rate, instrument.sample_rate)
    assert np.all(np.isfinite(audio.samples)), "audio has NaN or inf"
    assert audio.peak() > 1e-4, "the rendered notes are silent"


def check_actuator_action_steps_safely(ctx: CheckContext) -> None:
    """An action sampled from the actuator's space steps the physics without NaN and within the
    instrument's safety limit."""
    result = ctx.pipeline()
    world, actuator = result.world, result.components.actuator
    space = actuator.action_space
    space.seed(0)
    action = space.sample()
    assert space.contains(action)
    world.reset(0)
    world.perform([(0.0, action)], duration_s=actuator.command_duration_s(action) + 0.2)
    truth = world.last_truth
    state = world.backend.joint_state()
    assert np.all(np.isfinite(state.positions)) and np.all(np.isfinite(state.velocities))
    limit = result.components.instrument.safety.max_contact_force_n
    assert truth.max_contact_force_n <= limit, (
        f"contact force {truth.max_contact_force_n:.2f} N exceeds the limit {limit:.2f} N")


# ---- percepts ------------------------------------------------------------------------------


def check_percepts_recover_rendered_notes(ctx: CheckContext) -> None:
    """The (trained) percept extractor hears notes the instrument itself rendered: pitch exact,
    onset within 20 ms."""
    result = ctx.pipeline()
    instrument = result.components.instrument
    extractor = result.learner.extractor() or result.components.extractor
    score = _small_score(instrument)
    heard = extractor.extract(instrument.render(score, np.random.default_rng(1)))
    assert len(heard) == len(score), f"rendered {len(score)} notes, heard {len(heard)}: {heard}"
    for want, got in zip(score, heard):
        assert got.pitch == want.pitch, f"pitch {got.pitch} heard for {want.pitch}"
        assert abs(got.onset_s - want.onset_s) <= ONSET_TOLERANCE_S, (
            f"onset {got.onset_s:.3f} s heard for {want.onset_s:.3f} s")


def check_bad_audio_raises(ctx: CheckContext) -> None:
    """Silent or empty audio raises AudioInputError from the percept extractor."""
    result = ctx.pipeline()
    extractor = result.learner.extractor() or result.components.extractor
    rate = result.components.instrument.sample_rate
    for audio in (Audio.silence(1.0, rate), Audio(np.zeros(0, np.float32), rate)):
        try:
            extractor.extract(audio)
        except AudioInputError:
            continue
        raise AssertionError(f"extract() accepted {audio!r} without AudioInputError")


# ---- evaluator -----------------------------------------------------------------------------


def _self_inputs(result: Any):
    """Evaluation inputs in which the performance is the target itself."""
    inputs = result.evaluation
    target = inputs.target
    score = inputs.score if inputs.score is not None else Score(target.percepts)
    instrument = result.components.instrument
    excitations = tuple(instrument.nominal_excitation(n) for n in score if n.pitch is not None)
    audio = target.audio if target.audio is not None else instrument.render(score, np.random.default_rng(0))
    performance = Take(audio)
    return replace(inputs, performance=performance, performance_percepts=tuple(target.percepts),
                   score=score, truth=GroundTruth(excitations, 0.0, audio.duration_s,
                                                  dict(inputs.truth.extra)))


def check_evaluator_scores_target_against_itself_as_perfect(ctx: CheckContext) -> None:
    """A target scored against itself is perfect on every metric that declares a perfect value."""
    result = ctx.pipeline()
    evaluator = result.components.evaluator
    metrics = evaluator.evaluate(_self_inputs(result))
    specs = evaluator.metric_specs
    wrong = []
    for name, spec in specs.items():
        if spec.perfect is None or name not in metrics:
            continue
        value = metrics[name]
        if value is None or not np.isclose(float(value), spec.perfect, atol=1e-6):
            wrong.append(f"{name}={value} (perfect {spec.perfect})")
    assert not wrong, "not perfect against itself: " + ", ".join(wrong)


def check_metrics_documented_and_serialisable(ctx: CheckContext, learner: str | None = None) -> None:
    """metrics.json is flat, JSON-serialisable, and every key is documented with unit and
    direction."""
    result = ctx.pipeline(0, learner)
    specs = result.metric_specs
    text = json.dumps(result.metrics, allow_nan=True)
    back = json.loads(text)
    assert back.keys() == result.metrics.keys()
    for key, value in result.metrics.items():
        assert isinstance(value, (int, float, bool, str, type(None))), f"{key} is {type(value).__name__}"
        assert key in specs, f"metric {key!r} is not documented in metric_specs"
        assert specs[key].unit, f"metric {key!r} has no unit"


def check_same_seed_same_audio_and_metrics(ctx: CheckContext) -> None:
    """Two runs with the same seed give identical performance audio and metrics."""
    first, second = ctx.pipeline(0), ctx.pipeline(1)
    assert first.performance.audio == second.performance.audio, "performance audio differs"
    assert json.dumps(first.metrics, sort_keys=True) == json.dumps(second.metrics, sort_keys=True), (
        "metrics differ between two runs with the same seed")


def check_learner_save_load_acts_identically(ctx: CheckContext, learner: str | None = None) -> None:
    """A learner saved and loaded plans identically."""
    result = ctx.pipeline(0, learner)
    directory = ctx.workdir / f"saved_model-{ctx.info.learner_name(learner)}"
    directory.mkdir(parents=True, exist_ok=True)
    result.learner.save(directory)
    parts = result.components
    fresh: Learner = ctx.info.learner_class(learner)(parts.config, parts.instrument,
                                                     parts.actuator, parts.extractor)
    fresh.load(directory)
    before = result.learner.plan(result.target)
    after = fresh.plan(result.target)
    assert _plans_equal(before, after), "plans differ after save and load"


def check_learner_load_rejects_bad_directory(ctx: CheckContext, learner: str | None = None) -> None:
    """Loading a model from a directory that holds none raises a musician error."""
    parts = ctx.pipeline(0, learner).components
    fresh: Learner = ctx.info.learner_class(learner)(parts.config, parts.instrument,
                                                     parts.actuator, parts.extractor)
    empty = ctx.workdir / "empty_model"
    empty.mkdir(parents=True, exist_ok=True)
    try:
        fresh.load(empty)
    except MusicianError:
        return
    raise AssertionError("load() of an empty directory did not raise a musician error")


def check_close_twice_is_safe(ctx: CheckContext) -> None:
    """Closing components twice raises nothing."""
    config = ctx.config()
    for kind in ("instrument", "actuator"):
        component = ctx.info.component(kind)(config)
        component.close()
        component.close()
    backend = ctx.registry.backend_class(ctx.info.backend_name)()
    backend.close()
    backend.close()


def _plans_equal(a: Any, b: Any) -> bool:
    try:
        return json.dumps(_plain(a), sort_keys=True) == json.dumps(_plain(b), sort_keys=True)
    except TypeError:
        return repr(a) == repr(b)


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _plain(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# ---- backends ------------------------------------------------------------------------------


def _backend_check(name: str) -> list[tuple[str, Check]]:
    def check_backend_interface(ctx: CheckContext) -> None:
        cls = ctx.info.backends[name]
        assert issubclass(cls, PhysicsBackend)
        assert not getattr(cls, "__abstractmethods__", None)

    def check_backend_close_twice(ctx: CheckContext) -> None:
        backend = ctx.info.backends[name]()
        backend.close()
        backend.close()

    def check_backend_bad_model_raises(ctx: CheckContext) -> None:
        def broken_builder(client_id: int) -> None:
            raise ValueError("deliberately broken model")

        part = ModelPart("broken", mjcf={"worldbody": "<body name='x'><geom type='nosuchtype'/></body>"},
                         pybullet=broken_builder)
        backend = ctx.info.backends[name]()
        try:
            backend.load([part])
        except SimulationError:
            return
        finally:
            backend.close()
        raise AssertionError("loading a broken model did not raise SimulationError")

    def check_backend_steps_and_resets(ctx: CheckContext) -> None:
        backend = ctx.info.backends[name]()
        try:
            backend.load([ModelPart("empty")], timestep_s=0.002)
            backend.reset(0)
            backend.step(10)
            assert abs(backend.time_s - 0.02) < 1e-9, f"time after 10 steps of 2 ms: {backend.time_s}"
            backend.reset(0)
            assert backend.time_s == 0.0, "reset() did not return to time 0"
        finally:
            backend.close()

    return [(f"backend[{name}]_implements_interface", check_backend_interface),
            (f"backend[{name}]_steps_and_resets", check_backend_steps_and_resets),
            (f"backend[{name}]_close_twice_is_safe", check_backend_close_twice),
            (f"backend[{name}]_bad_model_raises_simulation_error", check_backend_bad_model_raises)]


# ---- generation ----------------------------------------------------------------------------

RUNNABLE_CHECKS: tuple[Check, ...] = (
    check_components_registered,
    check_config_validation,
    check_instrument_declares_notes_and_limits,
    check_instrument_audio,
    check_actuator_action_steps_safely,
    check_percepts_recover_rendered_notes,
    check_bad_audio_raises,
    check_evaluator_scores_target_against_itself_as_perfect,
    check_metrics_documented_and_serialisable,
    check_same_seed_same_audio_and_metrics,
    check_learner_save_load_acts_identically,
    check_learner_load_rejects_bad_directory,
    check_close_twice_is_safe,
)


LEARNER_CHECKS: tuple[Callable[..., None], ...] = (
    check_metrics_documented_and_serialisable,
    check_learner_save_load_acts_identically,
    check_learner_load_rejects_bad_directory,
)
"""Checks run once more for every learner besides the default (named ``learner[NAME]_...``)."""


def generate_checks(info: PluginInfo) -> list[tuple[str, Check]]:
    """The checks that apply to what ``info`` declares, as ``(name, function)`` pairs."""
    checks: list[tuple[str, Check]] = []
    for name in sorted(info.backends):
        checks.extend(_backend_check(name))
    if info.components or info.config_class is not None:
        checks.extend((c.__name__.removeprefix("check_"), c) for c in RUNNABLE_CHECKS)
        for learner in info.learners:
            if learner != info.default_learner:
                checks.extend((f"learner[{learner}]_{c.__name__.removeprefix('check_')}",
                               functools.partial(c, learner=learner)) for c in LEARNER_CHECKS)
    return checks


def new_context(registry: PluginRegistry, info: PluginInfo) -> CheckContext:
    """A check context with its own temporary directory."""
    return CheckContext(registry, info, Path(tempfile.mkdtemp(prefix=f"musician-check-{info.name}-")))


