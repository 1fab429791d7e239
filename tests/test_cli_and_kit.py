"""The `musician` command line and the conformance kit, on throw-away plugins installed as real
distributions (a good toy, a deliberately broken variant, one that fails to import)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import toy_source, write_distribution

pytest_plugins = ["pytester"]


PEEKING_TOY = toy_source().replace(
    "heard = self.extractor_.extract(take.audio)", "heard = world.last_truth.excitations")
"""The good toy, but its learner reads the simulation's ground truth."""

TUNED_TOY = toy_source().replace(
    "    registrar.learner(BellLearner)\n",
    "    registrar.learner(BellLearner)\n"
    "    registrar.learner(BellLearner, name=\"brief\", config={\"trials\": 3})\n")
"""The good toy with a second learner, ``brief``, registered with a config setting of its own."""


@pytest.fixture
def site(tmp_path):
    """A directory with the toy plugins installed, and an env whose PYTHONPATH finds them."""
    root = write_distribution(
        tmp_path / "site", "toy-bells",
        {"bell": "toy_bell_good", "bad_bell": "toy_bell_broken", "crash": "toy_crash",
         "peek": "toy_bell_peek", "tuned": "toy_bell_tuned"},
        {"toy_bell_good": toy_source(), "toy_bell_broken": toy_source(broken=True),
         "toy_crash": "import no_such_module_anywhere\n", "toy_bell_peek": PEEKING_TOY,
         "toy_bell_tuned": TUNED_TOY})
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]))
    return root, env


def musician(env, *args, cwd=None):
    return subprocess.run([sys.executable, "-m", "musician.cli", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_version_and_help_on_every_command(site):
    _, env = site
    assert "musician, version" in musician(env, "--version").stdout
    for command in ("plugins", "run", "check"):
        result = musician(env, command, "--help")
        assert result.returncode == 0 and "Usage" in result.stdout


def test_plugins_lists_toys_and_shows_the_broken_one_with_reason(site):
    _, env = site
    result = musician(env, "plugins")
    assert result.returncode == 0
    assert "bell" in result.stdout and "toy-bells" in result.stdout
    assert "broken" in result.stdout and "no_such_module_anywhere" in result.stdout


def test_user_errors_are_one_line_with_exit_code_2(site, tmp_path):
    _, env = site
    unknown = musician(env, "run", "--plugin", "does_not_exist")
    assert unknown.returncode == 2
    assert unknown.stderr.strip().count("\n") == 0 and "installed plugins:" in unknown.stderr
    assert "bell" in unknown.stderr
    bad_key = musician(env, "run", "--plugin", "bell", "--set", "no_such_key=1", "--out", str(tmp_path / "o"))
    assert bad_key.returncode == 2 and "valid keys: trials (int in [1, 64]), strike_speed_m_s" in bad_key.stderr
    bad_type = musician(env, "run", "--plugin", "bell", "--set", "trials=many", cwd=tmp_path)
    assert bad_type.returncode == 2 and "'trials' expects an integer" in bad_type.stderr
    out_of_range = musician(env, "run", "--plugin", "bell", "--set", "trials=0", cwd=tmp_path)
    assert out_of_range.returncode == 2 and out_of_range.stderr.startswith(
        "error: ConfigError: config key 'trials' must be in [1, 64], got 0")
    assert "(hint: `musician run --plugin bell --keys` lists every key's range)" in out_of_range.stderr
    crash = musician(env, "run", "--plugin", "crash", cwd=tmp_path)
    assert crash.returncode == 2 and "broken" in crash.stderr and "Traceback" not in crash.stderr
    missing = musician(env, "run", "--plugin", "bell", "--target", str(tmp_path / "nope.wav"), cwd=tmp_path)
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    debug = musician(env, "--debug", "run", "--plugin", "bell", "--set", "trials=many", cwd=tmp_path)
    assert "Traceback" in debug.stderr


def test_a_learner_reading_ground_truth_stops_the_run_with_one_line(site, tmp_path):
    _, env = site
    result = musician(env, "run", "--plugin", "peek", "--quiet", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith("error: TruthAccessError: world.last_truth was read") and "hint:" in line


def test_run_writes_the_run_directory_under_runs_by_default(site, tmp_path):
    _, env = site
    result = musician(env, "run", "--plugin", "bell", "--quiet", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    runs = list((tmp_path / "runs" / "bell").iterdir())
    assert len(runs) == 1 and (runs[0] / "metrics.json").is_file()


def test_a_learners_own_settings_show_in_config_json_and_give_way_to_set(site, tmp_path):
    import json

    _, env = site
    runs = {"default": (), "brief": ("--learner", "brief"),
            "brief_set": ("--learner", "brief", "--set", "trials=5"),
            "brief_back": ("--learner", "brief", "--set", "trials=6")}
    for name, args in runs.items():
        result = musician(env, "run", "--plugin", "tuned", "--quiet", *args,
                          "--out", str(tmp_path / name))
        assert result.returncode == 0, result.stderr
    trials = {name: json.loads((tmp_path / name / "config.json").read_text())["trials"]
              for name in runs}
    assert trials == {"default": 6, "brief": 3, "brief_set": 5, "brief_back": 6}
    # the report's "changed from the defaults" is against what the learner gets by default: a
    # user's --set back to the config class's value is a change, the learner's own setting is not
    changed = {name: "(1 changed from the defaults)" in (tmp_path / name / "report.html").read_text()
               for name in runs}
    assert changed == {"default": False, "brief": False, "brief_set": True, "brief_back": True}
    keys = musician(env, "run", "--plugin", "tuned", "--keys", "--learner", "brief").stdout
    assert "trials\tint\t3\t" in keys
    assert "trials\tint\t6\t" in musician(env, "run", "--plugin", "tuned", "--keys").stdout


def test_check_passes_the_good_toy_and_fails_the_broken_one(site):
    _, env = site
    good = musician(env, "check", "--plugin", "bell")
    assert good.returncode == 0, good.stdout + good.stderr
    assert "FAILED" not in good.stdout and good.stdout.count("PASSED") >= 14
    bad = musician(env, "check", "--plugin", "bad_bell")
    assert bad.returncode == 1
    failed = {line.split()[1].rstrip(":") for line in bad.stdout.splitlines() if line.startswith("FAILED")}
    assert {"instrument_audio", "percepts_recover_rendered_notes",
            "same_seed_same_audio_and_metrics"} <= failed


def test_check_list_prints_every_check_and_failures_show_their_hint(site):
    _, env = site
    listed = musician(env, "check", "--list")
    assert listed.returncode == 0
    lines = listed.stdout.splitlines()
    assert len(lines) >= 28 and all(": " in line for line in lines)
    for name in ("plan_rejects_foreign_targets", "learner_cannot_read_ground_truth",
                 "safety_limits_hold_over_the_action_space", "percepts_hear_core_rendered_tones"):
        assert any(line.startswith(name + " [pipeline]: ") for line in lines), name
    crash = musician(env, "check", "--plugin", "crash")
    assert crash.returncode == 1 and "no_such_module_anywhere" in crash.stdout
    assert "(hint: reinstall it" in crash.stdout


def test_pytest_integration_runs_every_check_as_a_test(site, pytester, monkeypatch):
    _, env = site
    monkeypatch.setenv("PYTHONPATH", env["PYTHONPATH"])
    pytester.makepyfile(test_toys="""
        import pytest
        from musician.conformance import parametrize_with_checks

        @parametrize_with_checks("bell")
        def test_good(check):
            check()

        @parametrize_with_checks("bad_bell")
        def test_broken(check):
            check()

        @pytest.mark.musician_plugin("bell")
        def test_marker(musician_check):
            musician_check()
    """)
    result = pytester.runpytest_subprocess("-q", "-p", "no:cacheprovider")
    outcomes = result.parseoutcomes()
    assert outcomes.get("failed", 0) >= 3, result.stdout.str()
    result.stdout.fnmatch_lines(["*test_broken*instrument_audio*"])
    assert "test_good[" not in "\n".join(l for l in result.stdout.lines if "FAILED" in l)
    assert "test_marker[" not in "\n".join(l for l in result.stdout.lines if "FAILED" in l)
    assert outcomes.get("passed", 0) >= 28
