"""scripts/render_hearing_fixtures.py's --dev-seeds and --test-seed refuse what would spoil the
held-out split: the fixtures' seeds (they render test melodies again: the development seeds 13-15,
the retired split's and the current test split's), the fixtures' folder, and seeds that are not
non-negative integers; each with one error line and exit code 2, before any render. --test-seed
retires the test split it replaces: entries kept as ``retired``, files removed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "render_hearing_fixtures.py"
FIXTURES = Path(__file__).resolve().parent / "fixtures" / "hearing"


@pytest.mark.parametrize("args, says", [
    (["--dev-seeds", "13,101"], "the fixtures' seeds"),
    (["--seed", "50", "--dev-seeds", "14"], "the fixtures' seeds"),
    (["--dev-seeds=-5"], "non-negative"),
    (["--dev-seeds", ","], "non-negative"),
    (["--dev-seeds", "1x"], "integers separated by commas"),
    (["--dev-seeds", "101", "--out", str(FIXTURES)], "a folder other than the fixtures'"),
    (["--dev-seeds", "101,301"], "the fixtures' seeds"),  # the test split's seed
    (["--test-seed", "13"], "a seed the fixtures already use"),
    (["--test-seed", "301"], "a seed the fixtures already use"),
    (["--test-seed", "15"], "a seed the fixtures already use"),
    (["--test-seed=-1"], "non-negative"),
    (["--test-seed", "999", "--dev-seeds", "101"], "exclusive"),
    (["--test-seed", "999"], "needs a folder with the development fixtures' index.json"),
])
def test_seeds_that_would_render_a_test_split_again_are_refused(tmp_path, args, says):
    if "--out" not in args:
        args = [*args, "--out", str(tmp_path / "dev")]
    done = subprocess.run([sys.executable, str(SCRIPT), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert says in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not (tmp_path / "dev").exists()  # refused before anything was written


def test_a_fresh_test_split_retires_the_old_one(tmp_path, monkeypatch):
    import importlib.util
    import json

    spec = importlib.util.spec_from_file_location("render_hearing_fixtures", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    monkeypatch.setattr(script, "render", lambda mid, flac, end_s: (flac.write_bytes(b"x"), 0.5)[1])
    index = {"piano_60bpm": {"split": "dev", "seed": 13, "instrument": "piano"},
             "piano_110bpm": {"split": "test", "seed": 13, "instrument": "piano"}}
    for stem in index:
        for suffix in (".mid", ".flac"):
            (tmp_path / f"{stem}{suffix}").write_bytes(b"x")
    (tmp_path / "index.json").write_text(json.dumps(index))
    script.render_test_split(tmp_path, 999)
    after = json.loads((tmp_path / "index.json").read_text())
    assert after["piano_60bpm"] == index["piano_60bpm"] and (tmp_path / "piano_60bpm.flac").exists()
    assert after["piano_110bpm"]["split"] == "retired" and not (tmp_path / "piano_110bpm.flac").exists()
    fresh = {k: v for k, v in after.items() if v["split"] == "test"}
    assert len(fresh) == 2 * len(script.INSTRUMENTS) and {v["seed"] for v in fresh.values()} == {999}
    assert {v["tempo_bpm"] for v in fresh.values()} == {110, 160}
    assert all((tmp_path / f"{k}.mid").exists() and (tmp_path / f"{k}.flac").exists() for k in fresh)
