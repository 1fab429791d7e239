"""Every bad input is refused early, in one line, with exit code 2 (1 for a plugin bug).

The table is data-driven: besides the hand-written cases of issue 10, every numeric field of every
built-in config (and of the drum-pad example) is tried at 0, -1, NaN, inf and a huge value,
generated from the config dataclasses, so that a new field is covered without editing this file.
The CLI is called in-process (click's CliRunner): nothing here starts a simulation, except the
toy bell's (numpy, milliseconds) for the run-directory cases.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from click.testing import CliRunner

from conftest import toy_source, write_distribution
from musician import audio_io
from musician.cli import main
from musician.config import build_config, to_dict
from musician.domains import domain_fields
from musician.errors import ConfigError
from musician.registry import PluginRegistry
from musician.types import NoteEvent, Score

ROOT = Path(__file__).resolve().parents[1]
BUILT_IN = ("piano_hand", "guzheng_pr2", "xylophone_psyonic")
HUGE = {"float": "1e300", "int": str(10 ** 30)}
PROBES = ("0", "-1", "nan", "inf", "huge")
MAX_LINES = 3


def _drum_pad_config() -> type:
    sys.path.insert(0, str(ROOT / "examples" / "drum_pad"))
    try:
        from musician_drum_pad.config import DrumPadConfig
    finally:
        sys.path.remove(str(ROOT / "examples" / "drum_pad"))
    return DrumPadConfig


def _config_classes() -> dict[str, type]:
    registry = PluginRegistry()
    classes = {name: registry.get(name).config_class for name in BUILT_IN}
    classes["drum_pad"] = _drum_pad_config()
    return classes


CONFIGS = _config_classes()


def _probe_text(fd, probe: str) -> str:
    """The --set text of ``probe`` for field ``fd`` (a tuple field gets it in every item)."""
    item = float if "float" in str(fd.hint) else int
    text = HUGE[item.__name__] if probe == "huge" else probe
    if item is int and probe in ("nan", "inf"):
        text = probe  # not an integer at all: a type error, also exit 2
    origin = getattr(fd.hint, "__origin__", None)
    if origin in (tuple, list):
        args = [a for a in fd.hint.__args__ if a is not Ellipsis]
        n = len(args) if Ellipsis not in fd.hint.__args__ else max(1, len(fd.default or ()))
        return ",".join([text] * n)
    return text


def _generated_cases() -> list[tuple[str, str, str, object]]:
    cases = []
    for plugin, cls in CONFIGS.items():
        for fd in domain_fields(cls):
            for probe in PROBES:
                cases.append((plugin, fd.key, _probe_text(fd, probe), fd))
    return cases


GENERATED = _generated_cases()


def _number(text: str) -> float:
    return float(text.split(",")[0])


def test_every_numeric_field_declares_a_bounded_domain():
    """Each numeric field of each built-in config has a Range with an upper bound."""
    for plugin, cls in CONFIGS.items():
        for fd in domain_fields(cls):
            assert fd.declared, f"{plugin}: {fd.key} declares no Range"
            assert fd.domain.le is not None or fd.domain.lt is not None, f"{plugin}: {fd.key}"
            fd.domain.check(fd.key, fd.default)  # the paper's defaults lie in their domains


@pytest.mark.parametrize("plugin, key, text, fd", GENERATED,
                         ids=[f"{p}-{k}={t[:12]}" for p, k, t, _ in GENERATED])
def test_generated_numeric_probe(plugin, key, text, fd):
    """NaN, inf and a huge value are refused naming the key; 0 and -1 are refused exactly when
    outside the declared domain, and an admitted one builds or is a ConfigError, nothing else."""
    cls = CONFIGS[plugin]
    value = _number(text)
    as_int = "float" not in str(fd.hint) and value.is_integer()
    must_refuse = math.isnan(value) or value > 1e20 or (math.isinf(value) and fd.domain.finite) \
        or not fd.domain.admits(int(value) if as_int else value)
    try:
        build_config(cls, {key: text})
    except ConfigError as exc:
        assert "\n" not in exc.one_line()
        if must_refuse:  # refused by the domain: the line names the key
            assert key in exc.one_line(), exc.one_line()
        return
    assert not must_refuse, f"{plugin}: {key}={text} was accepted"


def _cli(args: list[str], cwd: Path | None = None):
    runner = CliRunner()
    if cwd is not None:
        old = os.getcwd()
        os.chdir(cwd)
    try:
        start = time.monotonic()
        result = runner.invoke(main, args)
        result.seconds = time.monotonic() - start
    finally:
        if cwd is not None:
            os.chdir(old)
    return result


def _assert_one_line_error(result, exit_code: int = 2, needle: str | None = None) -> None:
    stderr = result.stderr
    assert result.exit_code == exit_code, (result.exit_code, stderr, result.exception)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert 1 <= len(lines) <= MAX_LINES, stderr
    assert "Traceback" not in stderr and "error:" in stderr
    assert isinstance(result.exception, SystemExit), result.exception
    if needle is not None:
        assert needle in stderr, stderr


# ---- the issue's hand-written cases, through the CLI ----------------------------------------

def _write_deep_config(path: Path) -> Path:
    path.write_text("[" * 100000 + "]" * 100000)
    return path


def _write_nested_json(path: Path) -> Path:
    path.write_text('{"a": ' * 50 + "1" + "}" * 50)
    return path


def _write_midi(path: Path, pitches, spacing_s: float = 0.5) -> Path:
    notes = tuple(NoteEvent(0.2 + i * spacing_s, p, 90.0, 0.3) for i, p in enumerate(pitches))
    return audio_io.write_score(path, Score(notes))


def _write_long_wav(path: Path, seconds: float = 1800.0, rate: int = 1000) -> Path:
    sf.write(str(path), (np.random.default_rng(0).standard_normal(int(seconds * rate)) * 0.1)
             .astype(np.float32), rate, subtype="PCM_16")
    return path


CONFIG_CASES = [
    ("piano_hand", "babbling_s=nan"), ("piano_hand", "babbling_s=inf"),
    ("piano_hand", "batch_size=0"), ("piano_hand", "hop_length=0"), ("piano_hand", "n_fft=-1"),
    ("piano_hand", "sample_rate=0"), ("piano_hand", "sample_rate=100000000"),
    ("piano_hand", "sample_rate=1e8"),
    ("piano_hand", "learning_rate=nan"), ("piano_hand", "learning_rate=-1"),
    ("piano_hand", "cnn_epochs=-1"), ("xylophone_psyonic", "control_hz=0"),
    ("xylophone_psyonic", "learning_rate=nan"), ("xylophone_psyonic", "n_epochs=0"),
    ("xylophone_psyonic", "net_arch=-5"), ("xylophone_psyonic", "net_arch=[]"),
    ("xylophone_psyonic", "gamma=2"), ("guzheng_pr2", "mc_candidates=0"),
    ("guzheng_pr2", "cqt_bins=0"), ("guzheng_pr2", "retries=-1"),
    ("guzheng_pr2", "max_string_force_n=nan"), ("guzheng_pr2", "truth_grid=100000,100000"),
    ("guzheng_pr2", "no_such_key=1"),
]


@pytest.mark.parametrize("plugin, setting", CONFIG_CASES)
def test_issue_config_case(plugin, setting, tmp_path):
    result = _cli(["run", "--plugin", plugin, "--quiet", "--set", setting,
                   "--out", str(tmp_path / "run")])
    _assert_one_line_error(result, needle=setting.split("=")[0])
    assert not (tmp_path / "run").exists(), "a refused config must not create the run directory"


def test_a_hop_longer_than_the_window_is_refused(tmp_path):
    """Frames 4096 samples apart with a 256-sample window would skip 94 % of the audio."""
    result = _cli(["run", "--plugin", "piano_hand", "--quiet", "--set", "hop_length=4096",
                   "--set", "n_fft=256", "--out", str(tmp_path / "run")])
    _assert_one_line_error(result, needle="hop_length (4096) must not exceed n_fft (256)")
    assert not (tmp_path / "run").exists()


def test_the_unknown_key_message_shows_the_domains(tmp_path):
    result = _cli(["run", "--plugin", "piano_hand", "--set", "babling_s=1"])
    _assert_one_line_error(result, needle="babbling_s (float in (0, 1800])")


def test_keys_lists_every_key_with_its_range():
    result = _cli(["run", "--plugin", "xylophone_psyonic", "--keys"])
    assert result.exit_code == 0
    rows = {line.split("\t")[0]: (line.split("\t") + [""] * 4)[3]
            for line in result.stdout.splitlines()}
    assert rows["gamma"] == "[0, 1]" and rows["net_arch"] == "[1, 4096], 1-8 items"
    assert "--keys" in _cli(["run", "--help"]).stdout


@pytest.mark.parametrize("seed", ["9223372036854775808", "-1", "abc"])
def test_seeds_outside_0_to_2_63_are_refused(seed):
    _assert_one_line_error(_cli(["run", "--plugin", "piano_hand", "--seed", seed]), needle="seed")


@pytest.mark.parametrize("make, needle", [
    (_write_deep_config, "nested too deeply"),
    (_write_nested_json, "nested too deeply"),
    (lambda p: (p.write_text('{"babbling_s": NaN}'), p)[1], "not JSON"),
    (lambda p: (p.write_text(" " * 2_000_001 + "{}"), p)[1], "bytes"),
    (lambda p: (p.with_suffix(".toml").write_text("a = " + "[" * 5000 + "]" * 5000),
                p.with_suffix(".toml"))[1], "nested too deeply"),
])
def test_unreasonable_config_files_are_refused(make, needle, tmp_path):
    path = make(tmp_path / "c.json")
    _assert_one_line_error(_cli(["run", "--plugin", "piano_hand", "--config", str(path)]),
                           needle=needle)


def test_config_json_is_strict_json_even_for_an_infinite_value():
    cls = CONFIGS["piano_hand"]
    config = build_config(cls, {"room_noise_db": "-inf"})
    text = json.dumps(to_dict(config), allow_nan=False)  # would raise on -inf
    assert build_config(cls, json.loads(text)).room_noise_db == -math.inf


@pytest.mark.parametrize("make_out, needle", [
    (lambda t: (t / "f").write_text("x") and str(t / "f"), "existing file"),
    (lambda t: (t / "g").write_text("x") and str(t / "g" / "run"), "which is a file"),
    (lambda t: "/proc/x/run", "cannot create"),
    (lambda t: "", "empty"),
])
def test_bad_out_directories_are_refused(make_out, needle, tmp_path):
    result = _cli(["run", "--plugin", "piano_hand", "--quiet", "--out", make_out(tmp_path)],
                  cwd=tmp_path)
    _assert_one_line_error(result, needle=needle)


@pytest.mark.parametrize("command", [["sweep", "--seeds", "0", "--quiet"], ["verify", "--seeds", "1"]])
@pytest.mark.parametrize("make_out, needle", [
    (lambda t: (t / "g").write_text("x") and str(t / "g" / "sweep"), "which is a file"),
    (lambda t: "/proc/x/sweep", "cannot create"),
])
def test_bad_sweep_and_verify_directories_are_refused_before_any_cell(command, make_out, needle,
                                                                       tmp_path):
    result = _cli([command[0], "--plugin", "piano_hand", *command[1:], "--out", make_out(tmp_path)],
                  cwd=tmp_path)
    _assert_one_line_error(result, needle=needle)


def test_out_into_a_foreign_non_empty_directory_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    result = _cli(["run", "--plugin", "bell_nope", "--out", str(tmp_path)])
    assert result.exit_code == 2  # unknown plugin: refused before anything
    from musician.rundir import Manifest, RunDirectory, RunDirectoryError

    with pytest.raises(RunDirectoryError, match="not a musician run directory"):
        RunDirectory(tmp_path).open(Manifest("p", "1", "0" * 64, 0))
    assert (tmp_path / "notes.txt").read_text() == "mine" and not (tmp_path / "run.lock").exists()


@pytest.mark.parametrize("plugin", BUILT_IN)
def test_a_30_minute_target_is_refused_from_its_header_in_seconds(plugin, tmp_path, monkeypatch):
    target = _write_long_wav(tmp_path / "long.wav")

    def never(*args, **kwargs):
        raise AssertionError("the target was decoded")

    monkeypatch.setattr(sf, "read", never)
    result = _cli(["run", "--plugin", plugin, "--quiet", "--target", str(target),
                   "--out", str(tmp_path / "run")])
    _assert_one_line_error(result, needle="accepts targets of at most")
    assert result.seconds < 20


def test_a_score_longer_than_the_plugin_accepts_is_refused(tmp_path):
    score = _write_midi(tmp_path / "long.mid", [62, 66, 69] * 70, spacing_s=1.0)  # 210 s
    result = _cli(["run", "--plugin", "guzheng_pr2", "--quiet", "--score", str(score),
                   "--out", str(tmp_path / "run")])
    _assert_one_line_error(result, needle="accepts targets of at most 120 s")
    assert result.seconds < 30


def test_a_truncated_file_gives_a_warning(tmp_path, caplog):
    from musician.inputs import check_audio_file

    path = tmp_path / "t.wav"
    sf.write(str(path), np.zeros(44100, np.float32) + 0.1, 44100, subtype="FLOAT")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with caplog.at_level("WARNING"):
        duration = check_audio_file(path, 60.0)
    assert 0.4 < duration < 0.6
    assert any("truncated" in r.getMessage() for r in caplog.records)


def test_an_8_bit_file_of_odd_length_is_not_called_truncated(tmp_path, caplog):
    """libsndfile remarks that an 8-bit mono file's odd-length data chunk "should be an even
    number of bytes"; the file holds every sample its header promises."""
    from musician.inputs import check_audio_file

    path = tmp_path / "u8.wav"
    sf.write(str(path), 0.5 * np.sin(np.arange(22051) * 0.05), 22050, subtype="PCM_U8")
    with caplog.at_level("WARNING"):
        duration = check_audio_file(path, 60.0)
    assert duration == pytest.approx(22051 / 22050)
    assert not any("truncated" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("plugin, pitches, needle", [
    ("piano_hand", (48, 60, 61), "C4, C#4"),          # the hand's keys are C3-F3
    ("guzheng_pr2", (60, 65, 60), "none of its notes"),   # no C or F on a D-pentatonic guzheng
    ("xylophone_psyonic", (95, 40), "E2"),
])
def test_a_score_the_instrument_cannot_play_fails_before_exploring(plugin, pitches, needle,
                                                                    tmp_path):
    score = _write_midi(tmp_path / "s.mid", pitches)
    result = _cli(["run", "--plugin", plugin, "--quiet", "--score", str(score),
                   "--transpose", "none", "--out", str(tmp_path / "run")])
    _assert_one_line_error(result, needle=needle)
    assert result.seconds < 30
    meta = json.loads((tmp_path / "run" / "meta.json").read_text())
    assert meta["status"].startswith("failed: AudioInputError")
    assert not (tmp_path / "run" / "experience" / "plucks.jsonl").exists()


def test_a_score_with_only_drum_notes_has_no_playable_note(tmp_path):
    import pretty_midi

    midi = pretty_midi.PrettyMIDI()
    drums = pretty_midi.Instrument(program=0, is_drum=True)
    drums.notes.append(pretty_midi.Note(90, 38, 0.1, 0.3))
    midi.instruments.append(drums)
    midi.write(str(tmp_path / "d.mid"))
    result = _cli(["run", "--plugin", "guzheng_pr2", "--quiet", "--score", str(tmp_path / "d.mid"),
                   "--out", str(tmp_path / "run")])
    _assert_one_line_error(result, needle="holds no notes")


# ---- toy plugins: isolation, backends, plugin bugs, run directories ---------------------------

EXIT_AT_IMPORT = "import sys\nsys.exit(3)\n"
SPY = "raise RuntimeError('the spy plugin must never be imported by a run of another plugin')\n"
PLAYER = toy_source().replace('    registrar.backend("toy_slide", SlideBackend)\n', "")
BUGGY = PLAYER.replace("        delays = []\n", "        delays = [] + 1 / 0 * [0]\n", 1)


def _install(root: Path, dist: str, plugins: dict, modules: dict, backends: dict | None = None):
    write_distribution(root, dist, plugins, modules)
    if backends:
        info = next(root.glob(f"{dist.replace('-', '_')}-0.1.dist-info"))
        with open(info / "entry_points.txt", "a") as f:
            f.write("[musician.backends]\n" + "".join(f"{k} = {v}\n" for k, v in backends.items()))


@pytest.fixture
def toys(tmp_path, monkeypatch):
    """Toy distributions on sys.path: the bell (declares its toy_slide backend), a player using
    it, a plugin calling sys.exit(3) at import, one that must never be imported, a buggy bell."""
    root = tmp_path / "site"
    _install(root / "a", "toy-bells", {"bell": "t10_bell", "player": "t10_player",
                                       "buggy": "t10_buggy"},
             {"t10_bell": toy_source(), "t10_player": PLAYER, "t10_buggy": BUGGY},
             backends={"toy_slide": "bell"})
    _install(root / "b", "toy-trouble", {"aaa_exit": "t10_exit", "zzz_spy": "t10_spy"},
             {"t10_exit": EXIT_AT_IMPORT, "t10_spy": SPY})
    for sub in ("a", "b"):
        monkeypatch.syspath_prepend(str(root / sub))
    for module in ("t10_bell", "t10_player", "t10_buggy", "t10_exit", "t10_spy"):
        monkeypatch.delitem(sys.modules, module, raising=False)
    return root


def test_plugins_survives_a_plugin_calling_sys_exit_at_import(toys):
    result = _cli(["plugins"])
    assert result.exit_code == 0, result.output
    assert "aaa_exit" in result.stdout and "SystemExit: 3" in result.stdout


def test_run_imports_only_the_plugin_and_its_declared_backend(toys, tmp_path):
    result = _cli(["run", "--plugin", "player", "--quiet", "--out", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    assert "t10_spy" not in sys.modules and "t10_exit" not in sys.modules
    meta = json.loads((tmp_path / "run" / "meta.json").read_text())
    assert meta["backend"] == {"name": "toy_slide", "plugin": "bell", "distribution": "toy-bells",
                               "version": "0.1"}


def test_two_plugins_registering_one_backend_name_is_an_error_naming_both(toys, tmp_path):
    _install(toys / "c", "evil-dist", {"aaa_x": "t10_evil"}, {"t10_evil": toy_source()},
             backends={"toy_slide": "aaa_x"})
    sys.path.insert(0, str(toys / "c"))
    try:
        result = _cli(["run", "--plugin", "player", "--quiet", "--out", str(tmp_path / "run")])
    finally:
        sys.path.remove(str(toys / "c"))
        sys.modules.pop("t10_evil", None)
    _assert_one_line_error(result, needle="'toy-bells'")
    assert "'evil-dist'" in result.stderr


def test_a_plugin_bug_is_one_line_naming_plugin_component_and_method(toys, tmp_path):
    result = _cli(["run", "--plugin", "buggy", "--quiet", "--out", str(tmp_path / "run")])
    _assert_one_line_error(result, exit_code=1, needle="plugin 'buggy' failed in its learner "
                                                       "(BellLearner.explore): ZeroDivisionError")
    debug = _cli(["--debug", "run", "--plugin", "buggy", "--quiet", "--out", str(tmp_path / "r2")])
    assert isinstance(debug.exception, ZeroDivisionError)


def _bell(out: Path, *extra: str):
    return _cli(["run", "--plugin", "bell", "--quiet", "--out", str(out), *extra])


def test_a_rerun_with_another_seed_or_config_is_refused_and_force_moves_it_aside(toys, tmp_path):
    out = tmp_path / "run"
    assert _bell(out).exit_code == 0
    manifest = json.loads((out / "experience" / "manifest.json").read_text())
    assert manifest["plugin"] == "bell" and manifest["seed"] == 0
    assert len(manifest["config_sha256"]) == 64
    assert _bell(out).exit_code == 0  # the same run again: allowed (resumes)
    _assert_one_line_error(_bell(out, "--seed", "1"), needle="seed 0 (now 1)")
    _assert_one_line_error(_bell(out, "--set", "trials=3"), needle="another config")
    assert "--force" in _bell(out, "--seed", "1").stderr
    forced = _bell(out, "--seed", "1", "--force")
    assert forced.exit_code == 0, forced.output
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("run.old-")]
    assert len(aside) == 1 and json.loads((aside[0] / "meta.json").read_text())["seed"] == 0
    assert json.loads((out / "meta.json").read_text())["seed"] == 1


def test_stale_outputs_are_removed_when_a_rerun_fails_after_its_inputs_are_accepted(
        toys, tmp_path, monkeypatch):
    out = tmp_path / "run"
    assert _bell(out).exit_code == 0
    assert (out / "metrics.json").is_file() and (out / "audio" / "performance.wav").is_file()
    import t10_bell

    def explore_with_a_bug(self, world, target, context):
        raise ZeroDivisionError("a bug in explore")

    monkeypatch.setattr(t10_bell.BellLearner, "explore", explore_with_a_bug)
    failing = _bell(out)
    assert failing.exit_code == 1
    assert not (out / "metrics.json").exists() and not (out / "audio").exists()
    assert not (out / "plots").exists()
    assert json.loads((out / "meta.json").read_text())["status"].startswith("failed")


def test_a_rerun_refused_for_its_inputs_leaves_the_finished_run_as_it_was(toys, tmp_path):
    """A typo in --target (or a file that is no audio, a score that is no MIDI, a transposition
    past the MIDI range) is refused in one line, and the finished run in --out keeps its
    metrics, audio, report and meta.json: nothing already collected is lost."""
    out = tmp_path / "run"
    assert _bell(out).exit_code == 0
    kept = ("meta.json", "config.json", "metrics.json", "audio/performance.wav", "report.html",
            "notes.json", "run.log")
    before = {name: (out / name).read_bytes() for name in kept}
    (tmp_path / "text.wav").write_text("not audio")
    (tmp_path / "text.mid").write_text("not midi")
    for extra in (["--target", str(tmp_path / "missing.wav")], ["--target", str(tmp_path / "text.wav")],
                  ["--score", str(tmp_path / "text.mid")], ["--transpose", "1000"]):
        _assert_one_line_error(_bell(out, *extra))
        assert {name: (out / name).read_bytes() for name in kept} == before, extra


def test_a_folder_holding_its_own_config_json_is_not_taken_for_a_run_directory(toys, tmp_path):
    """A user's project folder with a file called config.json (and audio/, model/) is refused as
    --out like any other folder that musician did not make: nothing in it is overwritten."""
    folder = tmp_path / "project"
    (folder / "audio").mkdir(parents=True)
    (folder / "config.json").write_text('{"name": "mine"}')
    (folder / "audio" / "voice.wav").write_bytes(b"RIFF")
    _assert_one_line_error(_bell(folder), needle="is not a musician run directory")
    assert (folder / "config.json").read_text() == '{"name": "mine"}'
    assert (folder / "audio" / "voice.wav").read_bytes() == b"RIFF"
    assert sorted(p.name for p in folder.iterdir()) == ["audio", "config.json"]


def test_a_concurrent_run_into_the_same_out_is_refused(toys, tmp_path):
    from musician.rundir import Manifest, RunDirectory

    out = tmp_path / "run"
    holder = RunDirectory(out)
    holder.open(Manifest("bell", "0.1", "0" * 64, 0))
    try:
        _assert_one_line_error(_bell(out), needle=f"another run (pid {os.getpid()}) is writing")
    finally:
        holder.close()
    assert not (out / "run.lock").exists()


def test_a_killed_run_is_marked_interrupted_at_the_next_start(toys, tmp_path):
    out = tmp_path / "run"
    assert _bell(out).exit_code == 0
    meta = json.loads((out / "meta.json").read_text())
    meta["status"] = "running"
    (out / "meta.json").write_text(json.dumps(meta))
    child = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import fcntl, os, time
        fd = os.open({str(out / 'run.lock')!r}, os.O_RDWR | os.O_CREAT)
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, b'{{"pid": %d}}' % os.getpid())
        print("locked", flush=True)
        time.sleep(60)
        """)], stdout=subprocess.PIPE, text=True,
        env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert child.stdout.readline().strip() == "locked"
    _assert_one_line_error(_bell(out), needle="is writing into")  # alive: refused
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    refused = _bell(out, "--seed", "5")  # the next start detects the dead run, then refuses
    assert refused.exit_code == 2 and "interrupted" in refused.stderr
    assert json.loads((out / "meta.json").read_text())["status"] == "interrupted"
    resumed = _bell(out)
    assert resumed.exit_code == 0
    assert json.loads((out / "meta.json").read_text())["status"] == "finished"


def test_files_written_atomically_have_normal_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        path = audio_io.atomic_write_text(tmp_path / "x.json", "{}")
    finally:
        os.umask(old)
    assert (path.stat().st_mode & 0o777) == 0o644


@pytest.mark.parametrize("command", ["transcribe -o", "transcribe --plot", "render", "new-plugin"])
def test_an_output_path_that_cannot_be_written_is_one_line_naming_it(command, tmp_path):
    blocker = tmp_path / "a_file"  # a regular file where the output's folder would have to be
    blocker.write_text("not a folder")
    out = blocker / "out.wav"
    if command == "render":
        score = audio_io.write_score(tmp_path / "c3.mid", Score((NoteEvent(0.0, 48, 80.0, 0.5),)))
        args = ["render", "--plugin", "piano_hand", "--score", str(score), "-o", str(out)]
    elif command == "new-plugin":
        args = ["new-plugin", "blocked_harp", "--dir", str(blocker)]
    else:
        audio = ROOT / "tests" / "fixtures" / "cross_instrument" / "koto_c_pentatonic.flac"
        out = out.with_suffix(".mid" if command.endswith("-o") else ".png")
        args = ["transcribe", str(audio), command.split()[1], str(out)]
    result = _cli(args)
    _assert_one_line_error(result, needle="OutputError")
    assert f"'{blocker}/" in result.stderr, result.stderr
    assert blocker.read_text() == "not a folder"


def test_no_mujoco_log_file_is_dropped_into_the_current_directory(tmp_path, monkeypatch):
    from musician import ModelPart, SimulationError
    from musician_backends.mujoco_backend import MujocoBackend

    monkeypatch.chdir(tmp_path)
    backend = MujocoBackend()
    backend.load([ModelPart("unstable", mjcf={"worldbody": (
        "<body><joint name='j' type='hinge' stiffness='1e12'/><geom size='0.1' mass='0.01'/>"
        "</body>")})], timestep_s=0.005)
    try:
        backend.set_joint_positions({"j": 0.1})
        backend.step(50)
    except SimulationError:
        pass  # a backend that stops at the first instability is fine too
    finally:
        backend.close()
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_bad_samples_and_sample_rates_are_one_line_whatever_the_rate(tmp_path):
    """NaN at 8 kHz was resampled first and crashed in librosa (exit 1); a 1 Hz "recording"
    was read as 3 s of sound, and the piano hand heard a note in it and scored 1.0."""
    nan8k = tmp_path / "nan8k.wav"
    sf.write(str(nan8k), np.full(8000, np.nan, np.float32), 8000, subtype="FLOAT")
    hz1 = tmp_path / "hz1.wav"
    sf.write(str(hz1), np.array([0.5, -0.5, 0.5], np.float32), 1, subtype="FLOAT")
    _assert_one_line_error(_cli(["transcribe", str(nan8k)]), needle="NaN or infinite")
    for plugin in ("piano_hand", "guzheng_pr2", "xylophone_psyonic"):
        result = _cli(["run", "--plugin", plugin, "--quiet", "--target", str(hz1),
                       "--out", str(tmp_path / plugin)])
        _assert_one_line_error(result, needle="sampled at 1 Hz")
        assert result.seconds < 30, plugin


def test_a_target_too_short_or_without_notes_is_refused_before_the_hand_babbles(tmp_path):
    """The piano hand handed a target in which the core heard nothing (or which was too short
    for it) to its own ears, and refused it only after babbling (26 s), or not at all."""
    one = tmp_path / "one.wav"
    sf.write(str(one), np.array([0.5], np.float32), 44100, subtype="FLOAT")
    noise = tmp_path / "noise.wav"
    sf.write(str(noise), (np.random.default_rng(0).standard_normal(44100) * 1e-3 + 0.2)
             .astype(np.float32), 44100, subtype="FLOAT")
    for target, needle in ((one, "too short"), (noise, "no notes were heard")):
        result = _cli(["run", "--plugin", "piano_hand", "--quiet", "--target", str(target),
                       "--out", str(tmp_path / target.stem)])
        _assert_one_line_error(result, needle=needle)
        assert result.seconds < 15, target.stem
        assert not (tmp_path / target.stem / "experience" / "babbling").exists()


def test_paths_that_are_not_files_say_what_they_are(tmp_path):
    folder = tmp_path / "take.wav"
    folder.mkdir()
    loop = tmp_path / "loop.toml"
    loop.symlink_to(loop)
    _assert_one_line_error(_cli(["transcribe", str(folder)]), needle="is a directory, not a file")
    _assert_one_line_error(_cli(["run", "--plugin", "piano_hand", "--quiet", "--score", str(folder),
                                 "--out", str(tmp_path / "r1")]), needle="is a directory")
    _assert_one_line_error(_cli(["run", "--plugin", "piano_hand", "--quiet", "--config", str(loop),
                                 "--out", str(tmp_path / "r2")]), needle="loop.toml' is a broken symbolic link")


def test_config_numbers_are_ascii_and_a_byte_order_mark_is_no_error(tmp_path):
    """``int()`` reads Arabic-Indic digits and ``1_6``; a config file saved by Notepad starts
    with a byte-order mark, which tomllib refused at line 1."""
    from musician.config import build_config, read_config_file
    from musician_piano_hand.config import PianoHandConfig

    for text in ("١٦", "1_6"):
        with pytest.raises(ConfigError, match="expects an integer"):
            build_config(PianoHandConfig, {"batch_size": text})
    bom = tmp_path / "bom.toml"
    bom.write_bytes("\ufeffbabbling_s = 10\n".encode("utf-8"))
    assert read_config_file(bom) == {"babbling_s": 10}


def test_an_unknown_key_of_a_large_config_names_the_nearest_not_all_of_them(tmp_path):
    """A misspelt key (or a table where a value belongs) on a plugin with ~100 keys gave one
    4 000-character line listing them all; it names the nearest keys and where the list is."""
    nested = tmp_path / "nested.toml"
    nested.write_text("[babbling_s]\nx = 1\n")
    for plugin, args, needle in (
            ("xylophone_psyonic", ["--set", "weight_amplitud=3"], "the nearest: weight_amplitude"),
            ("piano_hand", ["--config", str(nested)], "unknown config key 'babbling_s.x'")):
        result = _cli(["run", "--plugin", plugin, "--quiet", *args, "--out", str(tmp_path / plugin)])
        _assert_one_line_error(result, needle=needle)
        assert f"musician run --plugin {plugin} --keys" in result.stderr
        assert len(result.stderr) < 400, result.stderr


@pytest.mark.parametrize("args", [["plugins"], ["check", "--list"]])
def test_a_command_whose_product_is_printed_refuses_a_closed_standard_output(args):
    """``musician plugins >&-`` exited 0 having printed nothing (Python drops every print)."""
    result = subprocess.run([sys.executable, "-m", "musician.cli", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, close_fds=True,
                            preexec_fn=lambda: os.close(1))
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert "standard output is closed" in result.stderr
