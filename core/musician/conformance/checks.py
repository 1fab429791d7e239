"""The conformance checks: plain functions over a :class:`CheckContext`, each guarding one kind of
mistake (its docstring's first line says which; ``musician check --list`` prints them).

A check raises :class:`AssertionError` (or any exception) to fail, :class:`CheckSkipped` when it
does not apply and :class:`NotRun` when something it needs failed. :func:`generate_checks` picks
the checks that apply to what a plugin declares, as scikit-learn's ``check_estimator`` does per
estimator capability: a plugin that only provides backends gets the backend checks; a runnable
plugin gets the static checks (no simulation of the pipeline: registration, config, metric specs,
audio model, the model loading in its backend), then the pipeline checks, which share one small
pipeline run and run only if the static checks they need passed.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from musician.config import build_config, to_dict
from musician.domains import domain_fields
from musician.errors import AudioInputError, ConfigError, MusicianError, SimulationError, TruthAccessError
from musician.interfaces import Instrument, Learner, ModelPart, PhysicsBackend
from musician.conformance.context import CheckContext, CheckSkipped, NotRun, describe
from musician.conformance import probes
from musician.reference_audio import harmonic_tones
from musician.registry import COMPONENT_KINDS, PluginInfo, PluginRegistry
from musician.types import Audio, GroundTruth, MetricSpec, NoteEvent, Score, Take

ONSET_TOLERANCE_S = 0.020
"""How far a recovered onset may be from the rendered one, in seconds."""

FOREIGN_ONSET_TOLERANCE_S = 0.030
"""The same for core-rendered tones, whose attack differs from the instrument's, in seconds."""

Check = Callable[[CheckContext], None]


@dataclass(frozen=True)
class CheckSpec:
    """One check: its name, what it guards (one line), its stage and what it needs."""

    name: str
    function: Check
    stage: str
    """``"static"`` (no pipeline run), ``"pipeline"`` or ``"backend"``."""
    needs: tuple[str, ...] = ()
    """Checks that must pass first; if one failed, this one is not run."""

    @property
    def guards(self) -> str:
        """The first line of the check's docstring."""
        return " ".join((self.function.__doc__ or "").strip().split("\n\n")[0].split())

    def __iter__(self):  # ``for name, function in generate_checks(info)`` keeps working
        return iter((self.name, self.function))


# ---- static: registration and config ---------------------------------------------------------


def check_components_registered(ctx: CheckContext) -> None:
    """Every component is registered, implements its interface, and the backend named with
    uses_backend() exists."""
    for kind, interface in COMPONENT_KINDS.items():
        cls = ctx.info.components.get(kind)
        assert cls is not None, f"no {kind} registered (registrar.{kind}(...))"
        assert issubclass(cls, interface), f"{kind} {cls!r} is not a {interface.__name__}"
    assert ctx.info.config_class is not None, "no config registered (registrar.config(...))"
    assert ctx.info.backend_name, ("no physics backend named: call registrar.uses_backend(\"mujoco\") "
                                   "or another registered backend's name")
    ctx.registry.backend_class(ctx.info.backend_name)


def check_config_validation(ctx: CheckContext) -> None:
    """The config builds from its defaults, every default is of its field's type, the resolved
    config (config.json) builds the same config again, every numeric field declares its Range,
    and unknown keys or ill-typed values raise ConfigError naming the key."""
    cls = ctx.info.config_class
    if cls is None:
        raise NotRun("no config is registered (see components_registered)")
    # the defaults' types and ranges were checked when the plugin loaded (a plugin that got
    # here passed musician.config_defaults.check_config_defaults)
    defaults = build_config(cls)
    try:
        again = build_config(cls, to_dict(defaults))
    except ConfigError as exc:
        raise AssertionError(f"the resolved defaults (config.json) do not build again: {exc.message}") from None
    assert again == defaults, "the resolved defaults (config.json) build a different config"
    try:
        build_config(cls, {"no_such_key_for_conformance": 1})
    except ConfigError as exc:
        assert "valid keys" in exc.message, ("an unknown key must list the valid keys (or, for a "
                                             "large config, the nearest and where all are)")
    else:
        raise AssertionError("an unknown config key was accepted")
    numeric = [fd for fd in domain_fields(cls) if fd.hint in (int, float)]
    if numeric:
        try:
            build_config(cls, {numeric[0].key: "not-a-number"})
        except ConfigError as exc:
            assert numeric[0].key in exc.message, "a type error must name the key"
        else:
            raise AssertionError(f"config key {numeric[0].key!r} accepted 'not-a-number'")
    for fd in domain_fields(cls):  # NaN is never a valid value (musician.domains)
        if fd.hint is float:
            try:
                build_config(cls, {fd.key: "nan"})
            except ConfigError as exc:
                assert fd.key in exc.message, "a domain error must name the key"
            else:
                raise AssertionError(f"config key {fd.key!r} accepted NaN")
    bare = [fd.key for fd in domain_fields(cls) if not fd.declared]
    assert not bare, (
        f"numeric config field(s) of {cls.__name__} without a declared range: {', '.join(bare)} "
        "(declare each in its hint, e.g. `mass_kg: Annotated[float, Range(gt=0, le=1)] = 0.05`, "
        "with `from typing import Annotated` and `from musician.domains import Range`)")


def check_overrides_are_config_keys(ctx: CheckContext) -> None:
    """The check_overrides registered for the kit are keys and values of the config."""
    if ctx.info.config_class is None:
        raise NotRun("no config is registered (see components_registered)")
    try:
        build_config(ctx.info.config_class, ctx.info.check_overrides)
    except ConfigError as exc:
        raise AssertionError(f"check_overrides: {exc.message}") from None


def check_metric_specs_documented(ctx: CheckContext) -> None:
    """Every metric spec has a unit, a description, a direction (True, False or None) and a
    finite perfect value or None."""
    config = ctx.config()
    evaluator = ctx.info.component("evaluator")(config, ctx.info.component("instrument")(config))
    specs = evaluator.metric_specs
    assert len(specs) > 0, "metric_specs is empty"
    for name, spec in specs.items():
        assert isinstance(name, str) and name, f"metric name {name!r} is not a string"
        assert isinstance(spec, MetricSpec), f"metric {name!r}: {spec!r} is not a MetricSpec"
        assert spec.unit, f"metric {name!r} has no unit"
        assert spec.description, f"metric {name!r} has no description"
        assert spec.higher_is_better in (True, False, None), (
            f"metric {name!r}: higher_is_better must be True, False or None")
        assert spec.perfect is None or (isinstance(spec.perfect, (int, float))
                                        and math.isfinite(spec.perfect)), (
            f"metric {name!r}: perfect must be a finite number or None, got {spec.perfect!r}")


# ---- static: instrument, actuator, backend ---------------------------------------------------


def _small_score(instrument: Instrument, n: int = 3, spacing_s: float = 1.0) -> Score:
    notes = list(instrument.notes)
    picks = [notes[int(round(i))] for i in np.linspace(0, len(notes) - 1, n)]
    return Score(tuple(NoteEvent(0.5 + i * spacing_s, p, 90.0, 0.5) for i, p in enumerate(picks)))


def check_instrument_declares_notes_and_limits(ctx: CheckContext) -> None:
    """The instrument names its notes (ascending MIDI integers) and a positive force limit."""
    instrument = ctx.component("instrument")
    notes = instrument.notes
    assert len(notes) > 0, "no notes"
    assert all(isinstance(n, (int, np.integer)) and 0 <= n <= 127 for n in notes), notes
    assert list(notes) == sorted(set(notes)), "notes must be ascending and unique"
    assert len(instrument.note_names) == len(notes)
    limit = instrument.safety.max_contact_force_n
    assert math.isfinite(limit) and limit > 0, f"max_contact_force_n must be positive, got {limit}"


def check_instrument_audio(ctx: CheckContext) -> None:
    """The audio model gives finite, audible float32 mono audio at the declared rate,
    identical for the same seed."""
    instrument = ctx.component("instrument")
    score = _small_score(instrument)
    audio = instrument.render(score, np.random.default_rng(0))
    assert isinstance(audio, Audio), f"render returned {type(audio).__name__}"
    assert audio.samples.dtype == np.float32 and audio.samples.ndim == 1
    assert audio.sample_rate == instrument.sample_rate, (
        f"audio at {audio.sample_rate} Hz, but the instrument declares {instrument.sample_rate} Hz")
    assert np.all(np.isfinite(audio.samples)), "audio has NaN or inf"
    assert audio.peak() > 1e-4, "the rendered notes are silent"
    again = instrument.render(score, np.random.default_rng(0))
    assert again == audio, ("the audio model is not deterministic: two renders with the same seed "
                            "differ (draw every random number from the rng argument)")


def check_model_loads_in_declared_backend(ctx: CheckContext) -> None:
    """The instrument's and actuator's models load in the declared backend, and every name the
    plugin uses there exists: safety bodies, springs, motors, controls, bodies read while
    listening and sensing. An actuator that declares ``sensor_names`` gives, through
    ``sense_values``, exactly ``sense()``'s readings in that order."""
    config = ctx.config()
    instrument, actuator = ctx.component("instrument"), ctx.component("actuator")
    backend = ctx.registry.backend_class(ctx.info.backend_name)()
    from musician.world import World

    try:
        world = World(backend, instrument, actuator, seed=0,
                      timestep_s=float(getattr(config, "timestep_s", 0.001)))
        joints = set(backend.joint_names())
        for part in (instrument.model(), actuator.model()):
            for kind, names in (("spring", part.joint_springs), ("position motor", part.position_motors)):
                unknown = sorted(set(names) - joints)
                assert not unknown, (f"model part {part.name!r}: {kind} joint(s) "
                                     f"{', '.join(map(repr, unknown))} are not in the scene; "
                                     f"joints: {', '.join(sorted(joints)) or 'none'}")
        for body in instrument.safety_bodies or ():
            try:
                backend.body_position(body)
            except MusicianError as exc:
                raise AssertionError(f"safety body {body!r} is not in the scene: {describe(exc)}") from None
        backend.max_contact_force_n(instrument.safety_bodies)
        space = actuator.action_space
        space.seed(0)
        command = space.sample()
        for what, controls in (("idle_controls()", lambda: actuator.idle_controls(backend)),
                               ("controls(a sampled command, 0 s)",
                                lambda: actuator.controls(command, 0.0, backend))):
            values = dict(controls())
            try:
                if values:
                    backend.set_controls(values)
            except MusicianError as exc:
                raise AssertionError(f"the backend refused the controls of actuator.{what}: "
                                     f"{describe(exc)}") from None
        backend.step(1)
        instrument.listen(backend)
        readings = actuator.sense(backend)
        names = getattr(actuator, "sensor_names", None)
        if names is not None:  # the World records sense_values under these names instead
            given = actuator.sense_values(backend)
            values = np.array([float(v) for v in given])
            assert tuple(names) == tuple(readings), (
                f"actuator.sensor_names {tuple(names)} are not the names of sense() "
                f"{tuple(readings)}, in order")
            assert np.array_equal(values, [float(v) for v in readings.values()], equal_nan=True), (
                "actuator.sense_values() differs from sense()'s values in the same state")
            is_view = isinstance(given, np.ndarray) and given.base is not None
            assert given is not actuator.sense_values(backend) and not is_view, (
                "actuator.sense_values() must return a new sequence of floats each call, not "
                "a view or a reused one (the World keeps it until the take ends)")
        instrument.finish(backend)
        world.reset(0)
    finally:
        backend.close()
        instrument.close()
        actuator.close()


def check_close_twice_is_safe(ctx: CheckContext) -> None:
    """Closing the instrument, the actuator and the backend twice raises nothing."""
    for kind in ("instrument", "actuator"):
        component = ctx.component(kind)
        component.close()
        component.close()
    backend = ctx.registry.backend_class(ctx.info.backend_name)()
    backend.close()
    backend.close()


# ---- pipeline ---------------------------------------------------------------------------------


def check_pipeline_runs(ctx: CheckContext) -> None:
    """explore, fit, hear, plan, perform and evaluate run on the check config (the cause of a
    failure is reported here, once)."""
    failure = ctx.pipeline_failure()
    if failure is None:
        return
    if failure.root_check != "pipeline_runs":
        raise NotRun(f"the cause is reported by {failure.root_check}")
    raise AssertionError(f"the pipeline failed: {describe(failure.error)}")


def check_learner_cannot_read_ground_truth(ctx: CheckContext, learner: str | None = None) -> None:
    """The learner explores and performs without reading ground truth (the world it gets raises
    TruthAccessError on world.truth_log and world.last_truth)."""
    failure = ctx.pipeline_failure(0, learner)
    if failure is not None and isinstance(failure.error, TruthAccessError):
        raise AssertionError(f"the learner read ground truth: {describe(failure.error)}")
    world = ctx.pipeline(0, learner).world
    for name in ("truth_log", "last_truth"):
        try:
            getattr(world, name)
        except TruthAccessError:
            continue
        raise AssertionError(f"the world handed to the learner exposes {name}")


def _probe_takes(ctx: CheckContext) -> list[tuple[str, Any, GroundTruth]]:
    """Each probe action played alone from a reset: ``(label, action, truth)``."""
    def make() -> list[tuple[str, Any, GroundTruth]]:
        result = ctx.pipeline()
        world, actuator, truth = result.world, result.components.actuator, result.truth
        out = []
        for label, action in probes.probe_actions(actuator.action_space):
            world.reset(0)
            world.perform([(0.0, action)], duration_s=actuator.command_duration_s(action) + 0.2)
            out.append((label, action, truth.last))
        return out

    return ctx.shared("probe_takes", make)


def check_safety_limits_hold_over_the_action_space(ctx: CheckContext) -> None:
    """The contact force stays within the instrument's safety limit at the corners of the action
    space and over seeded random actions."""
    takes = _probe_takes(ctx)
    limit = ctx.pipeline().components.instrument.safety.max_contact_force_n
    over = [(label, t.max_contact_force_n) for label, _, t in takes if t.max_contact_force_n > limit]
    if over:
        label, force = max(over, key=lambda lf: lf[1])
        raise AssertionError(
            f"{len(over)} of {len(takes)} probe actions exceed the safety limit of {limit:.2f} N; "
            f"the worst, {label}, gives {force:.2f} N (hint: a limit must hold for every action "
            f"the actuator accepts: raise SafetyLimits.max_contact_force_n to what the instrument "
            f"takes, or narrow the action space)")


def check_some_action_excites_the_instrument(ctx: CheckContext) -> None:
    """At least one action (a corner of the action space or a random one) sounds the
    instrument."""
    takes = _probe_takes(ctx)
    if not any(t.excitations for _, _, t in takes):
        raise AssertionError(
            f"none of {len(takes)} probe actions (corners of the action space and seeded random "
            f"actions) excited the instrument: Instrument.listen() reported no excitation "
            f"(hint: do the actuator's controls reach the instrument's model?)")


def _hearing(result: Any):
    return result.learner.extractor() or result.components.extractor


def check_percepts_recover_rendered_notes(ctx: CheckContext) -> None:
    """The (trained) percept extractor hears notes the instrument itself rendered: pitch exact,
    onset within 20 ms."""
    result = ctx.pipeline()
    instrument = result.components.instrument
    score = _small_score(instrument)
    heard = _hearing(result).extract(instrument.render(score, np.random.default_rng(1)))
    _assert_heard(score, heard, ONSET_TOLERANCE_S, "the instrument's own render")


def check_percepts_hear_core_rendered_tones(ctx: CheckContext) -> None:
    """The percept extractor hears audio the plugin did not make: core-rendered decaying harmonic
    tones of the instrument's notes, onsets within 30 ms."""
    result = ctx.pipeline()
    instrument = result.components.instrument
    score = _small_score(instrument)
    audio = harmonic_tones(score, instrument.sample_rate)
    heard = _hearing(result).extract(audio)
    pitched = all(n.pitch is not None for n in result.target.percepts)
    _assert_heard(score, heard, FOREIGN_ONSET_TOLERANCE_S,
                  "core-rendered harmonic tones (musician.reference_audio)", check_pitch=pitched)


def _assert_heard(score: Score, heard: list[NoteEvent], tolerance_s: float, what: str,
                  check_pitch: bool = True) -> None:
    assert len(heard) == len(score), (
        f"{what} contain {len(score)} note(s) at {[round(n.onset_s, 3) for n in score]} s; "
        f"heard {len(heard)}: {[(round(n.onset_s, 3), n.pitch) for n in heard]}")
    for want, got in zip(score, heard):
        if check_pitch:
            assert got.pitch == want.pitch, f"in {what}: pitch {got.pitch} heard for {want.pitch}"
        assert abs(got.onset_s - want.onset_s) <= tolerance_s, (
            f"in {what}: onset {got.onset_s:.3f} s heard for {want.onset_s:.3f} s "
            f"(tolerance {1000 * tolerance_s:.0f} ms)")


def check_bad_audio_raises(ctx: CheckContext) -> None:
    """Silent or empty audio raises AudioInputError from the percept extractor."""
    result = ctx.pipeline()
    rate = result.components.instrument.sample_rate
    for audio in (Audio.silence(1.0, rate), Audio(np.zeros(0, np.float32), rate)):
        try:
            _hearing(result).extract(audio)
        except AudioInputError:
            continue
        raise AssertionError(f"extract() accepted {audio!r} without AudioInputError")


def check_plan_rejects_foreign_targets(ctx: CheckContext, learner: str | None = None) -> None:
    """plan() of a target the instrument cannot play (a pitch outside its notes, an unpitched
    note, no notes) raises a musician error such as TargetError, not a KeyError or a plan."""
    result = ctx.pipeline(0, learner)
    instrument = result.components.instrument
    pitched = all(n.pitch is not None for n in result.target.percepts)
    for what, target in probes.foreign_targets(tuple(instrument.notes), pitched,
                                               instrument.playable):
        try:
            plan = result.learner.plan(target)
        except MusicianError:
            continue
        except Exception as exc:
            raise AssertionError(f"plan() of {what} raised {describe(exc)} (hint: raise "
                                 f"musician.errors.TargetError naming what cannot be played)") from None
        raise AssertionError(f"plan() of {what} returned a plan of {len(plan)} command(s) instead "
                             f"of raising musician.errors.TargetError")


def check_plan_is_deterministic(ctx: CheckContext, learner: str | None = None) -> None:
    """plan() of the same target twice gives the same plan (no unseeded randomness)."""
    result = ctx.pipeline(0, learner)
    first, second = result.learner.plan(result.target), result.learner.plan(result.target)
    assert _plans_equal(first, second), ("two plan() calls on the same target differ: plan() "
                                         "must be deterministic (seed any random draw)")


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


def _not_perfect(metrics: dict, specs: dict) -> list[str]:
    wrong = []
    for name, spec in specs.items():
        if spec.perfect is None or name not in metrics:
            continue
        value = metrics[name]
        try:
            ok = value is not None and bool(np.isclose(float(value), spec.perfect, atol=1e-6))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            wrong.append(f"{name}={value!r} (perfect {spec.perfect})")
    return wrong


def check_evaluator_scores_target_against_itself_as_perfect(ctx: CheckContext) -> None:
    """A target scored against itself is perfect on every metric that declares a perfect value."""
    result = ctx.pipeline()
    evaluator = result.components.evaluator
    wrong = _not_perfect(evaluator.evaluate(_self_inputs(result)), evaluator.metric_specs)
    assert not wrong, "not perfect against itself: " + ", ".join(wrong)


def check_evaluator_judges_against_the_true_score(ctx: CheckContext) -> None:
    """When the true score (--score) differs from what was heard and performed, the evaluator
    scores below perfect (it judges against inputs.score, not the heard notes)."""
    result = ctx.pipeline()
    evaluator = result.components.evaluator
    specs = evaluator.metric_specs
    if not any(s.perfect is not None for s in specs.values()):
        raise CheckSkipped("no metric declares a perfect value")
    inputs = _self_inputs(result)
    wrong_score = probes.differing_score(inputs.score)
    metrics = evaluator.evaluate(replace(inputs, score=wrong_score))
    if not _not_perfect(metrics, specs):
        raise AssertionError(
            f"with a true score that differs from the heard and performed notes ({len(wrong_score)} "
            f"notes, the first {0.3:.1f} s later, instead of {len(inputs.score)}), every metric "
            f"stayed perfect (hint: when inputs.score is given, judge against it, not "
            f"inputs.target.percepts)")


def check_metrics_documented_and_serialisable(ctx: CheckContext, learner: str | None = None) -> None:
    """metrics.json is flat, JSON-serialisable, and every key is documented with unit and
    direction."""
    result = ctx.pipeline(0, learner)
    specs = result.metric_specs
    for key, value in result.metrics.items():
        assert isinstance(value, (int, float, bool, str, type(None))), (
            f"metric {key!r} is a {type(value).__name__} ({value!r}); metrics are numbers, "
            f"booleans, strings or None")
        assert key in specs, f"metric {key!r} is not documented in metric_specs"
        assert specs[key].unit, f"metric {key!r} has no unit"
    back = json.loads(json.dumps(result.metrics, allow_nan=False))
    assert back.keys() == result.metrics.keys()
    raw = result.components.evaluator.evaluate(result.evaluation)  # before NaN became null
    for key, value in raw.items():
        assert not (isinstance(value, (float, np.floating)) and not np.isfinite(value)), (
            f"metric {key!r} is {float(value)}: return None for a metric that cannot be measured "
            "(JSON has no NaN; the runner records it as null with a warning)")


def check_same_seed_same_audio_and_metrics(ctx: CheckContext) -> None:
    """Two runs with the same seed give identical performance audio and metrics."""
    first, second = ctx.pipeline(0), ctx.pipeline(1)
    assert first.performance.audio == second.performance.audio, "performance audio differs"
    assert json.dumps(first.metrics, sort_keys=True) == json.dumps(second.metrics, sort_keys=True), (
        "metrics differ between two runs with the same seed")


# ---- learner persistence -----------------------------------------------------------------------


def _fresh_learner(ctx: CheckContext, learner: str | None = None) -> Learner:
    parts = ctx.pipeline(0, learner).components
    return ctx.info.learner_class(learner)(parts.config, parts.instrument, parts.actuator,
                                           parts.extractor)


def _saved_model(ctx: CheckContext, learner: str | None = None) -> Path:
    name = ctx.info.learner_name(learner)

    def make() -> Path:
        directory = ctx.workdir / f"saved_model-{name}"
        directory.mkdir(parents=True, exist_ok=True)
        ctx.pipeline(0, learner).learner.save(directory)
        return directory

    return ctx.shared(f"saved_model-{name}", make)


def check_learner_save_load_acts_identically(ctx: CheckContext, learner: str | None = None) -> None:
    """A learner saved and loaded plans identically."""
    result = ctx.pipeline(0, learner)
    fresh = _fresh_learner(ctx, learner)
    fresh.load(_saved_model(ctx, learner))
    assert _plans_equal(result.learner.plan(result.target), fresh.plan(result.target)), (
        "plans differ after save and load")


def check_learner_load_rejects_foreign_or_corrupt_model(ctx: CheckContext,
                                                        learner: str | None = None) -> None:
    """load() refuses, with a musician error, an empty directory, a corrupt model and a model of
    another format."""
    saved = _saved_model(ctx, learner)
    for what, directory in probes.spoilt_model_directories(saved, ctx.workdir):
        try:
            _fresh_learner(ctx, learner).load(directory)
        except MusicianError:
            continue
        except Exception as exc:
            raise AssertionError(f"load() of a model directory with {what} raised {describe(exc)}, "
                                 f"not a musician error (hint: raise PluginError for a file it "
                                 f"cannot read)") from None
        raise AssertionError(f"load() accepted a model directory with {what} (hint: check a format "
                             f"tag and raise PluginError for a model it did not write)")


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


def _backend_check(name: str) -> list[CheckSpec]:
    def check_backend_interface(ctx: CheckContext) -> None:
        """The backend class implements every method of musician.PhysicsBackend."""
        cls = ctx.info.backends[name]
        assert issubclass(cls, PhysicsBackend)
        assert not getattr(cls, "__abstractmethods__", None)

    def check_backend_close_twice(ctx: CheckContext) -> None:
        """Closing the backend twice raises nothing."""
        backend = ctx.info.backends[name]()
        backend.close()
        backend.close()

    def check_backend_bad_model_raises(ctx: CheckContext) -> None:
        """A model that cannot be built raises SimulationError, not the engine's own error."""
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
        """An empty scene steps by its timestep and reset() returns to time 0."""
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

    return [CheckSpec(f"backend[{name}]_implements_interface", check_backend_interface, "backend"),
            CheckSpec(f"backend[{name}]_steps_and_resets", check_backend_steps_and_resets, "backend"),
            CheckSpec(f"backend[{name}]_close_twice_is_safe", check_backend_close_twice, "backend"),
            CheckSpec(f"backend[{name}]_bad_model_raises_simulation_error",
                      check_backend_bad_model_raises, "backend")]


# ---- generation ----------------------------------------------------------------------------

_REGISTERED = ("components_registered",)
_LOADS = ("components_registered", "check_overrides_are_config_keys",
          "model_loads_in_declared_backend")
_RUNS = _LOADS + ("pipeline_runs",)

RUNNABLE_CHECKS: tuple[CheckSpec, ...] = (
    CheckSpec("components_registered", check_components_registered, "static"),
    CheckSpec("config_validation", check_config_validation, "static"),
    CheckSpec("check_overrides_are_config_keys", check_overrides_are_config_keys, "static"),
    CheckSpec("metric_specs_documented", check_metric_specs_documented, "static", _REGISTERED),
    CheckSpec("instrument_declares_notes_and_limits", check_instrument_declares_notes_and_limits,
              "static", _REGISTERED),
    CheckSpec("instrument_audio", check_instrument_audio, "static", _REGISTERED),
    CheckSpec("model_loads_in_declared_backend", check_model_loads_in_declared_backend, "static",
              _REGISTERED),
    CheckSpec("close_twice_is_safe", check_close_twice_is_safe, "static", _REGISTERED),
    CheckSpec("pipeline_runs", check_pipeline_runs, "pipeline", _LOADS),
    CheckSpec("learner_cannot_read_ground_truth", check_learner_cannot_read_ground_truth,
              "pipeline", _LOADS),
    CheckSpec("safety_limits_hold_over_the_action_space",
              check_safety_limits_hold_over_the_action_space, "pipeline", _RUNS),
    CheckSpec("some_action_excites_the_instrument", check_some_action_excites_the_instrument,
              "pipeline", _RUNS),
    CheckSpec("percepts_recover_rendered_notes", check_percepts_recover_rendered_notes,
              "pipeline", _RUNS),
    CheckSpec("percepts_hear_core_rendered_tones", check_percepts_hear_core_rendered_tones,
              "pipeline", _RUNS),
    CheckSpec("bad_audio_raises", check_bad_audio_raises, "pipeline", _RUNS),
    CheckSpec("plan_rejects_foreign_targets", check_plan_rejects_foreign_targets, "pipeline", _RUNS),
    CheckSpec("plan_is_deterministic", check_plan_is_deterministic, "pipeline", _RUNS),
    CheckSpec("evaluator_scores_target_against_itself_as_perfect",
              check_evaluator_scores_target_against_itself_as_perfect, "pipeline", _RUNS),
    CheckSpec("evaluator_judges_against_the_true_score",
              check_evaluator_judges_against_the_true_score, "pipeline", _RUNS),
    CheckSpec("metrics_documented_and_serialisable", check_metrics_documented_and_serialisable,
              "pipeline", _RUNS),
    CheckSpec("same_seed_same_audio_and_metrics", check_same_seed_same_audio_and_metrics,
              "pipeline", _RUNS),
    CheckSpec("learner_save_load_acts_identically", check_learner_save_load_acts_identically,
              "pipeline", _RUNS),
    CheckSpec("learner_load_rejects_foreign_or_corrupt_model",
              check_learner_load_rejects_foreign_or_corrupt_model, "pipeline", _RUNS),
)
"""The checks of a runnable plugin, static first, in the order they run."""


LEARNER_CHECKS: tuple[Callable[..., None], ...] = (
    check_learner_cannot_read_ground_truth,
    check_plan_rejects_foreign_targets,
    check_plan_is_deterministic,
    check_metrics_documented_and_serialisable,
    check_learner_save_load_acts_identically,
    check_learner_load_rejects_foreign_or_corrupt_model,
)
"""Checks run once more for every learner besides the default (named ``learner[NAME]_...``)."""


def generate_checks(info: PluginInfo) -> list[CheckSpec]:
    """The checks that apply to what ``info`` declares, in the order they run: a runnable
    plugin's, then :data:`LEARNER_CHECKS` for each learner besides the default."""
    checks: list[CheckSpec] = []
    for name in sorted(info.backends):
        checks.extend(_backend_check(name))
    if info.components or info.config_class is not None:
        checks.extend(RUNNABLE_CHECKS)
        for learner in info.learners:
            if learner == info.default_learner:
                continue
            for check in LEARNER_CHECKS:
                function = functools.wraps(check)(functools.partial(check, learner=learner))
                checks.append(CheckSpec(f"learner[{learner}]_{check.__name__.removeprefix('check_')}",
                                        function, "pipeline", _RUNS))
    return checks


def all_checks() -> list[CheckSpec]:
    """Every check the kit has (backend checks under the placeholder backend name ``NAME``)."""
    return [*RUNNABLE_CHECKS, *_backend_check("NAME")]


def new_context(registry: PluginRegistry, info: PluginInfo) -> CheckContext:
    """A check context with its own temporary directory."""
    return CheckContext(registry, info, Path(tempfile.mkdtemp(prefix=f"musician-check-{info.name}-")))
