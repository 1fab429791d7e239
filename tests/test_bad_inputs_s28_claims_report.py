"""Bad inputs of session 28: a claims file that names a metric the plugin never reports, or that
misspells a key (refused by ``musician verify`` in one line, exit 2, before any cell runs or Ray
is imported), and a run whose meta.json or metrics.json is damaged (``musician report`` warns once
per file and says so on the page, instead of a page that reads as a run without metrics).
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import tomllib
from pathlib import Path
from types import SimpleNamespace

import pytest
from click.testing import CliRunner
from conftest import one_error_line

from musician.claims import (
    ClaimsFile, check_metrics, parse_claim, plugin_claims_path, read_claims, reportable_metrics,
)
from musician.cli import main
from musician.errors import ConfigError
from musician.melody import MELODY_METRIC_SPECS
from musician.registry import PluginRegistry
from musician.report import write_compare_report, write_run_report
from musician.runner import resolve_config
from musician.sweep import cell_configs
from musician.verify import check_claimed_metrics, verify_spec

NOWHERE = ["--address", "127.0.0.1:1"]
"""An address nothing listens at: a claims file refused there was checked too late."""

PLUGINS = ("piano_hand", "guzheng_pr2", "xylophone_psyonic")


@pytest.fixture
def no_sweep(monkeypatch):
    """``musician verify`` that fails the test if it reaches the sweep (or the address)."""
    from musician import sweep

    def refuse(*args, **kwargs):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(sweep, "run_sweep", refuse)
    monkeypatch.setattr(sweep, "check_address", refuse)


def verify(claims: Path, out: Path, plugin: str = "piano_hand"):
    return CliRunner().invoke(main, ["verify", "--plugin", plugin, "--claims", str(claims),
                                     "--seeds", "1", "--quiet", "--out", str(out), *NOWHERE])


def claim(cid: str, metric: str, test: str | None = None, **extra: str) -> str:
    lines = [f'id = "{cid}"', f'metric = "{metric}"', f'test = "{test or metric + " >= 0.5"}"']
    lines += [f'{key} = "{value}"' for key, value in extra.items()]
    return "[[claims]]\n" + "\n".join(lines) + "\n"


# ---- A: metrics the plugin does not report ---------------------------------------------------

METRIC_CASES = {
    "unknown": (claim("bogus", "nope_metric"), ["claim bogus names metric 'nope_metric'",
                                                "which plugin 'piano_hand' does not report",
                                                "it reports cv_intensity_accuracy"]),
    "misspelt": (claim("typo", "note_acuracy"), ["claim typo names metric 'note_acuracy'",
                                                 "(the nearest: note_accuracy"]),
    "comparison_side": (claim("pair", "note_accuracy", "note_accuracy > percept_nte_accuracy"),
                        ["claim pair names metric 'percept_nte_accuracy'",
                         "the nearest: percept_note_accuracy"]),
    "learner_comparison": (claim("vs", "note_acc", "play_by_ear > nearest"),
                           ["claim vs names metric 'note_acc'"]),
}


@pytest.mark.parametrize("name", sorted(METRIC_CASES))
def test_a_claim_on_a_metric_the_plugin_does_not_report_is_refused_before_the_sweep(
        name, tmp_path, no_sweep):
    text, needles = METRIC_CASES[name]
    path = tmp_path / f"{name}.toml"
    path.write_text(claim("fine", "note_accuracy") + text, encoding="utf-8")
    line = one_error_line(verify(path, tmp_path / "v"), "ConfigError", f"{path}: ", *needles)
    assert "nothing answers" not in line
    assert not (tmp_path / "v").exists()


KEY_CASES = {
    "sweep_seed": ("[sweep]\nseed = 1\n", "[sweep] has no key 'seed' (the nearest: seeds)"),
    "sweep_sets": ("[sweep]\nsets = { babbling_s = 8 }\n",
                   "[sweep] has no key 'sets' (the nearest: set"),
    "sweep_targets": ('[sweep]\ntargets = ["a.wav"]\n',
                      "[sweep] has no key 'targets' (keys: seeds, set, learners)"),
    "claim_learnr": (claim("c2", "note_accuracy", learnr="nearest"),
                     "claim c2 has no key 'learnr' (the nearest: learner)"),
    "top_level": ('[[claim]]\nid = "x"\nmetric = "ssim"\ntest = "ssim > 0.5"\n',
                  "has no key 'claim' (the nearest: claims)"),
}


@pytest.mark.parametrize("name", sorted(KEY_CASES))
def test_a_misspelt_key_of_a_claims_file_is_refused_with_the_nearest_key(name, tmp_path,
                                                                          no_sweep):
    text, needle = KEY_CASES[name]
    path = tmp_path / f"{name}.toml"
    body = text + claim("c1", "note_accuracy") if text.startswith("[sweep]") else \
        claim("c1", "note_accuracy") + text
    path.write_text(body, encoding="utf-8")
    one_error_line(verify(path, tmp_path / "v"), "ConfigError", str(path), needle)
    assert not (tmp_path / "v").exists()


def test_every_unknown_key_of_a_table_is_named_in_the_one_line(tmp_path):
    path = tmp_path / "keys.toml"
    path.write_text("[sweep]\nseed = 1\ntargets = []\n" + claim("c", "m"), encoding="utf-8")
    with pytest.raises(ConfigError) as caught:
        read_claims(path, ["a"])
    line = caught.value.one_line()
    assert "no key 'seed' (the nearest: seeds), no key 'targets'" in line and "\n" not in line
    with pytest.raises(ConfigError, match="claim k has no key 'metrc' \\(the nearest: metric\\)"):
        parse_claim({"id": "k", "metrc": "m", "test": "m >= 1"}, ["a"], "t")  # not "no 'metric'"


def test_a_refused_claims_file_imports_no_ray(tmp_path):
    """In a process of its own: the refusal comes before Ray is imported, within seconds."""
    path = tmp_path / "bogus.toml"
    path.write_text(claim("bogus", "nope_metric"), encoding="utf-8")
    probe = ("import runpy, sys\nsys.argv[0] = 'musician'\ntry:\n"
             "    runpy.run_module('musician.cli', run_name='__main__', alter_sys=True)\nfinally:\n"
             "    print('ray imported' if 'ray' in sys.modules else 'ray not imported')\n")
    done = subprocess.run([sys.executable, "-c", probe, "verify", "--plugin", "piano_hand",
                           "--claims", str(path), "--seeds", "1", "--quiet",
                           "--out", str(tmp_path / "v"), *NOWHERE],
                          capture_output=True, text=True, timeout=120)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1, done.stderr[-2000:]
    assert "names metric 'nope_metric'" in lines[0] and "ray not imported" in done.stdout
    assert not (tmp_path / "v").exists()


# ---- A: what must stay accepted ----------------------------------------------------------------

@pytest.mark.parametrize("plugin", PLUGINS)
def test_every_shipped_claims_file_passes_the_metric_check(plugin, caplog):
    info = PluginRegistry().get(plugin)
    claims = read_claims(plugin_claims_path(info), list(info.learners))
    caplog.set_level(logging.WARNING)
    check_claimed_metrics(plugin, info, claims, verify_spec(plugin, info, claims, None))
    assert not caplog.records  # the metrics were listed, not skipped with a warning
    spec = verify_spec(plugin, info, claims, None)
    known = reportable_metrics(info, cell_configs(spec, info).values())
    assert known is not None and {c.metric for c in claims.claims} <= known


@pytest.mark.parametrize("plugin", PLUGINS)
def test_the_cores_melody_metrics_are_accepted_for_every_plugin(plugin):
    info = PluginRegistry().get(plugin)
    spec_claims = "".join(claim(f"m{i}", name) for i, name in enumerate(MELODY_METRIC_SPECS))
    entries = [parse_claim(e, list(info.learners), "t")
               for e in tomllib.loads(spec_claims)["claims"]]
    claims = ClaimsFile(entries, 1, {}, "t")
    check_claimed_metrics(plugin, info, claims, verify_spec(plugin, info, claims, 1))


def test_a_plugin_metric_of_a_common_name_is_accepted_under_its_plugin_name():
    info = PluginRegistry().get("guzheng_pr2")  # its own melody_note_accuracy
    known = reportable_metrics(info, [resolve_config(info)])
    assert {"plugin_melody_note_accuracy", "melody_note_accuracy", "iou_at_70_random"} <= known


def test_a_good_claims_file_gets_past_the_check_to_the_address(tmp_path, monkeypatch):
    """The check refuses nothing good: a claims file on the plugin's and the core's metrics
    reaches the address (where nothing answers), and nothing is left behind."""
    from musician import sweep

    monkeypatch.setattr(sweep, "ADDRESS_WAIT_S", 0.5)
    path = tmp_path / "good.toml"
    path.write_text('[sweep]\nseeds = 1\nset = { babbling_s = 8 }\nlearners = ["nearest"]\n'
                    + claim("a", "melody_note_accuracy")
                    + claim("b", "note_accuracy", "play_by_ear > nearest")
                    + claim("c", "note_accuracy", "note_accuracy > percept_note_accuracy"),
                    encoding="utf-8")
    one_error_line(verify(path, tmp_path / "v"), "", "nothing answers at")
    assert not (tmp_path / "v").exists()


def test_metrics_that_cannot_be_listed_are_not_checked(caplog):
    """A plugin whose evaluator cannot be built: one warning, and the claims are left to the
    runs (nothing is refused that might be reported)."""
    def broken(config):
        raise RuntimeError("no model file")

    info = SimpleNamespace(name="broken", melody_metrics=True,
                           component=lambda kind: broken)
    caplog.set_level(logging.WARNING)
    assert reportable_metrics(info, [object()]) is None
    assert len(caplog.records) == 1 and "cannot list the metrics of plugin broken" in caplog.text


def test_check_metrics_reads_both_sides_of_a_metric_comparison_only():
    learners = ["a", "b"]
    vs = parse_claim({"id": "vs", "metric": "m", "test": "a > b"}, learners, "f.toml")
    pair = parse_claim({"id": "pair", "metric": "m", "test": "m > m_other"}, learners, "f.toml")
    check_metrics(ClaimsFile([vs], source="f.toml"), {"m"}, learners, "p")  # a, b are learners
    with pytest.raises(ConfigError, match="f.toml: claim pair names metric 'm_other'"):
        check_metrics(ClaimsFile([vs, pair], source="f.toml"), {"m"}, learners, "p")


# ---- B: a run whose meta.json or metrics.json is damaged ---------------------------------------

def make_run(folder: Path, status: str = "finished") -> Path:
    """A small run directory (no audio): meta.json, metrics.json, metric_specs.json, config.json
    written as the runner writes them."""
    folder.mkdir(parents=True)
    files = {"meta.json": {"plugin": "", "learner": "bell", "seed": 0, "status": status,
                           "start_time": "2026-01-01T00:00:00+00:00"},
             "metrics.json": {"accuracy": 0.8125, "error_ms": 12.5},
             "metric_specs.json": {"accuracy": {"unit": "fraction", "higher_is_better": True,
                                                "description": "hits"}},
             "config.json": {"trials": 6}}
    for name, data in files.items():
        (folder / name).write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return folder


def damage(path: Path, kind: str) -> None:
    text = path.read_bytes()
    path.write_bytes({"truncated": text[:30], "binary": b"\x89PNG\r\n\x1a\n\x00\xff\xfe",
                      "list": b"[]\n", "empty": b""}[kind])


REASONS = {"truncated": "is not valid JSON (line ", "binary": "is not UTF-8 text",
           "list": "holds a list, not a JSON object", "empty": "is empty"}


def report(*dirs: Path, out: Path | None = None):
    args = ["report", *map(str, dirs)] + (["-o", str(out)] if out else [])
    return CliRunner().invoke(main, args)


def warnings_of(result) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.strip()]


@pytest.mark.parametrize("kind", sorted(REASONS))
def test_a_damaged_metrics_json_is_one_warning_and_a_note_where_the_metrics_would_be(kind,
                                                                                       tmp_path):
    run = make_run(tmp_path / "run")
    damage(run / "metrics.json", kind)
    result = report(run)
    assert result.exit_code == 0, result.stderr
    lines = warnings_of(result)
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"WARNING: metrics.json of {run} {REASONS[kind]}")
    assert lines[0].endswith(": the page shows no metrics")
    html = (run / "report.html").read_text()
    assert 'id="metrics-damaged"' in html and f"metrics.json {REASONS[kind]}" in html
    assert "<h2>Metrics</h2>" in html and 'id="metrics"' not in html


def test_the_truncated_metrics_json_names_line_and_column(tmp_path):
    run = make_run(tmp_path / "run")
    text = '{"accuracy": 0.8125, "error_ms": '  # cut after its last key
    (run / "metrics.json").write_text(text)
    with pytest.raises(json.JSONDecodeError) as caught:
        json.loads(text)
    where = f"line {caught.value.lineno} column {caught.value.colno}"
    lines = warnings_of(report(run))
    assert lines == [f"WARNING: metrics.json of {run} is not valid JSON ({where}): the page shows "
                     "no metrics"]
    assert where == "line 1 column 34"


@pytest.mark.parametrize("kind", sorted(REASONS))
def test_a_damaged_meta_json_is_one_warning_and_a_note_in_the_header(kind, tmp_path):
    run = make_run(tmp_path / "run")
    damage(run / "meta.json", kind)
    result = report(run)
    assert result.exit_code == 0, result.stderr
    lines = warnings_of(result)
    assert len(lines) == 1 and lines[0].startswith(f"WARNING: meta.json of {run} {REASONS[kind]}")
    html = (run / "report.html").read_text()
    assert 'id="meta-damaged"' in html and 'id="metrics"' in html  # the metrics are still shown


@pytest.mark.parametrize("name, note", [("metric_specs.json", "metric-specs-damaged"),
                                        ("config.json", "config-damaged")])
def test_a_damaged_spec_or_config_file_is_said_so_too(name, note, tmp_path):
    run = make_run(tmp_path / "run")
    (run / name).write_text('{"accuracy": {"unit": "fr')
    lines = warnings_of(report(run))
    assert len(lines) == 1 and lines[0].startswith(f"WARNING: {name} of {run} is not valid JSON")
    assert f'id="{note}"' in (run / "report.html").read_text()


@pytest.mark.parametrize("status", ["running", "failed: SimulationError: it broke", "interrupted"])
def test_an_unfinished_run_without_metrics_json_keeps_its_page(status, tmp_path):
    run = make_run(tmp_path / "run", status=status)
    (run / "metrics.json").unlink()
    result = report(run)
    assert result.exit_code == 0 and not warnings_of(result), result.stderr
    html = (run / "report.html").read_text()
    assert "<h2>Metrics</h2>" not in html and "damaged\"" not in html


def test_a_finished_run_without_metrics_json_is_said_so(tmp_path):
    run = make_run(tmp_path / "run")
    (run / "metrics.json").unlink()
    lines = warnings_of(report(run))
    assert lines == [f"WARNING: metrics.json of {run} is missing, though meta.json says the run "
                     "finished: the page shows no metrics"]
    assert 'id="metrics-damaged"' in (run / "report.html").read_text()


def test_a_sound_run_gets_no_warning_and_no_note(tmp_path, caplog):
    run = make_run(tmp_path / "run")
    caplog.set_level(logging.WARNING)
    html = write_run_report(run).read_text()
    assert not caplog.records and 'id="metrics"' in html and "-damaged" not in html


def test_the_comparison_page_names_a_runs_damaged_file(tmp_path, caplog):
    good, bad = make_run(tmp_path / "good"), make_run(tmp_path / "bad")
    damage(bad / "metrics.json", "truncated")
    caplog.set_level(logging.WARNING)
    html = write_compare_report([good, bad], tmp_path / "compare.html").read_text()
    assert len(caplog.records) == 1 and "metrics.json of" in caplog.text
    row = html.split('<tr id="damaged">', 1)[1].split("</tr>", 1)[0]
    assert "metrics.json is not valid JSON" in row
