"""Bad inputs found by the session-26 fuzzing: each is refused in one ``error:`` line with exit
code 2 before any work, and nothing already there (a run's files, a sweep's) is overwritten.

Every case runs ``python -m musician.cli`` in a subprocess (what a user sees: stderr, exit code,
the files left). Nothing here trains or starts Ray.
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import soundfile as sf

TIMEOUT_S = 180


def musician(*args: str, cwd: Path | None = None):
    return subprocess.run([sys.executable, "-m", "musician.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=TIMEOUT_S)


def assert_one_error(result, needle: str) -> None:
    """Exit code 2 and exactly one stderr line, ``error: ...`` containing ``needle``."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert needle in lines[0], lines[0]


def test_report_writes_only_an_html_page_never_a_runs_own_file(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").write_text('{"note_accuracy": 1.0}\n')
    (tmp_path / "mine.mid").write_bytes(b"MThd")
    for target in (run / "metrics.json", tmp_path / "mine.mid"):
        before = target.read_bytes()
        assert_one_error(musician("report", str(run), "-o", str(target)), "must end in .html or .htm")
        assert target.read_bytes() == before


def test_a_sweep_directory_of_another_plugin_is_refused_and_its_sweep_json_kept(tmp_path):
    out = tmp_path / "sw"
    (out / "cells").mkdir(parents=True)
    earlier = {"plugin": "xylophone_psyonic", "learners": ["scripted"], "seeds": [0], "sets": {},
               "targets": ["default"], "created": "2026-12-01T00:00:00+00:00"}
    (out / "sweep.json").write_text(json.dumps(earlier))
    assert_one_error(musician("sweep", "--plugin", "piano_hand", "--seeds", "0", "--quiet",
                              "--out", str(out)), "holds a sweep of plugin 'xylophone_psyonic'")
    assert json.loads((out / "sweep.json").read_text()) == earlier


def test_a_sweep_key_given_twice_is_refused_not_half_dropped(tmp_path):
    assert_one_error(musician("sweep", "--plugin", "piano_hand", "--seeds", "0", "--set", "babbling_s=10",
                              "--set", "babbling_s=20", "--out", str(tmp_path / "sw")),
                     "--set babbling_s is given twice")
    assert not (tmp_path / "sw").exists()


def test_out_names_the_file_system_cannot_take_are_one_line(tmp_path):
    odd = str(tmp_path / "run\udcfe")  # a byte that is not UTF-8, as os.listdir gives it
    assert_one_error(musician("run", "--plugin", "piano_hand", "--out", odd), "is not a UTF-8 name")
    long = str(tmp_path / ("a" * 300))
    assert_one_error(musician("run", "--plugin", "piano_hand", "--out", long), "File name too long")
    assert_one_error(musician("report", long), "File name too long")
    assert_one_error(musician("new-plugin", "harp3", "--dir", long), "File name too long")
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "not_made_yet")
    assert_one_error(musician("run", "--plugin", "piano_hand", "--out", str(dangling)),
                     "is a broken symbolic link")
    assert not (tmp_path / "not_made_yet").exists()


def test_force_cannot_move_the_directory_it_runs_in_aside(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "meta.json").write_text(json.dumps({"plugin": "piano_hand", "status": "finished"}))
    assert_one_error(musician("run", "--plugin", "piano_hand", "--force", "--out", ".", cwd=run),
                     "runs inside it")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert json.loads((run / "meta.json").read_text())["status"] == "finished"


def test_an_audio_header_claiming_a_gigahertz_rate_is_refused_by_its_rate(tmp_path):
    take = tmp_path / "ghz.wav"
    t = np.arange(4410) / 44100
    sf.write(str(take), (0.5 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), 44100)
    data = bytearray(take.read_bytes())
    data[24:28] = (1_000_000_000).to_bytes(4, "little")  # the fmt chunk's sample rate
    take.write_bytes(bytes(data))
    assert_one_error(musician("transcribe", str(take)), "at most 768000 Hz is read")


def test_a_short_babbling_says_its_uneven_folds_once_in_the_log(caplog):
    """A class with fewer babbled percepts than folds: one log line, not scikit-learn's
    UserWarning with its file and line (which ``--quiet`` let through); the same splits."""
    from musician_piano_hand.learner import cv_splits

    labels = np.array([0] * 12 + [1] * 12 + [2] * 3)
    x = np.zeros((len(labels), 2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # scikit-learn's warning would fail here
        with caplog.at_level(logging.WARNING, logger="musician_piano_hand.learner"):
            splits = cv_splits(x, labels, 5, seed=3)
    assert len(splits) == 5 and sorted(np.concatenate([t for _, t in splits]).tolist()) == list(range(27))
    said = [r.getMessage() for r in caplog.records if "cross-validation folds" in r.getMessage()]
    assert len(said) == 1 and "only 3 members" in said[0]


def test_inputs_that_are_no_file_on_disk_are_named_for_what_they_are(tmp_path):
    import os

    pipe = tmp_path / "pipe.toml"
    os.mkfifo(pipe)
    assert_one_error(musician("run", "--plugin", "piano_hand", "--config", str(pipe),
                              "--out", str(tmp_path / "r")), "is not a regular file")
    assert_one_error(musician("transcribe", "/dev/zero"), "is not a regular file")
    odd = tmp_path / "take\udcff.wav"
    t = np.arange(4410) / 44100
    sf.write(os.fsencode(odd), (0.5 * np.sin(2 * np.pi * 440 * t)).astype(np.float32), 44100)
    assert_one_error(musician("transcribe", str(odd)), "has a name that is not UTF-8")
    assert not (tmp_path / "r").exists()
