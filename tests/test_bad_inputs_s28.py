"""Bad inputs and failing outputs of session 28's fuzzing: one line and exit 2 (or a quiet 141
for a closed pipe), never "this is a bug"; a plot that fails keeps the run's results.

Nothing here starts Ray or a long simulation.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import one_error_line

from musician import sweep
from musician.audio_io import write_score
from musician.cli import main
from musician.config import build_config, parse_set_options
from musician.errors import AudioInputError, ConfigError, PluginError
from musician.hearing import transcribe
from musician.rundir import RunDirectoryError, check_out_dir
from musician.runner import draw_plots
from musician.types import Audio, NoteEvent, Score
from musician_piano_hand.config import PianoHandConfig

FIXTURES = Path(__file__).parent / "fixtures" / "cross_instrument"
CLI = [sys.executable, "-m", "musician.cli"]


def invoke(*args: str):
    return CliRunner().invoke(main, list(args))


def shell(command: str, **env: str) -> subprocess.CompletedProcess:
    """``command`` in bash from the repository root, with ``env`` added to the environment."""
    return subprocess.run(["bash", "-c", command], capture_output=True, text=True, timeout=120,
                          env={**os.environ, **env}, cwd=Path(__file__).parents[1])


# ---- 1: a plot that fails, and an MPLBACKEND matplotlib does not know ------------------------

def test_a_failing_plot_is_one_warning_and_the_metrics_are_kept(tmp_path, caplog):
    class BrokenPlots:
        def plot(self, inputs, metrics, plots_dir):
            raise ValueError("Key backend: 'bogus' is not a valid value for backend")

    with caplog.at_level(logging.WARNING, logger="musician.runner"):
        draw_plots(BrokenPlots(), SimpleNamespace(), {"note_accuracy": 1.0}, tmp_path / "plots")
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warned) == 1 and "could not be drawn" in warned[0] and "kept" in warned[0]


def test_a_run_whose_plots_fail_finishes_with_its_metrics(tmp_path, monkeypatch):
    from musician_piano_hand.evaluator import PianoHandEvaluator

    def broken(self, inputs, metrics, plots_dir):
        raise RuntimeError("a plotting bug")

    monkeypatch.setattr(PianoHandEvaluator, "plot", broken)
    out = tmp_path / "run"
    result = invoke("run", "--plugin", "piano_hand", "--quiet", "--set", "babbling_s=8",
                    "--set", "cv_folds=2", "--out", str(out))
    assert result.exit_code == 0, result.stderr[-2000:]
    assert [line for line in result.stderr.splitlines() if "could not be drawn" in line]
    assert json.loads((out / "meta.json").read_text())["status"] == "finished"
    assert "note_accuracy" in json.loads((out / "metrics.json").read_text())


def test_a_full_disk_at_the_end_of_a_run_names_the_run_and_keeps_its_metrics(tmp_path,
                                                                            monkeypatch):
    import errno

    from musician import audio_io

    def full(path, audio, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(audio_io, "write_audio", full)
    out = tmp_path / "run"
    result = invoke("run", "--plugin", "piano_hand", "--quiet", "--set", "babbling_s=8",
                    "--set", "cv_folds=2", "--out", str(out))
    one_error_line(result, "OutputError", "cannot write the run's files in", str(out),
                   "No space left", "goes on from the run's experience")
    assert "note_accuracy" in json.loads((out / "metrics.json").read_text())  # written first
    assert json.loads((out / "meta.json").read_text())["status"].startswith("failed")


def test_transcribe_plots_whatever_mplbackend_says(tmp_path):
    png = tmp_path / "heard.png"
    done = shell(f"{' '.join(CLI)} transcribe {FIXTURES / 'piano_e4_g4.flac'} --plot {png}",
                 MPLBACKEND="bogus")
    assert done.returncode == 0, done.stderr[-2000:]
    assert png.stat().st_size > 1000 and "E4" in done.stdout


# ---- 2, 10: a percept too short for the note network or the pitch tracker ---------------------

@pytest.mark.parametrize("sets, needle, hint", [
    ({"percept_s": 0.02}, "fewer than the note network's 4 spectrogram frames", "percept_s >= 0.041"),
    ({"percept_s": 0.04}, "fewer than the note network's 4 spectrogram frames", "percept_s >= 0.041"),
    ({"sample_rate": 10000}, "fewer than the pitch tracker's frame", "sample_rate >= 10240")])
def test_a_percept_too_short_to_hear_is_refused_by_the_config(sets, needle, hint):
    with pytest.raises(ConfigError, match=needle) as err:
        build_config(PianoHandConfig, sets)
    assert hint in err.value.hint
    build_config(PianoHandConfig, {"percept_s": 0.05})  # four frames: the network runs


# ---- 3: a babbling too short for the cross-validation -----------------------------------------

def test_fewer_notes_of_every_key_than_folds_is_a_plugin_error_with_the_way_out():
    from musician_piano_hand.learner import cv_splits

    labels = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 3])
    with pytest.raises(PluginError, match=r"at most 4 heard notes of any key, fewer than the 5") as err:
        cv_splits(np.zeros((len(labels), 1)), labels, 5, 0)
    assert "cv_folds <= 4" in err.value.hint
    assert len(cv_splits(np.zeros((len(labels), 1)), labels, 3, 0)) == 3


# ---- 5, 14: audio the hearing cannot hear -----------------------------------------------------

def test_audio_shorter_than_the_hearings_window_is_refused_without_a_librosa_warning():
    tone = 0.5 * np.sin(2 * np.pi * 440.0 * np.arange(int(0.15 * 22050)) / 22050)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a library's warning would fail here
        with pytest.raises(AudioInputError, match="too short") as err:
            transcribe(Audio(tone.astype(np.float32), 22050))
    assert "0.19 s" in err.value.hint
    t = np.arange(int(0.1 * 22050)) / 22050  # 0.3 s: a struck A4 from 0.1 s is heard
    struck = np.zeros(int(0.3 * 22050), np.float32)
    struck[2205:2205 + len(t)] = 0.5 * np.sin(2 * np.pi * 440.0 * t) * np.exp(-3 * t)
    assert [n.pitch for n in transcribe(Audio(struck, 22050))] == [69]


def test_a_tone_above_the_analysed_band_is_not_heard_as_a_note():
    ultra = 0.5 * np.sin(2 * np.pi * 20000.0 * np.arange(44100) / 44100)
    with pytest.raises(AudioInputError, match="above 11.025 kHz"):
        transcribe(Audio(ultra.astype(np.float32), 44100))


# ---- 6, 7: standard output closed, full, or unable to show a name ----------------------------

def test_a_closed_pipe_ends_quietly_and_a_full_device_is_one_line():
    closed = shell(f"{' '.join(CLI)} run --plugin piano_hand --keys | true; "  # read by no one
                   "echo \"rc=${PIPESTATUS[0]}\" >&2")
    assert closed.stderr.strip().splitlines() == ["rc=141"], closed.stderr[-2000:]
    full = shell(f"{' '.join(CLI)} run --plugin piano_hand --keys > /dev/full")
    lines = full.stderr.strip().splitlines()
    assert full.returncode == 2 and len(lines) == 1, full.stderr[-2000:]
    assert lines[0].startswith("error: cannot write to standard output:") and "No space" in lines[0]


def test_a_file_name_the_terminal_cannot_encode_is_escaped(tmp_path):
    odd = tmp_path / "t\u00f6n\u00eb \u2713.flac"
    shutil.copy(FIXTURES / "piano_e4_g4.flac", odd)
    done = shell(f"{' '.join(CLI)} transcribe '{odd}'", PYTHONIOENCODING="ascii")
    assert done.returncode == 0, done.stderr[-2000:]
    assert "t\\xf6n\\xeb" in done.stdout


# ---- 8, 9: --set values given twice, or left empty ----------------------------------------------

def test_a_set_key_given_twice_is_refused_with_both_values(tmp_path):
    with pytest.raises(ConfigError, match=r"'babbling_s' is given twice \('abc' and '8'\)"):
        parse_set_options(["babbling_s=abc", "babbling_s=8"])
    score = write_score(tmp_path / "s.mid", Score((NoteEvent(0.1, 48, 80, 0.3),)))
    result = invoke("render", "--plugin", "piano_hand", "--score", str(score), "-o",
                    str(tmp_path / "r.wav"), "--set", "babbling_s=abc", "--set", "babbling_s=8")
    one_error_line(result, "ConfigError", "given twice")
    assert not (tmp_path / "r.wav").exists()


@pytest.mark.parametrize("option, value, needle", [("--set", "babbling_s=8,,9", "value 2 of '8,,9'"),
                                                   ("--learner", "default,,nearest", "empty item")])
def test_an_empty_item_in_a_sweep_list_is_refused_before_ray(tmp_path, option, value, needle):
    out = tmp_path / "sw"
    one_error_line(invoke("sweep", "--plugin", "piano_hand", option, value, "--out", str(out),
                          "--quiet"), "ConfigError", needle)
    assert not out.exists()


# ---- 11: a score with no playable note, whatever --unplayable says ------------------------------

@pytest.mark.parametrize("extra, needle", [(["--unplayable", "skip"], "no shift that --transpose auto tries"),
                                           (["--transpose", "none"], "try --transpose auto")])
def test_no_playable_note_is_told_a_way_that_can_help(tmp_path, extra, needle):
    score = write_score(tmp_path / "high.mid", Score((NoteEvent(0.1, 127, 80, 0.3),)))
    line = one_error_line(invoke("run", "--plugin", "piano_hand", "--quiet", "--score",
                                 str(score), *extra, "--out", str(tmp_path / "r")),
                          "AudioInputError", "none of its notes", needle)
    assert "--unplayable skip to play the others" not in line


# ---- 12: a refused sweep into an earlier sweep's directory says only why ----------------------

def test_a_refused_sweep_does_not_warn_that_the_grid_changed(tmp_path, monkeypatch):
    out = tmp_path / "sw"
    out.mkdir()
    (out / "sweep.json").write_text(json.dumps({"plugin": "piano_hand", "learners": ["nearest"],
                                                "seeds": [7], "sets": {}, "targets": [""]}))
    monkeypatch.setattr(sweep, "ADDRESS_WAIT_S", 0.2)
    result = invoke("verify", "--plugin", "piano_hand", "--seeds", "1", "--quiet",
                    "--out", str(out), "--address", "127.0.0.1:1")
    one_error_line(result, "MusicianError", "nothing answers")
    assert json.loads((out / "sweep.json").read_text())["seeds"] == [7]


# ---- 15: an --out inside a run, keys with a negative octave, config files ---------------------

def test_an_out_inside_another_run_directory_is_refused(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "meta.json").write_text(json.dumps({"plugin": "piano_hand", "status": "finished"}))
    with pytest.raises(RunDirectoryError, match="lies inside the run directory"):
        check_out_dir(run / "sub")
    assert not (run / "sub").exists()
    assert check_out_dir(tmp_path / "beside") == tmp_path / "beside"


def test_a_key_range_from_a_negative_octave_is_read_as_one():
    from musician_piano_hand.keyboard import parse_keys

    with pytest.raises(ConfigError, match="C-1 lies outside a piano's range"):
        parse_keys("C-1-G9")
    assert parse_keys("A0-C8")[0] == 21 and len(parse_keys("A0-C8")) == 88


def test_an_empty_unknown_table_is_refused_and_an_integral_decimal_is_an_integer():
    with pytest.raises(ConfigError, match="unknown config table 'nonexistent_section'"):
        build_config(PianoHandConfig, {"nonexistent_section": {}})
    assert build_config(PianoHandConfig, {"cv_folds": "2.0"}).cv_folds == 2  # as 2.0 in a file
    with pytest.raises(ConfigError, match="expects an integer"):
        build_config(PianoHandConfig, {"cv_folds": "2.5"})


def test_synth_settings_with_the_sampled_voice_are_said_once_to_do_nothing(caplog):
    from musician_piano_hand.instrument import PianoKeyboard, warn_ignored_synth_settings

    warn_ignored_synth_settings.cache_clear()
    with caplog.at_level(logging.WARNING, logger="musician_piano_hand.instrument"):
        PianoKeyboard(PianoHandConfig(output_gain=1.0))
        PianoKeyboard(PianoHandConfig(output_gain=1.0))  # every cell builds one: said once
        PianoKeyboard(PianoHandConfig(output_gain=1.0, voice="synth"))
        PianoKeyboard(PianoHandConfig())
    warned = [r.getMessage() for r in caplog.records]
    assert warned == ["output_gain is a setting of the synth voice only: the sampled voice "
                      "ignores it"]

