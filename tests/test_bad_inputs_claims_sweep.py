"""Bad inputs of ``musician sweep`` and ``musician verify`` (fuzzing report s25: F4, F6, F8, F12,
F16, F22, F23, F32, F33): each is refused with one ``error:`` line and exit code 2, before Ray is
imported, and nothing already there is touched.

The CLI runs as ``python -m musician.cli`` in a subprocess that reports, after it exits, whether
it imported ray, under a 2 GiB address-space limit (a seed list that were built in full would fail
there instead of filling the machine's memory). Where a refusal in the old code would have reached
Ray, ``--address 127.0.0.1:1`` (nothing listens there) keeps it from starting a cluster.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from toy_learners import install_toy_learners

from musician.claims import parse_claim, read_claims
from musician.errors import ConfigError, MusicianError

NOWHERE = ["--address", "127.0.0.1:1"]
"""An address nothing listens at: the old code stopped there instead of starting Ray."""

MEMORY_LIMIT = 2 * 1024 ** 3

PROBE = """\
import runpy, sys
sys.argv[0] = "musician"
try:
    runpy.run_module("musician.cli", run_name="__main__", alter_sys=True)
finally:
    print("ray imported" if "ray" in sys.modules else "ray not imported")
"""
"""Runs the CLI, then says on stdout whether it imported ray (also after sys.exit)."""

GOOD_CLAIM = '[[claims]]\nid = "c1"\nmetric = "onset_error_ms"\ntest = "onset_error_ms <= 5"\n'


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict[str, str]:
    """An environment whose PYTHONPATH finds the toy plugin ``bells`` (learners bell, late, ...)."""
    return install_toy_learners(tmp_path_factory.mktemp("site"))


@pytest.fixture
def registry(env, monkeypatch):
    """A registry that finds ``bells`` in this process (its module dropped again afterwards)."""
    from musician.registry import PluginRegistry

    root = env["PYTHONPATH"].split(os.pathsep)[0]
    monkeypatch.syspath_prepend(root)
    sys.modules.pop("toy_bells_learners", None)
    yield PluginRegistry()
    sys.modules.pop("toy_bells_learners", None)


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def musician(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    """``musician ARGS`` in a subprocess; ``.seconds`` is its wall time."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", PROBE, *args], env=env,
                          capture_output=True, text=True, timeout=120, preexec_fn=_limit_memory)
    done.seconds = time.monotonic() - start
    return done


def assert_refused(done: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit 2, exactly one stderr line, ``error: ...`` holding every needle, and no ray imported;
    returns the line."""
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr[-2000:]
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "ray not imported" in done.stdout, done.stdout
    return lines[0]


def sweep(env: dict[str, str], out: Path, *args: str) -> subprocess.CompletedProcess:
    return musician(env, "sweep", "--plugin", "bells", "--quiet", "--out", str(out), *args)


def verify(env: dict[str, str], out: Path, *args: str) -> subprocess.CompletedProcess:
    return musician(env, "verify", "--plugin", "bells", "--quiet", "--out", str(out), *args)


# ---- claims files (F6, F32, F12, F22) -------------------------------------------------------

MALFORMED = {
    "binary": (b"\xff\xfe\x00\x01binary", "is not UTF-8"),
    "seeds_str": ('[sweep]\nseeds = "abc"\n' + GOOD_CLAIM, "[sweep] seeds"),
    "seeds_list": ("[sweep]\nseeds = [1, 2]\n" + GOOD_CLAIM, "[sweep] seeds"),
    "sweep_scalar": ("sweep = 5\n" + GOOD_CLAIM, "'sweep' must be a [sweep] table"),
    "claims_str": ('claims = "x"\n', "'claims' must be [[claims]] tables"),
    "claims_int": ("claims = [1]\n", "claims[0] must be a [[claims]] table"),
    "set_scalar": ("[sweep]\nset = 5\n" + GOOD_CLAIM, "[sweep] set must be a table"),
    "learners_str": ('[sweep]\nlearners = "default"\n' + GOOD_CLAIM,
                     "[sweep] learners must be a list of learner names"),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_a_malformed_claims_file_is_a_config_error_naming_the_file_and_the_field(name, tmp_path):
    content, field = MALFORMED[name]
    path = tmp_path / f"{name}.toml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    with pytest.raises(ConfigError) as caught:
        read_claims(path, ["bell", "late"])
    line = caught.value.one_line()
    assert str(path) in line and field in line and "\n" not in line, line


@pytest.mark.parametrize("threshold", ["nan", "inf", "-inf", "infinity"])
def test_a_non_finite_threshold_is_refused(threshold):
    with pytest.raises(ConfigError, match="must be a finite number") as caught:
        parse_claim({"id": "n", "metric": "count_ok", "test": f"count_ok >= {threshold}"},
                    ["bell"], "claims.toml")
    assert "claims.toml: claim n" in caught.value.one_line()


def test_verify_claims_that_is_missing_a_directory_or_not_utf8_says_so(env, tmp_path):
    """The user's --claims is named as the claims file; the plugin's own is not blamed."""
    out = tmp_path / "vf"
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00\x01binary")
    (tmp_path / "adir.toml").mkdir()
    for path, needle in ((tmp_path / "missing.toml", "does not exist"),
                         (tmp_path / "adir.toml", "is a directory"),
                         (binary, "is not UTF-8")):
        line = assert_refused(verify(env, out, "--claims", str(path), "--seeds", "1", *NOWHERE),
                              f"claims file {str(path)!r} {needle}")
        assert "ships no claims file" not in line
    nan = tmp_path / "nan.toml"
    nan.write_text(GOOD_CLAIM.replace("<= 5", ">= nan"), encoding="utf-8")
    assert_refused(verify(env, out, "--claims", str(nan), "--seeds", "2", *NOWHERE),
                   "must be a finite number")
    assert not out.exists()


# ---- the sweep directory (F4) ---------------------------------------------------------------


def test_a_folder_of_the_users_is_refused_as_sweep_and_verify_out_and_left_as_it_was(env, tmp_path):
    proj = tmp_path / "proj"
    (proj / "plots").mkdir(parents=True)
    files = {"results.csv": "mine\n", "summary.csv": "also mine\n", "thesis.tex": "\\begin{x}",
             "plots/x.png": "png"}
    for name, text in files.items():
        (proj / name).write_text(text)
    claims = tmp_path / "claims.toml"
    claims.write_text(GOOD_CLAIM, encoding="utf-8")
    for done in (sweep(env, proj, "--seeds", "0", "--workers", "1", *NOWHERE),
                 verify(env, proj, "--claims", str(claims), "--seeds", "1", *NOWHERE)):
        assert_refused(done, f"{str(proj)!r} holds files", "is not a musician sweep directory")
    assert {str(p.relative_to(proj)) for p in proj.rglob("*")} == {*files, "plots"}
    assert all((proj / name).read_text() == text for name, text in files.items())


def test_an_empty_missing_or_earlier_sweep_directory_is_accepted(tmp_path):
    from musician.sweep import check_sweep_dir

    check_sweep_dir(tmp_path / "new")
    check_sweep_dir(tmp_path)  # empty
    browsed = tmp_path / "browsed"  # empty but for what a file manager left there
    browsed.mkdir()
    for name in (".DS_Store", "Thumbs.db"):
        (browsed / name).write_bytes(b"\0")
    check_sweep_dir(browsed)
    (browsed / "notes.txt").write_text("the user's")
    with pytest.raises(MusicianError, match=r"holds files \(notes\.txt\) and is not a musician sweep"):
        check_sweep_dir(browsed)
    for marker in ("sweep.json", "claims.json", "cells"):
        folder = tmp_path / f"with_{marker}"
        folder.mkdir()
        (folder / "results.csv").write_text("the sweep's own\n")
        if marker == "cells":
            (folder / marker).mkdir()
        else:
            (folder / marker).write_text("{}")
        check_sweep_dir(folder)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "cells").write_text("a file")
    with pytest.raises(MusicianError, match="is a file, not the sweep's cells directory"):
        check_sweep_dir(foreign)


# ---- --workers (F8) -------------------------------------------------------------------------


def test_absurd_workers_are_refused_before_ray(env, tmp_path):
    from musician.sweep import check_workers, embedded_workers_limit

    limit = embedded_workers_limit()
    assert limit >= 64
    for workers in (10 ** 23, limit + 1):
        assert_refused(sweep(env, tmp_path / "w", "--seeds", "0", f"--workers={workers}"),
                       "--workers must be an integer in [1, ", "embedded Ray")
    assert_refused(sweep(env, tmp_path / "w", "--seeds", "0", "--workers=1000000000000001",
                         *NOWHERE), "--workers must be an integer in [1, 100000000000000]")
    assert not (tmp_path / "w").exists()
    check_workers(limit, None)
    check_workers(10 ** 6, "127.0.0.1:1")  # an existing cluster may be big
    check_workers(10 ** 14, "auto")


# ---- --seeds (F16) --------------------------------------------------------------------------


def test_seeds_are_ascii_digits_below_2_63_and_at_most_ten_thousand(env, tmp_path):
    out = tmp_path / "w"
    cases = (("٣", "digits 0-9"), ("0,٣", "digits 0-9"),
             ("9223372036854775808", "in [0, 2^63), got 9223372036854775808"),
             ("9" * 5000, "(5000 digits)"),
             ("0-20000", "names 20001 seeds; a sweep takes at most 10000"),
             ("0-99999999999", "names 100000000000 seeds"))
    for seeds, needle in cases:
        done = sweep(env, out, "--seeds", seeds, *NOWHERE)
        assert_refused(done, needle)
        assert done.seconds < 10, (seeds, done.seconds)  # counted, never listed
    claims = tmp_path / "claims.toml"
    claims.write_text(GOOD_CLAIM, encoding="utf-8")
    for seeds, needle in (("٣", "digits 0-9"), ("99999999999", "names 99999999999 seeds"),
                          ("0-99999999999", "names 100000000000 seeds")):
        assert_refused(verify(env, out, "--claims", str(claims), "--seeds", seeds, *NOWHERE),
                       needle)
    assert not out.exists()


def test_seed_parsing_counts_before_it_lists():
    from musician.sweep import parse_seeds
    from musician.verify import verify_seeds

    start = time.monotonic()  # (small enough to list: a huge range is the CLI test's, limited)
    for text in ("0-20000", "0-9999,5000-10000", "1-10000,0"):
        with pytest.raises(ConfigError, match="a sweep takes at most 10000"):
            parse_seeds(text)
    with pytest.raises(ConfigError, match="a sweep takes at most 10000"):
        verify_seeds("10001", 5)
    assert time.monotonic() - start < 1.0
    assert parse_seeds("0-9999,5000-9999") == list(range(10000))  # overlaps counted once
    assert parse_seeds("9223372036854775807") == [2 ** 63 - 1]
    with pytest.raises(ConfigError, match="digits 0-9"):
        verify_seeds("٣", 5)


# ---- targets (F22, F23) ---------------------------------------------------------------------


def test_a_corrupt_or_directory_target_is_one_line_before_ray(env, tmp_path):
    text = tmp_path / "text.wav"
    text.write_text("not audio at all")
    folder = tmp_path / "adir.wav"
    folder.mkdir()
    out = tmp_path / "w"
    assert_refused(sweep(env, out, "--seeds", "0", "--target", str(text), *NOWHERE),
                   "AudioInputError", str(text), "cannot be read")
    line = assert_refused(sweep(env, out, "--seeds", "0", "--target", str(folder), *NOWHERE),
                          f"target {str(folder)!r} is a directory")
    assert "does not exist" not in line
    assert_refused(sweep(env, out, "--seeds", "0", "--target", str(tmp_path / "gone.wav"),
                         *NOWHERE), "does not exist")
    assert not out.exists()


# ---- equal configs (F33) --------------------------------------------------------------------


def test_two_spellings_of_one_value_are_refused(env, tmp_path):
    assert_refused(sweep(env, tmp_path / "w", "--seeds", "0", "--set", "trials=2,02", *NOWHERE),
                   "trials='2'", "trials='02'", "the same config")
    assert not (tmp_path / "w").exists()


def test_validate_compares_resolved_configs_per_learner(registry):
    from musician.sweep import SweepSpec, validate

    validate(SweepSpec("bells", ["bell", "late"], [0, 1], {"trials": ["2", "3"]}), registry)
    spec = SweepSpec("bells", ["bell"], [0], {"trials": ["3", "03"], "strike_speed_m_s": ["1.0"]})
    with pytest.raises(ConfigError, match=r"trials='3', strike_speed_m_s='1.0' and trials='03', "
                                          r"strike_speed_m_s='1.0' give learner 'bell'"):
        validate(spec, registry)
