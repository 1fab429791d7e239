"""``musician new-plugin``: the package it writes passes check, run and its own pytest untouched."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import write_distribution


def musician(env, *args, cwd=None):
    return subprocess.run([sys.executable, "-m", "musician.cli", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def installed(tmp_path, name, root):
    """An env in which the new package is importable and its entry point declared (as pip
    would), without installing anything into the shared environment."""
    site = write_distribution(tmp_path / f"site_{name}", f"musician-{name}", {name: f"musician_{name}.plugin"}, {})
    path = os.pathsep.join([str(root), str(site), os.environ.get("PYTHONPATH", "")])
    return dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg")


@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_new_plugin_is_conforming_untouched(tmp_path, backend):
    name = f"toy_{backend}_bar"
    result = musician(dict(os.environ), "new-plugin", name, "--backend", backend, "--dir", str(tmp_path))
    assert result.returncode == 0, result.stderr
    root = tmp_path / name
    assert (root / "pyproject.toml").read_text().count(f'{name} = "musician_{name}.plugin"') == 1
    assert f"musician[{backend}]" in (root / "pyproject.toml").read_text()
    env = installed(tmp_path, name, root)
    check = musician(env, "check", "--plugin", name)
    assert check.returncode == 0, check.stdout + check.stderr
    keys = musician(env, "run", "--plugin", name, "--keys")
    assert keys.returncode == 0 and "bar_mass_kg" in keys.stdout
    assert "any finite number" not in keys.stdout  # every numeric key has its range
    negative = musician(env, "run", "--plugin", name, "--set", "bar_mass_kg=-5", "--out", str(tmp_path / "neg"))
    assert negative.returncode == 2 and negative.stderr.startswith(
        "error: ConfigError: config key 'bar_mass_kg' must be in (0, 1], got -5"), negative.stderr
    assert f"--plugin {name} --keys" in negative.stderr and not (tmp_path / "neg").exists()
    run = musician(env, "run", "--plugin", name, "--quiet", "--out", str(tmp_path / "run"))
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["onset_f1"] == 1.0 and metrics["within_safety_limit"] is True
    if backend == "mujoco":  # its own tests (the conformance ones repeat the check above)
        tests = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                                f"tests/test_{name}_plugin.py"], cwd=root, env=env, capture_output=True,
                               text=True, timeout=300)
        assert tests.returncode == 0, tests.stdout[-2000:]


def test_new_plugin_refuses_bad_names_and_existing_folders(tmp_path):
    env = dict(os.environ)
    assert musician(env, "new-plugin", "bar", "--dir", str(tmp_path)).returncode == 0
    again = musician(env, "new-plugin", "bar", "--dir", str(tmp_path))
    assert again.returncode == 2 and "already exists" in again.stderr and "Traceback" not in again.stderr
    bad = musician(env, "new-plugin", "Glass-Harp", "--dir", str(tmp_path))
    assert bad.returncode == 2 and "not a lower-case Python identifier" in bad.stderr
    trailing = musician(env, "new-plugin", "bell_", "--dir", str(tmp_path))  # musician-bell-: no pip
    assert trailing.returncode == 2 and "ends with an underscore" in trailing.stderr
    assert not (tmp_path / "bell_").exists()
    # each plugin's tests are named after it: two scaffolds' tests run in one pytest session
    assert sorted(p.name for p in (tmp_path / "bar" / "tests").iterdir()) == [
        "test_bar_conformance.py", "test_bar_plugin.py"]
