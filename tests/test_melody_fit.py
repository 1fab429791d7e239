"""Fitting the target melody onto the instrument (--transpose, --unplayable) and the common melody
metrics the core writes for every run with a target melody (issue 13, items 3 and 5)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import toy_source
from musician.audio_io import read_score, write_audio, write_score
from musician.cli import main
from musician.errors import AudioInputError, ConfigError
from musician.registry import PluginRegistry
from musician.runner import run
from musician.types import Audio, NoteEvent, Score

EXPLORE = "    def explore(self, world, target, context):\n"
CORE_EARS = '''    def hears_target(self, audio):
        return False

    def extract(self, audio: Audio) -> list[NoteEvent]:
'''
OWN_FIGURE = '''        return {"onset_error_ms": round(err, 6), "count_ok": float(len(want) == len(got)),
                "melody_note_accuracy": 0.25}'''


def _bell(fake_plugins, module: str, core_ears: bool = False, explore_marker: bool = False,
          own_figure: bool = False, name: str = "bell"):
    """The toy bell (one note, A4) with the variations a test needs; its registry."""
    source = toy_source()
    if core_ears:
        source = source.replace("    def extract(self, audio: Audio) -> list[NoteEvent]:\n",
                                CORE_EARS, 1)
    if explore_marker:  # exploring fails loudly: a refusal must come before it
        source = source.replace(EXPLORE, EXPLORE + "        raise RuntimeError('explored')\n")
    if own_figure:
        source = source.replace('        return {"onset_error_ms": round(err, 6), "count_ok": '
                                'float(len(want) == len(got))}', OWN_FIGURE)
        source = source.replace('"count_ok": MetricSpec(', '"melody_note_accuracy": MetricSpec('
                                '"fraction", True, "the toy\'s own figure"),\n            '
                                '"count_ok": MetricSpec(')
    return PluginRegistry(fake_plugins(f"toy-{name}", {name: module}, {module: source}))


def _score(path, pitches, spacing_s=0.8):
    return write_score(path, Score(tuple(NoteEvent(0.5 + spacing_s * i, p, 60 + 20 * (i % 3), 0.3)
                                         for i, p in enumerate(pitches))))


def _tones(path, pitches, spacing_s=0.8):
    """Decaying sine tones (a recording of another instrument), 0.8 s apart."""
    sr = 44100
    t = np.arange(int((0.5 + spacing_s * len(pitches) + 0.8) * sr)) / sr
    y = np.zeros_like(t)
    for i, p in enumerate(pitches):
        on = t >= 0.5 + spacing_s * i
        dt = t[on] - (0.5 + spacing_s * i)
        y[on] += 0.3 * np.sin(2 * np.pi * 440.0 * 2 ** ((p - 69) / 12) * dt) * np.exp(-dt * 4)
    return write_audio(path, Audio(y.astype(np.float32), sr))


def test_a_score_note_still_unplayable_is_refused_before_exploring(fake_plugins, tmp_path):
    registry = _bell(fake_plugins, "bell_fit_a", explore_marker=True)
    score = _score(tmp_path / "s.mid", [69, 71, 69])  # the bell has A4 only
    with pytest.raises(AudioInputError, match=r"1 of its 3 notes\): B4 \(first at 1\.30 s\)"):
        run(registry, "bell", [], seed=0, out_dir=tmp_path / "r", score_path=score)
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"].startswith("failed: AudioInputError")


def test_skipped_and_transposed_notes_are_logged_and_in_the_metrics(fake_plugins, tmp_path,
                                                                   caplog):
    registry = _bell(fake_plugins, "bell_fit_b")
    score = _score(tmp_path / "s.mid", [69, 71, 69])
    with caplog.at_level("WARNING"):
        out, result = run(registry, "bell", [], seed=0, out_dir=tmp_path / "skip",
                          score_path=score, unplayable="skip")
    assert any("B4 (first at 1.30 s)" in r.getMessage() and "skipped" in r.getMessage()
               for r in caplog.records)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["melody_notes_unplayable"] == 1 and metrics["melody_transposition_semitones"] == 0
    assert metrics["melody_note_accuracy"] == 1.0  # both A4s played, heard by the core, on time
    assert metrics["melody_onset_time_diff_ms"] < 50
    specs = json.loads((out / "metric_specs.json").read_text())
    assert {"melody_note_accuracy", "melody_dynamics_spearman", "melody_notes_unplayable"} <= set(specs)

    up = _score(tmp_path / "up.mid", [71, 71])  # B4 B4: two semitones down onto the bell
    out, _ = run(registry, "bell", [], seed=0, out_dir=tmp_path / "auto", score_path=up)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["melody_transposition_semitones"] == -2 and metrics["melody_note_accuracy"] == 1.0
    with pytest.raises(AudioInputError, match="none of its notes"):
        run(registry, "bell", [], seed=0, out_dir=tmp_path / "none", score_path=up, transpose="none")


def test_a_target_heard_by_the_core_is_refused_before_exploring(fake_plugins, tmp_path):
    target = _tones(tmp_path / "t.wav", [69, 71, 69])
    refusing = _bell(fake_plugins, "bell_fit_c", core_ears=True, explore_marker=True)
    with pytest.raises(AudioInputError, match=r"the target .* B4 \(first at 1\.[23]"):
        run(refusing, "bell", [], seed=0, out_dir=tmp_path / "r", target_path=target)

    registry = _bell(fake_plugins, "bell_fit_d", core_ears=True, name="bell2")
    out, result = run(registry, "bell2", [], seed=0, out_dir=tmp_path / "s", target_path=target,
                      unplayable="skip")
    assert [n.pitch for n in read_score(out / "heard.mid")] == [69, 71, 69]  # what it heard
    assert [n.pitch for n in result.target.percepts] == [69, 69]  # what it played
    assert result.metrics["melody_notes_unplayable"] == 1


def test_a_plugin_figure_of_a_common_name_is_kept_beside_the_core_one(fake_plugins, tmp_path):
    registry = _bell(fake_plugins, "bell_fit_e", own_figure=True)
    out, _ = run(registry, "bell", [], seed=0, out_dir=tmp_path / "r")
    metrics = json.loads((out / "metrics.json").read_text())
    specs = json.loads((out / "metric_specs.json").read_text())
    assert metrics["plugin_melody_note_accuracy"] == 0.25
    assert metrics["melody_note_accuracy"] == 1.0
    assert specs["plugin_melody_note_accuracy"]["description"] == "the toy's own figure"


def test_bad_transpose_and_unplayable_values_are_one_line_errors(tmp_path):
    for args in (["--transpose", "up"], ["--unplayable", "drop"]):
        result = CliRunner().invoke(main, ["run", "--plugin", "guzheng_pr2", "--quiet", *args,
                                           "--out", str(tmp_path / "r")])
        assert result.exit_code == 2 and "Traceback" not in result.stderr, result.stderr
    from musician.melody_fit import check_modes

    for bad in ("1.5", "\u0661\u0662", "1_2"):  # Arabic-Indic digits, an underscore: int() reads both
        with pytest.raises(ConfigError, match="transpose must be auto, none or a number"):
            check_modes(bad, "error")
    check_modes(" -3 ", "error")


def test_a_guzheng_score_off_its_scale_is_refused_in_seconds(tmp_path):
    score = _score(tmp_path / "chromatic.mid", [60, 61, 62, 63, 64])
    result = CliRunner().invoke(main, ["run", "--plugin", "guzheng_pr2", "--quiet", "--score",
                                       str(score), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2, result.stderr
    assert "even transposed by" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r" / "experience" / "plucks.jsonl").exists()
