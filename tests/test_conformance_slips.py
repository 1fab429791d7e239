"""The conformance kit catches the mistakes a plugin author makes: each slip below is a small source
substitution in the toy bell plugin (tests/fixtures/toy_bell.py) and must be flagged by the check
that guards it, with a message naming the cause; the good toy passes every check."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from conftest import toy_registry, toy_source, toy_variant
from musician.conformance import check_plugin


@dataclass(frozen=True)
class Slip:
    """A mistake: ``old`` replaced by ``new`` in the toy's source; ``check`` must fail with a
    reason containing each of ``names``."""

    old: str
    new: str
    check: str
    names: tuple[str, ...]


SLIPS: dict[str, Slip] = {
    "safety_body_typo": Slip('return ("bell",)', 'return ("bel",)',
                             "model_loads_in_declared_backend", ("safety body 'bel'",)),
    "spring_joint_typo": Slip('joint_springs={"hammer": JointSpring(0.0)}',
                              'joint_springs={"hamer": JointSpring(0.0)}',
                              "model_loads_in_declared_backend", ("hamer",)),
    "control_name_typo": Slip('return {"hammer": 1.0 + 0.2 * gain', 'return {"hamer": 1.0 + 0.2 * gain',
                              "model_loads_in_declared_backend", ("controls", "hamer")),
    "body_name_typo_in_listen": Slip('backend.body_position("hammer")', 'backend.body_position("hamer")',
                                     "model_loads_in_declared_backend", ("unknown body 'hamer'",)),
    "unseeded_randomness_in_plan": Slip(
        "np.array([1.0], np.float32)) for n in target.percepts]",
        "np.random.default_rng().uniform(0.9, 1.1, 1).astype(np.float32)) for n in target.percepts]",
        "plan_is_deterministic", ("deterministic",)),
    "list_valued_metric": Slip('"count_ok": float(len(want) == len(got))',
                               '"count_ok": [float(len(want) == len(got))]',
                               "pipeline_runs", ("BellEvaluator.evaluate returned metric 'count_ok' "
                                                 "as a list",)),
    "nan_metric": Slip('return {"onset_error_ms": round(err, 6)', 'return {"onset_error_ms": float("nan")',
                       "metrics_documented_and_serialisable",
                       ("metric 'onset_error_ms' is nan", "return None")),
    "config_field_without_default": Slip("trials: Annotated[int, Range(ge=1, le=64)] = 6",
                                         "trials: Annotated[int, Range(ge=1, le=64)]", "plugin_loads",
                                         ("config field 'trials' has no default",)),
    "config_default_of_the_wrong_type": Slip("strike_speed_m_s: Annotated[float, Range(gt=0, le=10)] = 1.0",
                                             'strike_speed_m_s: float = "fast"', "plugin_loads",
                                             ("the default of BellConfig.strike_speed_m_s is a str "
                                              "('fast'), expected float",)),
    "numeric_field_without_a_range": Slip("strike_speed_m_s: Annotated[float, Range(gt=0, le=10)] = 1.0",
                                          "strike_speed_m_s: float = 1.0", "config_validation",
                                          ("without a declared range: strike_speed_m_s", "Range(")),
    "missing_uses_backend": Slip('registrar.uses_backend("toy_slide")', "pass",
                                 "components_registered", ("uses_backend",)),
    "safety_limit_below_a_full_strike": Slip("max_contact_force_n=10.0", "max_contact_force_n=7.0",
                                             "safety_limits_hold_over_the_action_space",
                                             ("7.00 N", "corner")),
    "load_accepts_a_foreign_model": Slip('data.get("format") != MODEL_FORMAT', "False",
                                         "learner_load_rejects_foreign_or_corrupt_model",
                                         ("accepted", "another format")),
    "learner_reads_ground_truth": Slip("heard = self.extractor_.extract(take.audio)",
                                       "heard = world.last_truth.excitations",
                                       "learner_cannot_read_ground_truth", ("world.last_truth",)),
    "keyerror_in_plan_for_a_foreign_pitch": Slip(
        "            if n.pitch != PITCH:\n", "            if {PITCH: False}[n.pitch]:\n",
        "plan_rejects_foreign_targets", ("KeyError", "not one of the instrument's notes")),
    "misspelt_check_overrides_key": Slip('check_overrides({"trials": 2})', 'check_overrides({"trails": 2})',
                                         "plugin_loads", ("check_overrides", "'trails'")),
    "misspelt_learner_config_key": Slip("registrar.learner(BellLearner)",
                                        'registrar.learner(BellLearner, config={"trails": 2})',
                                        "plugin_loads", ("learner 'default'", "'trails'")),
    "evaluator_prefers_heard_notes_over_the_score": Slip(
        "want = [n.onset_s for n in (inputs.score or inputs.target.percepts)]",
        "want = [n.onset_s for n in (inputs.target.percepts or inputs.score)]",
        "evaluator_judges_against_the_true_score", ("inputs.score",)),
    "extractor_deaf_to_foreign_audio": Slip(
        "        if BROKEN:\n            return []\n",
        "        if BROKEN or float(np.abs(audio.samples).max()) > 0.32:\n            return []\n",
        "percepts_hear_core_rendered_tones", ("core-rendered", "heard 0")),
    "sensor_names_without_their_readings": Slip(
        "    control_period_s = 0.01\n",
        '    control_period_s = 0.01\n    sensor_names = ("hammer_height",)\n',
        "model_loads_in_declared_backend", ("sensor_names", "sense()")),
}
"""The slips an author planted in a plugin written from the guide (the issue's 11, its typos
counted one by one), a mistyped default, a numeric field without a range, and two mistakes the
kit could not see before; and ``sensor_names`` declared without ``sense_values`` to match."""


def slipped_source(slip: Slip) -> str:
    """The toy's source with one slip; it runs on the good toy's backend (a backend name is
    registered once)."""
    return toy_variant(slip.old, slip.new)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """The kit's results for the good toy and every slipped toy, by plugin name (one install)."""
    modules = {"toy_good": toy_source()}
    modules.update({f"toy_{name}": slipped_source(slip) for name, slip in SLIPS.items()})
    with toy_registry(tmp_path_factory.mktemp("slips"), "toy-slips", modules) as registry:
        return {name: {r.name: r for r in check_plugin(name, registry)}
                for name in ["good", *SLIPS]}


def test_the_good_toy_passes_every_check(results):
    flagged = {n: r.reason for n, r in results["good"].items() if r.status != "passed"}
    assert not flagged, flagged
    assert len(results["good"]) >= 28


@pytest.mark.parametrize("name", list(SLIPS))
def test_each_slip_is_caught_by_its_check_naming_the_cause(results, name):
    slip, outcome = SLIPS[name], results[name]
    result = outcome[slip.check]
    assert result.status == "failed", (slip.check, result, [r for r in outcome.values() if r.status != "passed"])
    for text in slip.names:
        assert text in result.reason, result.reason
    static = {"plugin_loads", "components_registered", "config_validation",
              "check_overrides_are_config_keys", "metric_specs_documented",
              "instrument_declares_notes_and_limits", "instrument_audio",
              "model_loads_in_declared_backend", "close_twice_is_safe"}
    if slip.check not in static:  # a pipeline slip leaves every static check passing
        assert all(outcome[c].status == "passed" for c in static if c in outcome), outcome


def test_one_root_cause_is_reported_once(results):
    outcome = results["body_name_typo_in_listen"]
    mentions = [r.name for r in outcome.values() if "hamer" in r.reason]
    assert mentions == ["model_loads_in_declared_backend"]
    pipeline = [r for r in outcome.values() if r.status == "not run"]
    assert len(pipeline) >= 12 and all(r.reason == "model_loads_in_declared_backend failed" for r in pipeline)
    truth = results["learner_reads_ground_truth"]
    assert truth["pipeline_runs"].status == "not run"
    assert [r.name for r in truth.values() if "last_truth" in r.reason] == ["learner_cannot_read_ground_truth"]
    assert all("learner_cannot_read_ground_truth" in r.reason
               for r in truth.values() if r.status == "not run")


def test_a_registration_error_reads_once_with_its_own_hint(results):
    reason = results["config_field_without_default"]["plugin_loads"].reason
    assert reason.count("config_field_without_default") == 1, reason
    assert "hint: give BellConfig.trials a default value" in reason and "reinstall" not in reason


def test_backend_less_plugin_is_told_to_name_one_not_given_a_none_backend(results):
    outcome = results["missing_uses_backend"]
    assert not [r for r in outcome.values() if "None" in r.reason]
    assert outcome["close_twice_is_safe"].status == "not run"
    assert outcome["close_twice_is_safe"].reason == "components_registered failed"


def test_the_world_a_learner_gets_raises_on_ground_truth(tmp_path):
    """By API, not by convention: the world records truth only into its builder's TruthLog."""
    from musician.errors import TruthAccessError
    from musician.truth import TruthLog
    from musician.world import World

    module = {}
    exec(compile(toy_source(), "toy_bell.py", "exec"), module)
    config = module["BellConfig"]()
    truth = TruthLog()
    world = World(module["SlideBackend"](), module["Bell"](config), module["Hammer"](config), truth=truth)
    world.perform([(0.1, module["np"].array([1.5], module["np"].float32))], duration_s=1.0)
    for name in ("truth_log", "last_truth"):
        with pytest.raises(TruthAccessError, match="only the evaluator"):
            getattr(world, name)
    assert len(truth) == 1 and len(truth.last.excitations) == 1
    assert 0 < truth.last.max_contact_force_n < 10.0
