"""Named learners: registration, `musician run --learner`, `musician plugins`, the kit."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import toy_source
from toy_learners import install_toy_learners, toy_learners_source

from musician.conformance import check_plugin
from musician.registry import PluginRegistry


def musician(env, *args, cwd=None):
    return subprocess.run([sys.executable, "-m", "musician.cli", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_registry_keeps_every_learner_and_the_default(fake_plugins):
    eps = fake_plugins("toy-l", {"bells": "toy_l", "bell": "toy_single"},
                       {"toy_l": toy_learners_source(), "toy_single": toy_source()})
    info = PluginRegistry([e for e in eps if e.name == "bells"]).get("bells")
    assert list(info.learners) == ["bell", "late", "flaky", "slow", "wide"]
    assert info.default_learner == "bell"
    assert info.learner_class("late").__name__ == "LateLearner"
    assert info.learner_class(None).__name__ == "BellLearner"
    single = PluginRegistry([e for e in eps if e.name == "bell"]).get("bell")  # one unnamed learner
    assert list(single.learners) == ["default"] and single.default_learner == "default"
    assert single.component("learner") is single.learner_class()


def test_two_defaults_or_two_equal_names_mark_the_plugin_broken(fake_plugins):
    two_defaults = toy_learners_source().replace("name='late')", "name='late', default=True)")
    same_name = toy_learners_source().replace("name='late')", "name='bell')")
    eps = fake_plugins("toy-bad", {"a": "toy_two_defaults", "b": "toy_same_name"},
                       {"toy_two_defaults": two_defaults, "toy_same_name": same_name})
    a = PluginRegistry([e for e in eps if e.name == "a"]).load("a")
    b = PluginRegistry([e for e in eps if e.name == "b"]).load("b")
    assert a.status == "broken" and "two default learners" in a.reason
    assert b.status == "broken" and "two learners named 'bell'" in b.reason


def test_run_learner_is_recorded_and_an_unknown_one_lists_the_valid_ones(tmp_path):
    env = install_toy_learners(tmp_path / "site")
    out = tmp_path / "late"
    done = musician(env, "run", "--plugin", "bells", "--learner", "late", "--quiet", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "meta.json").read_text())["learner"] == "late"
    default = musician(env, "run", "--plugin", "bells", "--quiet", "--out", str(tmp_path / "d"))
    assert json.loads((tmp_path / "d" / "meta.json").read_text())["learner"] == "bell", default.stderr
    late_error = json.loads((out / "metrics.json").read_text())["onset_error_ms"]
    bell_error = json.loads((tmp_path / "d" / "metrics.json").read_text())["onset_error_ms"]
    assert late_error > bell_error + 20  # the late learner really ran
    unknown = musician(env, "run", "--plugin", "bells", "--learner", "nope", "--out", str(tmp_path / "x"))
    assert unknown.returncode == 2 and unknown.stderr.count("\n") == 1
    assert "no learner named 'nope'" in unknown.stderr and "bell, late, flaky, slow" in unknown.stderr
    assert not (tmp_path / "x").exists()
    listed = musician(env, "plugins")
    assert "bell (default), late, flaky, slow" in listed.stdout


def test_kit_runs_its_learner_checks_on_every_learner(fake_plugins):
    eps = fake_plugins("toy-k", {"bells": "toy_k"},
                       {"toy_k": toy_learners_source().replace("    registrar.learner(FlakyLearner, name='flaky')\n", "")
                                            .replace("    registrar.learner(SlowLearner, name='slow')\n", "")})
    results = {r.name: r for r in check_plugin("bells", PluginRegistry(eps))}
    for name in ("learner_save_load_acts_identically", "learner[late]_learner_save_load_acts_identically",
                 "learner[late]_learner_load_rejects_foreign_or_corrupt_model",
                 "learner[late]_metrics_documented_and_serialisable"):
        assert results[name].status == "passed", (name, results[name].reason)
    assert not any(n.startswith("learner[bell]") for n in results)
