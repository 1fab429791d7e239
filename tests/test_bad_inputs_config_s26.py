"""Config values that are refused in one short line (session 26 of the fuzzing, findings 6, 11
and 15).

* An integer of 10^309 or more (a JSON/TOML file, or ``--set``) was an OverflowError, exit 1,
  where a smaller one is the range error: no float holds it, and the error formatted it as one.
* A JSON config giving a key twice silently kept the last value; TOML refuses it, so does JSON.
* An error line echoed a bad value in full (a 5 000-character ``--set`` value gave a
  5 000-character line): the value is cut to 40 characters and its length.

Nothing here starts a simulation: config errors exit 2 before any work.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from musician.cli import main
from musician.config import build_config, parse_set_options, read_config_file
from musician.domains import Range, check_seed
from musician.errors import ConfigError, shorten
from musician_piano_hand.config import PianoHandConfig

ROOT = Path(__file__).resolve().parents[1]
SHORT_LINE = 300
"""An error line about one bad value is at most this long (it names the key, the domain and a
hint besides)."""


def _run(*args: str, plugin: str = "piano_hand", out: Path):
    """``musician run --plugin PLUGIN --quiet ARGS --out OUT`` in-process."""
    return CliRunner().invoke(main, ["run", "--plugin", plugin, "--quiet", *args,
                                     "--out", str(out)])


def assert_refused(result, *needles: str, limit: int = SHORT_LINE) -> str:
    """Exit 2, one short ``error: ConfigError`` line holding every needle; the line."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 2, (result.exit_code, result.stderr[-2000:], result.exception)
    assert len(lines) == 1 and lines[0].startswith("error: ConfigError"), result.stderr[-2000:]
    assert len(lines[0]) <= limit, lines[0][:2000]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def _one_line(exc_info) -> str:
    line = exc_info.value.one_line()
    assert "\n" not in line and len(line) <= SHORT_LINE, line[:2000]
    return line


# ---- 6: an integer of 10^309 or more is the range error, not an OverflowError ----------------

@pytest.mark.parametrize("suffix", [".json", ".toml"])
def test_an_integer_too_large_for_a_float_in_a_config_file_is_the_range_error(suffix, tmp_path):
    path = tmp_path / f"big{suffix}"
    sep = ": " if suffix == ".json" else " = "
    key = '"batch_size"' if suffix == ".json" else "batch_size"
    body = f"{key}{sep}1{'0' * 309}"
    path.write_text("{" + body + "}" if suffix == ".json" else body + "\n")
    result = _run("--config", str(path), out=tmp_path / "run")
    assert_refused(result, "'batch_size' must be in [1, 4096], got 1e+309")
    assert not (tmp_path / "run").exists()


def test_an_integer_too_large_for_a_float_through_set_is_the_range_error(tmp_path):
    result = _run("--set", f"n_steps=1{'0' * 320}", plugin="xylophone_psyonic", out=tmp_path / "r")
    assert_refused(result, "'n_steps' must be in", "got 1e+320")


def test_the_cli_exits_2_for_a_huge_integer_in_a_fresh_process(tmp_path):
    """The finding's command as a user types it: exit 2 (was 1, an OverflowError)."""
    path = tmp_path / "big.json"
    path.write_text('{"batch_size": 1' + "0" * 309 + "}")
    proc = subprocess.run([sys.executable, "-m", "musician.cli", "run", "--plugin", "piano_hand",
                           "--quiet", "--config", str(path), "--out", str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "must be in [1, 4096], got 1e+309" in proc.stderr and "Overflow" not in proc.stderr


@pytest.mark.parametrize("value, shown", [
    (10 ** 309, "1e+309"), (-(10 ** 309), "-1e+309"), (12345 * 10 ** 400, "1.23e+404"),
    (10 ** 4400, "1e+4400"),  # more digits than str() writes
], ids=["1e309", "-1e309", "1.23e404", "1e4400"])
def test_a_huge_integer_is_shown_in_three_digits(value, shown):
    with pytest.raises(ConfigError) as info:
        Range(ge=1, le=4096).check("batch_size", value)
    assert _one_line(info).endswith(f"got {shown} (hint: `musician run --plugin <name> --keys` "
                                    f"lists every key's range)")


def test_a_huge_integer_for_a_float_key_is_a_config_error():
    """``float(10**309)`` overflows: a float key given such an integer in a file."""
    for key in ("timestep_s", "babbling_s"):
        with pytest.raises(ConfigError) as info:
            build_config(PianoHandConfig, {key: 10 ** 309})
        assert f"config key {key!r}" in _one_line(info)


def test_a_huge_seed_is_shown_shortly():
    with pytest.raises(ConfigError) as info:
        check_seed(10 ** 400)
    assert "got 1e+400" in _one_line(info)
    with pytest.raises(ConfigError, match="got 9223372036854775808$"):
        check_seed(2 ** 63)  # a seed just outside is still shown in full


# ---- 11: a JSON config giving a key twice is refused, as TOML refuses it ---------------------

@pytest.mark.parametrize("text, key", [
    ('{"babbling_s": 600, "cv_folds": 2, "babbling_s": 10}', "'babbling_s'"),
    ('{"ppo": {"learning_rate": 0.1, "learning_rate": 0.2}}', "'learning_rate'"),
    ('{"a": [{"x": 1, "x": 1}]}', "'x'"),  # the same value twice is refused too
])
def test_a_json_config_giving_a_key_twice_is_refused(text, key, tmp_path):
    path = tmp_path / "dup.json"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        read_config_file(path)
    line = _one_line(info)
    assert f"config file {str(path)!r} gives key {key} twice" in line


def test_a_json_config_giving_a_key_twice_exits_2_through_the_cli(tmp_path):
    path = tmp_path / "dup.json"
    path.write_text('{"babbling_s": 600, "cv_folds": 2, "babbling_s": 10}')
    assert_refused(_run("--config", str(path), out=tmp_path / "run"), "dup.json",
                   "gives key 'babbling_s' twice")


def test_a_json_config_with_each_key_once_still_reads(tmp_path):
    path = tmp_path / "ok.json"
    path.write_text('{"babbling_s": 10, "ppo": {"learning_rate": 0.1}, "b": [{"x": 1}, {"x": 2}]}')
    assert read_config_file(path) == {"babbling_s": 10, "ppo": {"learning_rate": 0.1},
                                      "b": [{"x": 1}, {"x": 2}]}


# ---- 15: an error line cuts a long value to 40 characters and its length ---------------------

def test_shorten_keeps_a_short_text_and_cuts_a_long_one():
    assert shorten("abc") == "abc"
    assert shorten("x" * 40) == "x" * 40
    assert shorten("x" * 5000) == "x" * 40 + "... (5000 characters)"
    assert shorten("abcdef", 3) == "abc... (6 characters)"


@pytest.mark.parametrize("key, value, needle", [
    ("babbling_s", "x" * 5000, "expects a number"),
    ("batch_size", "1" + "0" * 5000, "expects an integer"),  # more digits than int() reads
    ("batch_size", "y" * 5000, "expects an integer"),
    ("profiles_k", "[" + "1," * 3000, "expects a list"),
    ("legato", "z" * 5000, "expects a boolean"),
    ("keys", "C3 " * 2000, "names a key twice"),
    ("keys", "Q" * 5000, "is not a note name"),
], ids=["float", "int-digits", "int", "list", "bool", "keys-twice", "keys-note"])
def test_a_long_bad_value_is_cut_in_the_error_line(key, value, needle):
    with pytest.raises(ConfigError) as info:
        build_config(PianoHandConfig, {key: value})
    line = _one_line(info)
    assert needle in line and "characters)" in line, line


def test_a_long_bad_value_of_a_file_is_cut_too(tmp_path):
    path = tmp_path / "long.json"
    path.write_text('{"babbling_s": "' + "x" * 5000 + '"}')
    with pytest.raises(ConfigError) as info:
        build_config(PianoHandConfig, read_config_file(path))
    assert "(5002 characters)" in _one_line(info)


def test_a_long_set_without_a_value_or_with_an_unknown_key_is_cut():
    with pytest.raises(ConfigError) as info:
        parse_set_options(["x" * 5000])
    assert "--set expects key=value" in _one_line(info)
    with pytest.raises(ConfigError) as info:
        build_config(PianoHandConfig, {"k" * 5000: "1"})
    assert "unknown config key" in info.value.one_line()
    assert "k" * 100 not in info.value.one_line()


@pytest.mark.parametrize("setting, needle", [
    ("babbling_s=" + "x" * 5000, "'babbling_s' expects a number"),
    ("keys=" + "C3 " * 2000, "names a key twice"),
    ("batch_size=1" + "0" * 5000, "'batch_size' expects an integer"),
], ids=["babbling_s", "keys", "batch_size"])
def test_the_findings_long_values_through_the_cli_are_one_short_line(setting, needle, tmp_path):
    assert_refused(_run("--set", setting, out=tmp_path / "run"), needle, "characters)")
