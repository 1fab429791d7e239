"""Bad inputs of session 30's fuzzing: a report leaves out what it cannot or must not show (a
name that is not UTF-8, a link out of the run directory, a damaged notes.json) with one warning
and never overwrites another run's page; help into a full standard output, a sweep target run
would refuse, an interrupted sweep cell, a learner that mishears its target, odd claims tests and
config values are each one line. Nothing here starts Ray."""

from __future__ import annotations

import base64
import datetime as dt
import json
import logging
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from click.testing import CliRunner
from conftest import one_error_line, toy_registry, toy_source, toy_variant
from test_bad_inputs_report_s26 import make_run, sources

from musician.claims import parse_claim
from musician.cli import main
from musician.config import build_config
from musician.errors import AudioInputError, ConfigError, PluginError
from musician.report import write_run_report
from musician.runner import run

NOT_UTF8 = os.fsdecode(b"bad\xff")
"""A file-name stem that is not UTF-8 (a byte another encoding wrote), as Python reads it."""


def warnings_of(result) -> list[str]:
    """The ``WARNING:`` lines a command wrote to standard error."""
    return [line for line in result.stderr.splitlines() if line.startswith("WARNING:")]


# ---- report: what it leaves out, and what it never overwrites ------------------------------------


@pytest.mark.parametrize("folder, source", [("plots", "curve.png"), ("audio", "target.wav")])
def test_a_file_whose_name_is_not_utf8_is_left_out_of_the_report_with_one_warning(
        tmp_path, folder, source):
    run_dir = make_run(tmp_path / "run")
    suffix = Path(source).suffix
    shutil.copy(run_dir / folder / source, run_dir / folder / f"{NOT_UTF8}{suffix}")
    result = CliRunner().invoke(main, ["report", str(run_dir)])
    assert result.exit_code == 0, (result.stderr, result.exception)
    page = (run_dir / "report.html").read_text()
    assert "bad" not in page and source in " ".join(sources(page))  # the others are shown
    assert len(warnings_of(result)) == 1
    assert "bad\\xff" in warnings_of(result)[0] and "not UTF-8" in warnings_of(result)[0]


@pytest.mark.parametrize("embed", [False, True])
def test_a_link_out_of_the_run_directory_is_neither_shown_nor_inlined(tmp_path, embed):
    run_dir = make_run(tmp_path / "run")
    secret = tmp_path / "secret.txt"
    secret.write_bytes(b"root:x:0:0:the secret every page would carry\n" * 4)
    (run_dir / "plots" / "passwd.png").symlink_to(secret)
    (run_dir / "audio" / "stolen.wav").symlink_to(secret)
    (run_dir / "plots" / "again.png").symlink_to("curve.png")  # inside the run: shown
    page_file = tmp_path / "page.html"
    result = CliRunner().invoke(main, ["report", *(["--embed"] if embed else []), str(run_dir),
                                       "-o", str(page_file)])
    assert result.exit_code == 0, (result.stderr, result.exception)
    page = page_file.read_text()
    assert base64.b64encode(secret.read_bytes())[:40].decode() not in page
    assert "secret" not in page and "passwd" not in page and "stolen" not in page
    assert "again" in page
    lines = warnings_of(result)
    assert len(lines) == 2 and all("outside the run directory" in line for line in lines), lines


@pytest.mark.parametrize("damage", [b'{"target": [{"onset_s": 0.5, "pi', b"[1, 2]",
                                    b'{"target": "\xff\xfe"}', "directory"])
def test_a_damaged_notes_json_is_one_warning(tmp_path, caplog, damage):
    run_dir = make_run(tmp_path / "run")
    notes = run_dir / "notes.json"
    if damage == "directory":
        notes.mkdir()
    else:
        notes.write_bytes(damage)
    with caplog.at_level(logging.WARNING):
        write_run_report(run_dir)
    said = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(said) == 1 and said[0].startswith(f"notes.json of {run_dir} "), said
    assert "no heard or played notes" in said[0]


def test_report_refuses_to_overwrite_another_runs_page(tmp_path):
    first, second = make_run(tmp_path / "first"), make_run(tmp_path / "second")
    CliRunner().invoke(main, ["report", str(second)])
    before = (second / "report.html").read_bytes()
    result = CliRunner().invoke(main, ["report", str(first), "-o", str(second / "report.html")])
    one_error_line(result, "OutputError", "is the page of another run directory", str(second))
    assert (second / "report.html").read_bytes() == before
    own = CliRunner().invoke(main, ["report", str(first), "-o", str(first / "report.html")])
    assert own.exit_code == 0, own.stderr  # a run's own page, named: written


# ---- the command line ----------------------------------------------------------------------------


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["run", "--help"]])
def test_help_into_a_full_standard_output_is_one_line(args):
    musician = Path(sys.executable).with_name("musician")
    with open("/dev/full", "w") as full:
        result = subprocess.run([str(musician), *args], stdout=full, stderr=subprocess.PIPE,
                                text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == ["error: cannot write to standard output: [Errno 28] No "
                                          "space left on device (hint: free space on the device "
                                          "written to)"]


@pytest.mark.parametrize("directory", ["dir with spaces/ü", "~", "it's"])
def test_new_plugins_next_command_is_shell_quoted(tmp_path, monkeypatch, directory):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["new-plugin", "quoted_harp", "--dir", directory])
    assert result.exit_code == 0, (result.stderr, result.exception)
    line = next(x for x in result.stdout.splitlines() if x.startswith("next: "))
    words = shlex.split(line.removeprefix("next: "))
    assert words[:4] == ["pip", "install", "-e", str(Path(directory) / "quoted_harp")]
    assert f"-e {shlex.quote(words[3])} " in line  # '~/...': no shell expands it to $HOME
    assert (tmp_path / words[3] / "pyproject.toml").is_file()  # the folder written, not $HOME's


def test_keys_of_a_plugin_without_config_says_it_cannot_be_run():
    result = CliRunner().invoke(main, ["run", "--keys", "--plugin", "backends"])
    one_error_line(result, "PluginError", "registers no config", "(hint: it cannot be run)")


# ---- sweep: a target run refuses is refused before Ray -------------------------------------------


def _target(path: Path, kind: str) -> Path:
    """A WAV target ``musician run`` refuses: empty, all zeros, NaN, or its header alone."""
    sr = 22050
    samples = {"empty": np.zeros(0), "zeros": np.zeros(sr), "nan": np.full(sr, np.nan),
               "header": 0.5 * np.sin(np.arange(sr) * 0.1)}[kind].astype(np.float32)
    sf.write(str(path), samples, sr, subtype="FLOAT")
    if kind == "header":
        with open(path, "r+b") as f:
            f.truncate(80)  # the header promises a second the file does not hold
    return path


@pytest.mark.parametrize("kind, words", [("empty", "is empty (0 samples)"),
                                         ("zeros", "is silent"),
                                         ("nan", "contains NaN or infinite samples"),
                                         ("header", "is empty (0 samples)")])
def test_a_sweep_refuses_a_target_run_refuses_with_runs_line_before_ray(tmp_path, kind, words):
    """Refused as `musician run` refuses it (the address, tried after the checks, answers no)."""
    target = _target(tmp_path / f"{kind}.wav", kind)
    result = CliRunner().invoke(main, ["sweep", "--plugin", "piano_hand", "--out",
                                       str(tmp_path / "sw"), "--address", "127.0.0.1:1",
                                       "--quiet", "--target", str(target)])
    lines = result.stderr.splitlines()
    assert result.exit_code == 2, result.stderr
    assert lines[-1].startswith(f"error: AudioInputError: audio file {str(target)!r} {words}")
    assert all("is truncated" in line for line in lines[:-1]), lines  # run's warning, as run


# ---- runs: interrupted, and misheard after exploring -------------------------------------------


EXPLORE = "        delays = []\n"
FIT = "    def fit(self, experience, context) -> None:\n"
MISHEARING = """    def extractor(self):
        class Misheard(BellEars):
            def extract(self, audio):
                return [NoteEvent(n.onset_s, 40, n.velocity) for n in super().extract(audio)]
        return Misheard(self.config)

"""


@pytest.fixture(scope="module")
def registry(tmp_path_factory):
    """The good toy bell (which provides the toy backend), one whose exploring is ended by a
    SystemExit (as Ray ends a sweep's worker), and one whose trained ears hear E2 for A4."""
    modules = {"toy_good": toy_source(),
               "toy_exits": toy_variant(EXPLORE, "        raise SystemExit(1)\n"),
               "toy_mishears": toy_variant(FIT, MISHEARING + FIT)}
    with toy_registry(tmp_path_factory.mktemp("s30"), "toy-s30", modules) as registry:
        yield registry


def test_a_plugins_own_system_exit_is_a_failure_not_an_interruption(registry, tmp_path):
    """A plugin (or a library in it) calling sys.exit(1) failed; only Ctrl-C or SIGTERM stop a
    run from outside (review of session 30: an "interrupted" status hid the failure)."""
    with pytest.raises(SystemExit):
        run(registry, "exits", [{}], 0, tmp_path / "cell")
    assert json.loads((tmp_path / "cell" / "meta.json").read_text())["status"] == "failed: SystemExit: 1"


def test_a_learner_that_hears_none_of_its_targets_notes_is_blamed_not_the_target(registry,
                                                                                tmp_path):
    sr = 44100
    t = np.arange(3 * sr) / sr
    bell = sum(np.where(t >= s, 0.3 * np.sin(2 * np.pi * 440 * (t - s)) * np.exp(-3 * (t - s)), 0)
               for s in (0.5, 1.5, 2.5))
    target = tmp_path / "bells.wav"
    sf.write(str(target), bell.astype(np.float32), sr)
    score = Path(registry.get("good").default_score)
    with pytest.raises(PluginError) as caught:
        run(registry, "mishears", [{}], 0, tmp_path / "run", target, score)
    line = caught.value.one_line()
    assert "the learner's hearing heard none of the notes of the target" in line
    assert "it heard E2" in line and "the instrument plays A4" in line
    assert "--transpose" not in line and caught.value.exit_code == 2


def test_a_target_that_moves_with_its_score_is_not_sent_to_transpose_auto():
    """A target heard before exploring is shifted as the score is: with --transpose auto in
    force, its hint must not say "try --transpose auto"."""
    from types import SimpleNamespace

    from musician.melody_fit import fit_melody
    from musician.types import NoteEvent

    bell = SimpleNamespace(notes=(69,), playable=lambda pitch: pitch == 69)
    with pytest.raises(AudioInputError) as caught:
        fit_melody([NoteEvent(0.5, 40, 100.0)], bell, 0, "error", "bells.wav", "target",
                   shift_from="the score")
    assert "--transpose" not in caught.value.hint
    assert caught.value.hint.startswith("the target is transposed as the score is (+0 semitones)")


# ---- claims and config values --------------------------------------------------------------------


@pytest.mark.parametrize("test, written", [("0.5 < note_accuracy", "note_accuracy > 0.5"),
                                           ("60>=onset_ms", "onset_ms <= 60")])
def test_a_claim_with_its_number_on_the_left_says_to_write_the_metric_on_the_left(test, written):
    metric = test.replace("=", " ").replace("<", " ").replace(">", " ").split()[-1]
    with pytest.raises(ConfigError) as caught:
        parse_claim({"id": "c", "metric": metric, "test": test}, ["default"], "claims.toml")
    assert "write the metric on the left" in caught.value.message
    assert caught.value.hint == f'test = "{written}"'


@pytest.mark.parametrize("test", ["note_accuracy > note_accuracy", "play_by_ear >= play_by_ear"])
def test_a_claim_comparing_a_thing_with_itself_is_refused(test):
    with pytest.raises(ConfigError) as caught:
        parse_claim({"id": "c", "metric": "note_accuracy", "test": test},
                    ["default", "play_by_ear"], "claims.toml")
    assert "with itself" in caught.value.message


@pytest.mark.parametrize("value, shown", [(dt.date(1979, 5, 27), "1979-05-27"),
                                          (dt.datetime(1979, 5, 27, 7, 32), "1979-05-27T07:32:00"),
                                          (dt.time(7, 32), "07:32:00")])
def test_a_toml_date_in_a_config_is_shown_as_toml_writes_it(value, shown):
    from musician_piano_hand.config import PianoHandConfig

    with pytest.raises(ConfigError) as caught:
        build_config(PianoHandConfig, {"babbling_s": value}, plugin="piano_hand")
    assert caught.value.message.endswith(f"got {shown}") and "datetime" not in caught.value.message


def test_an_interrupted_sweeps_cells_say_interrupted_in_their_own_meta(tmp_path):
    """An interrupted sweep's embedded cluster ends its workers with a SystemExit, which the cell's
    run records as ``failed: SystemExit: 1`` (a plugin's own sys.exit is a failure): once the
    workers are gone, the driver writes ``interrupted`` into the cells it stopped, and leaves a
    cell that failed on its own or finished as it is."""
    from musician.sweep import CellOutcome, mark_interrupted_cells

    statuses = {"stopped": "failed: SystemExit: 1", "broke": "failed: ValueError: bad",
                "done": "finished", "stopped_late": "failed: SystemExit: 1"}
    for cell, status in statuses.items():
        (tmp_path / cell).mkdir()
        (tmp_path / cell / "meta.json").write_text(json.dumps({"status": status, "seed": 3}))
    outcomes = {"stopped": CellOutcome("interrupted", None, "interrupted"),
                "broke": CellOutcome("interrupted", None, "interrupted"),
                "done": CellOutcome("finished", 1.0),
                "stopped_late": CellOutcome("failed", None, "SystemExit: 1")}
    assert mark_interrupted_cells(tmp_path, outcomes) == ["stopped"]
    after = {cell: json.loads((tmp_path / cell / "meta.json").read_text()) for cell in statuses}
    assert after["stopped"] == {"status": "interrupted", "seed": 3}
    assert [after[c]["status"] for c in ("broke", "done", "stopped_late")] == [
        "failed: ValueError: bad", "finished", "failed: SystemExit: 1"]
