"""Bad inputs to ``transcribe``, ``render``, ``report``, ``new-plugin`` and ``check`` (the s25
fuzzing report, F3, F7, F9, F10, F13-F15, F18-F21, F34): each is refused in one ``error:`` line
with exit code 2, before any work, and no input or earlier file is touched.

Every case runs ``python -m musician.cli`` in a subprocess, so the test sees what a user sees
(stderr, exit code, the files left). Nothing here trains: the real plugins only load their
config and instrument, and the one run is the toy bell's, refused before it explores.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from conftest import toy_source, write_distribution
from musician import audio_io
from musician.types import NoteEvent, Score

TIMEOUT_S = 180


def musician(*args: str, env: dict | None = None, cwd: Path | None = None):
    """``musician ARGS`` in a subprocess; the result has ``seconds``, its wall time."""
    start = time.monotonic()
    result = subprocess.run([sys.executable, "-m", "musician.cli", *args], env=env, cwd=cwd,
                            capture_output=True, text=True, timeout=TIMEOUT_S)
    result.seconds = time.monotonic() - start
    return result


def assert_one_error(result, needle: str) -> None:
    """Exit code 2 and exactly one stderr line, ``error: ...`` containing ``needle``."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert needle in lines[0], lines[0]


def write_tone(path: Path, seconds: float = 0.6, rate: int = 44100) -> Path:
    """A decaying A4 (``seconds`` long): short enough for librosa's n_fft warning."""
    t = np.arange(int(seconds * rate)) / rate
    sf.write(str(path), (0.5 * np.sin(2 * np.pi * 440.0 * t) * np.exp(-3 * t)).astype(np.float32),
             rate, subtype="PCM_16")
    return path


def write_midi(path: Path, *notes: tuple[float, int]) -> Path:
    """A MIDI file of ``(onset_s, pitch)`` notes, 0.3 s each."""
    return audio_io.write_score(path, Score(tuple(NoteEvent(t, p, 90.0, 0.3) for t, p in notes)))


@pytest.fixture
def bell_env(tmp_path) -> dict:
    """An environment in which the toy bell plugin (and its toy_slide backend) is installed."""
    root = write_distribution(tmp_path / "site", "toy-bells", {"bell": "toy_bell_commands"},
                              {"toy_bell_commands": toy_source()})
    with open(root / "toy_bells-0.1.dist-info" / "entry_points.txt", "a") as handle:
        handle.write("[musician.backends]\ntoy_slide = bell\n")
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]))


# ---- F7, F34: check ------------------------------------------------------------------------

def test_check_without_plugin_or_list_is_one_usage_line():
    assert_one_error(musician("check"), "--plugin NAME")


def test_check_list_with_a_plugin_is_refused_as_a_combination():
    assert_one_error(musician("check", "--list", "--plugin", "nope"), "takes no --plugin")


# ---- F3, F15, F19, F21: transcribe ---------------------------------------------------------

@pytest.mark.parametrize("name, output", [
    ("take.wav", "take.wav"),   # the input as -o
    ("take.mid", "take.mid"),   # an audio file named .mid: the suffix passes, the path does not
    ("take.wav", "link.mid"),   # a symbolic link to the input
])
def test_transcribe_refuses_an_output_that_is_its_input(name, output, tmp_path):
    audio = write_tone(tmp_path / "tone.wav").rename(tmp_path / name)
    if output == "link.mid":
        (tmp_path / output).symlink_to(audio)
    before = audio.read_bytes()
    result = musician("transcribe", str(audio), "-o", str(tmp_path / output))
    assert_one_error(result, "is the input file")
    assert audio.read_bytes() == before


@pytest.mark.parametrize("option, output, needle", [
    ("-o", "notes.wav", "must end in .mid or .midi"),
    ("-o", "notes", "must end in .mid or .midi"),
    ("--plot", "plot.jpg", "must end in .png"),
    ("--plot", "plot", "must end in .png"),
])
def test_transcribe_refuses_an_output_of_another_kind(option, output, needle, tmp_path):
    audio = write_tone(tmp_path / "tone.wav")
    assert_one_error(musician("transcribe", str(audio), option, str(tmp_path / output)), needle)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tone.wav"]


def test_transcribe_of_a_short_tone_writes_midi_and_png_without_warnings(tmp_path):
    audio = write_tone(tmp_path / "tone.wav")
    result = musician("transcribe", str(audio), "-o", str(tmp_path / "notes.MIDI"),
                      "--plot", str(tmp_path / "plot.png"))
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""  # no librosa UserWarning about n_fft on a short signal
    assert audio_io.read_score(tmp_path / "notes.MIDI").pitches == [69]
    assert (tmp_path / "plot.png").read_bytes()[:4] == b"\x89PNG"


def test_transcribe_refuses_a_30_minute_file_from_its_header(tmp_path):
    path = tmp_path / "long.wav"
    sf.write(str(path), np.full(1800 * 4000, 0.1, np.float32), 4000, subtype="PCM_16")
    result = musician("transcribe", str(path))
    assert_one_error(result, "at most 600 s")
    assert result.seconds < 30


# ---- F3, F13, F14: render ------------------------------------------------------------------

@pytest.mark.parametrize("name", ["song.mid", "song.wav"])  # song.wav: a MIDI file so named
def test_render_refuses_to_overwrite_its_score(name, tmp_path):
    score = write_midi(tmp_path / "song.mid", (0.2, 48)).rename(tmp_path / name)
    before = score.read_bytes()
    result = musician("render", "--plugin", "piano_hand", "--score", str(score), "-o", str(score))
    assert_one_error(result, "is the input file")
    assert score.read_bytes() == before


@pytest.mark.parametrize("output", ["x.mp3", "x.ogg", "x.txt", "xnoext"])
def test_render_refuses_an_output_that_is_not_wav_or_flac(output, tmp_path):
    score = write_midi(tmp_path / "c3.mid", (0.2, 48))
    result = musician("render", "--plugin", "piano_hand", "--score", str(score),
                      "-o", str(tmp_path / output))
    assert_one_error(result, "must end in .wav or .flac")
    assert not (tmp_path / output).exists()


def test_render_refuses_a_score_longer_than_the_plugin_accepts(tmp_path):
    score = write_midi(tmp_path / "late.mid", (0.2, 62), (150.0, 62))  # guzheng_pr2: 120 s
    result = musician("render", "--plugin", "guzheng_pr2", "--score", str(score),
                      "-o", str(tmp_path / "late.wav"))
    assert_one_error(result, "renders at most 120 s")
    assert not (tmp_path / "late.wav").exists()


# ---- F19: empty output paths ---------------------------------------------------------------

def _empty_path_args(tmp_path: Path, command: str) -> list[str]:
    if command == "render":
        score = write_midi(tmp_path / "c3.mid", (0.2, 48))
        return ["render", "--plugin", "piano_hand", "--score", str(score), "-o", ""]
    if command == "report":
        run = tmp_path / "run"
        run.mkdir()
        (run / "meta.json").write_text(json.dumps({"plugin": "nope", "status": "running"}))
        return ["report", str(run), "-o", ""]
    if command == "new-plugin":
        return ["new-plugin", "empty_dir_harp", "--dir", ""]
    return ["transcribe", str(write_tone(tmp_path / "tone.wav")), command.split()[1], ""]


@pytest.mark.parametrize("command", ["render", "transcribe -o", "transcribe --plot", "report",
                                     "new-plugin"])
def test_an_empty_output_path_is_refused_up_front(command, tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    result = musician(*_empty_path_args(tmp_path, command), cwd=cwd)
    assert_one_error(result, "is an empty path")
    assert list(cwd.iterdir()) == []
    assert not (tmp_path / "run" / "report.html").exists()


# ---- F9, F18: new-plugin -------------------------------------------------------------------

def test_new_plugin_refuses_a_300_character_name(tmp_path):
    assert_one_error(musician("new-plugin", "a" * 300, "--dir", str(tmp_path)), "at most 64")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["piano_hand", "backends"])
def test_new_plugin_refuses_the_name_of_an_installed_plugin(name, tmp_path):
    assert_one_error(musician("new-plugin", name, "--dir", str(tmp_path)), "already taken")
    assert list(tmp_path.iterdir()) == []


# ---- F10, F34: report ----------------------------------------------------------------------

@pytest.mark.parametrize("sets", [{}, "x"])  # "x": an ill-typed sweep.json too
def test_report_of_a_sweep_whose_results_lack_the_status_column_is_written(sets, tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "sweep.json").write_text(json.dumps({"plugin": "bell", "seeds": [0], "sets": sets}))
    (sweep / "results.csv").write_text('cell,learner\n"unterminated\n')
    result = musician("report", str(sweep))
    assert result.returncode == 0, result.stderr
    page = (sweep / "report.html").read_text()
    assert "0 finished, 0 failed" in page and ">unknown<" in page


def test_report_of_a_run_whose_versions_are_a_string_is_written(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "meta.json").write_text(json.dumps({"plugin": "nope", "seed": 0, "status": "finished",
                                               "versions": "v"}))
    result = musician("report", str(run))
    assert result.returncode == 0, result.stderr
    page = (run / "report.html").read_text()
    assert '<td class="versions"><span class="muted">unknown</span>' in page


def test_report_refuses_a_directory_given_twice(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "meta.json").write_text(json.dumps({"plugin": "nope", "status": "finished"}))
    result = musician("report", str(run), str(tmp_path / "." / "run" / ".." / "run"),
                      "-o", str(tmp_path / "same.html"))
    assert_one_error(result, "are the same directory")
    assert not (tmp_path / "same.html").exists()


# ---- F20: a run refused for its score ------------------------------------------------------

def test_a_run_refused_for_an_unreadable_score_prints_one_line(bell_env, tmp_path):
    score = tmp_path / "text.mid"
    score.write_text("not a MIDI file\n")
    result = musician("run", "--plugin", "bell", "--quiet", "--score", str(score),
                      "--out", str(tmp_path / "run"), env=bell_env)
    assert_one_error(result, "cannot be read")
    assert "piano roll" not in result.stderr
