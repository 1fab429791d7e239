"""A component that returns what its interface does not allow is named where the core receives
the value (``musician.contracts``), not where the value breaks something later: each variant of
the toy bell (tests/fixtures/toy_bell.py) below is run by the ordinary runner and the command line."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import toy_registry, toy_source, toy_variant
from musician.errors import PluginContractError
from musician.runner import run

PLAN = ("return [(max(0.0, n.onset_s - self.delay_s), np.array([1.0], np.float32)) "
        "for n in target.percepts]")
METRICS = 'return {"onset_error_ms": round(err, 6), "count_ok": float(len(want) == len(got))}'
SOUND = "return Audio(y.astype(np.float32), self.sample_rate)"

VARIANTS = {
    "plan_dict": (PLAN, PLAN.replace("return [", 'return {"plan": [').replace(
        "target.percepts]", "target.percepts]}")),
    "plan_triples": (PLAN, PLAN.replace("np.float32))", "np.float32), 0)")),
    "evaluate_none": (METRICS, METRICS.removeprefix("return ")),
    "array_metric": (METRICS, METRICS.replace("float(len(want) == len(got))",
                                              "np.array([1.0, 2.0])")),
    "nan_metric": (METRICS, METRICS.replace("round(err, 6)", 'float("nan")')),
    "extra_metric": (METRICS, METRICS.replace('"count_ok"', '"peak_force": 1.0, "count_ok"')),
    "sound_list": (SOUND, "return list(y)"),
    "numpy_values": (PLAN, PLAN.replace("(max(0.0, n.onset_s - self.delay_s), ",
                                        "(np.float64(max(0.0, n.onset_s - self.delay_s)), ")),
}


@pytest.fixture(scope="module")
def registry(tmp_path_factory):
    """A registry holding the good toy (which provides the toy backend) and every variant."""
    modules = {"toy_good": toy_source(),
               **{f"toy_{name}": toy_variant(old, new) for name, (old, new) in VARIANTS.items()}}
    with toy_registry(tmp_path_factory.mktemp("contracts"), "toy-contracts", modules) as registry:
        yield registry


@pytest.mark.parametrize("name, words", [
    ("plan_dict", ("BellLearner.plan returned a dict", "(start_s, command) pairs")),
    ("plan_triples", ("BellLearner.plan returned entry 0 with 3 items",)),
    ("evaluate_none", ("BellEvaluator.evaluate returned a NoneType, not a dict of metrics",)),
    ("array_metric", ("BellEvaluator.evaluate returned metric 'count_ok' as an ndarray",)),
    ("sound_list", ("Bell.sound returned a list, not a musician.Audio",)),
])
def test_a_component_that_breaks_its_interface_is_named_where_the_core_receives_it(
        registry, tmp_path, name, words):
    with pytest.raises(PluginContractError) as caught:
        run(registry, name, [{}], 0, tmp_path / name)
    for word in words:
        assert word in caught.value.message
    assert caught.value.exit_code == 1  # a bug in the plugin, not the user's input


def test_the_command_line_says_it_in_one_line_with_exit_code_1(registry, tmp_path, monkeypatch):
    from musician import cli

    monkeypatch.setattr("musician.registry.PluginRegistry", lambda *a, **k: registry)
    result = CliRunner().invoke(cli.main, ["run", "--plugin", "evaluate_none", "--quiet",
                                           "--out", str(tmp_path / "run")])
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 1, (result.exit_code, result.stderr, result.exception)
    assert len(lines) == 1 and lines[0].startswith("error: PluginContractError: BellEvaluator"
                                                   ".evaluate returned a NoneType"), lines


def test_a_nan_metric_is_recorded_as_null_with_a_warning_and_metrics_json_stays_json(
        registry, tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        run_dir, result = run(registry, "nan_metric", [{}], 0, tmp_path / "nan")
    assert result.metrics["onset_error_ms"] is None
    text = (run_dir / "metrics.json").read_text()
    strict = json.loads(text, parse_constant=lambda token: pytest.fail(f"{token} in metrics.json"))
    assert strict["onset_error_ms"] is None and strict["count_ok"] == 1.0
    assert any("BellEvaluator.evaluate returned onset_error_ms (nan): recorded as null"
               in r.getMessage() for r in caplog.records)


def test_a_metric_without_a_spec_is_kept_with_a_warning(registry, tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        _, result = run(registry, "extra_metric", [{}], 0, tmp_path / "extra")
    assert result.metrics["peak_force"] == 1.0
    assert any("metric(s) peak_force that its metric_specs does not describe" in r.getMessage()
               for r in caplog.records)
    with caplog.at_level(logging.WARNING):
        caplog.clear()
        run(registry, "good", [{}], 0, tmp_path / "good")
    assert not [r for r in caplog.records if "metric_specs" in r.getMessage()]


def test_numpy_starts_and_metrics_are_what_the_interfaces_allow(registry, tmp_path):
    """A plan starting at numpy floats is a plan; the toy's metrics (Python floats from numpy
    arithmetic) come back as plain Python values."""
    _, result = run(registry, "numpy_values", [{}], 0, tmp_path / "numpy")
    assert result.metrics["count_ok"] == 1.0
    assert all(type(v) in (bool, int, float, str, type(None)) for v in result.metrics.values())
    from musician.contracts import checked_metrics, checked_plan

    evaluator, learner = result.components.evaluator, result.learner
    assert checked_metrics({"count_ok": np.bool_(True), "n": np.int64(3)}, evaluator,
                           {"count_ok": None, "n": None}) == {"count_ok": True, "n": 3}
    plan = [(np.array(0.5), "cmd"), [1, "cmd"]]
    assert checked_plan(plan, learner) is plan  # the learner's own object (guzheng's perform
    # tells its planned plan by identity: a copy lost its rehearsal)
