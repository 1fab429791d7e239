"""Bad inputs of session 29's fuzzing: one line and exit 2, never "this is a bug"; a sweep stopped
before it wrote results.csv still shows its finished cells. Nothing here starts Ray."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import one_error_line

from musician.cli import main
from musician.config import build_config
from musician.errors import ConfigError
from musician.hearing import transcribe
from musician.report.sweep_report import rows_from_cells, write_sweep_report
from musician.types import Audio
from musician_guzheng_pr2.config import GuzhengConfig


@pytest.mark.parametrize("host", ["a..b", ".", "x" * 64 + ".com"])
def test_a_host_name_the_idna_codec_refuses_is_one_line_not_a_bug(tmp_path, host):
    result = CliRunner().invoke(main, ["sweep", "--plugin", "piano_hand", "--address",
                                       f"{host}:6379", "--out", str(tmp_path / "sweep")])
    one_error_line(result, "MusicianError", "cannot reach", "is not a valid host name")


@pytest.mark.parametrize("lead_s", [0.0, 0.005, 0.05])
def test_a_tone_sounding_from_the_first_samples_is_heard(lead_s):
    """A recording with no quiet stretch has no noise floor to measure: its one loud note is not
    a hum coming on with it (it was heard as no notes at all)."""
    sr = 44100
    tone = 0.5 * np.sin(2 * np.pi * 440.0 * np.arange(2 * sr) / sr)
    y = np.concatenate([np.zeros(int(lead_s * sr)), tone]).astype(np.float32)
    notes = transcribe(Audio(y, sr)).notes
    assert [n.pitch for n in notes] == [69]
    assert notes[0].onset_s <= lead_s + 0.01


def test_a_quiet_hum_from_the_first_sample_under_louder_notes_is_still_not_a_note():
    sr = 44100
    t = np.arange(3 * sr) / sr
    hum = 10 ** (-50 / 20) * np.sin(2 * np.pi * 103.8 * t)  # G#2, 40 dB under the note
    note = np.where(t >= 1.0, 0.5 * np.exp(-2.0 * (t - 1.0)) * np.sin(2 * np.pi * 440.0 * t), 0.0)
    notes = transcribe(Audio((hum + note).astype(np.float32), sr)).notes
    assert [n.pitch for n in notes] == [69]


@pytest.mark.parametrize("sets, words", [
    ({"strings": ["fis4", "fis4"]}, ("strings names fis4 more than once",)),
    ({"focus_strings": ["a4", "a4"], "strings": ["fis4", "a4"]}, ("focus_strings names a4",)),
    ({"geometry_valid_plucks": 700}, ("geometry_valid_plucks (700) exceeds geometry_max_plucks",)),
])
def test_the_guzheng_refuses_a_string_twice_and_a_geometry_stage_that_cannot_finish(sets, words):
    with pytest.raises(ConfigError) as caught:
        build_config(GuzhengConfig, sets, plugin="guzheng_pr2")
    for word in words:
        assert word in caught.value.message


def test_a_sweep_stopped_before_its_results_csv_is_reported_from_its_cells(tmp_path, caplog):
    """Killed before it wrote results.csv (SIGKILL, a machine that went down): the report lists
    the cells from their own files, a finished cell with its metrics, and says so."""
    sweep = tmp_path / "sweep"
    cells = {"learner=avpe__delta=2__target=default__seed=0": ("finished", {"iou": 0.7}),
             "learner=avpe__delta=2__target=default__seed=1": ("running", None),
             "learner=avpe__delta=2__target=default__seed=2": ("finished", None),  # no metrics
             "learner=avpe__delta=2__target=default__seed=10": ("finished", {"iou": 0.5,
                                                                             "safe": True})}
    for name, (status, metrics) in cells.items():
        (sweep / "cells" / name).mkdir(parents=True)
        (sweep / "cells" / name / "meta.json").write_text(json.dumps({"status": status}))
        if metrics is not None:
            (sweep / "cells" / name / "metrics.json").write_text(json.dumps(metrics))
    (sweep / "cells" / "notes").mkdir()  # a folder of the user's: no meta.json, no cell
    (sweep / "sweep.json").write_text(json.dumps({"plugin": "guzheng_pr2", "seeds": [0, 1, 2, 10]}))
    with caplog.at_level(logging.WARNING):
        rows = rows_from_cells(sweep)
    assert [(r["seed"], r["status"], r["iou"], r["safe"]) for r in rows] == [
        ("0", "finished", "0.7", ""), ("1", "running", "", ""), ("2", "unfinished", "", ""),
        ("10", "finished", "0.5", "1.0")]  # seeds in order; a bool as results.csv writes it
    assert rows[0]["learner"] == "avpe" and rows[0]["set.delta"] == "2"
    assert list(rows[0])[-3:] == ["error", "iou", "safe"]  # metrics after the fixed columns
    assert any("has no results.csv" in r.getMessage() for r in caplog.records)
    page = write_sweep_report(sweep).read_text()
    assert "4 (2 finished, 0 failed)" in " ".join(page.split())


@pytest.mark.parametrize("args", [
    ["render", "--plugin", "piano_hand", "--score", "{score}", "-o", "{tmp}/dir.wav/"],
    ["transcribe", "{fixture}", "-o", "{tmp}/heard.mid/"],
])
def test_an_output_file_that_ends_with_a_slash_is_refused_not_written_as_a_file(tmp_path, args):
    from pathlib import Path

    fixture = Path(__file__).parent / "fixtures" / "cross_instrument" / "piano_f_pentatonic.flac"
    args = [a.format(tmp=tmp_path, fixture=fixture, score=fixture.with_suffix(".mid"))
            for a in args]
    result = CliRunner().invoke(main, args)
    one_error_line(result, "OutputError", "ends with a slash: a folder, not a file")
    assert not list(tmp_path.iterdir())
