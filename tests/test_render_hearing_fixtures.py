"""scripts/render_hearing_fixtures.py's --dev-seeds refuses what would spoil the held-out split:
the fixtures' seeds (they render the test melodies again), the fixtures' folder, and seeds that
are not non-negative integers; each with one error line and exit code 2, before any render."""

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
])
def test_dev_seeds_refuses_what_would_render_the_test_split_again(tmp_path, args, says):
    if "--out" not in args:
        args = [*args, "--out", str(tmp_path / "dev")]
    done = subprocess.run([sys.executable, str(SCRIPT), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert says in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not (tmp_path / "dev").exists()  # refused before anything was written
