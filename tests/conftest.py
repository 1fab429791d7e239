"""Shared fixtures: install throw-away plugins as real distributions (dist-info + entry points)."""

from __future__ import annotations

import contextlib
import importlib.metadata as md
import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures"


def one_error_line(result, kind: str, *needles: str) -> str:
    """Exit 2 and one ``error: KIND`` line on stderr holding every needle; the line."""
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 2, (result.exit_code, result.stderr[-2000:], result.exception)
    assert len(lines) == 1 and lines[0].startswith(f"error: {kind}"), result.stderr[-2000:]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def write_distribution(root: Path, dist: str, plugins: dict[str, str], modules: dict[str, str]) -> Path:
    """Write modules and a ``<dist>-0.1.dist-info`` declaring ``musician`` entry points into root."""
    root.mkdir(parents=True, exist_ok=True)
    for module, source in modules.items():
        (root / f"{module}.py").write_text(source)
    write_toy_score(root / "toy_bell_score.mid")
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    lines = ["[musician]"] + [f"{name} = {module}" for name, module in plugins.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    return root


def write_toy_score(path: Path) -> Path:
    """The toy bell's default target: three A4 notes at 0.5, 1.5 and 2.5 s."""
    from musician.audio_io import write_score
    from musician.types import NoteEvent, Score

    return write_score(path, Score(tuple(NoteEvent(0.5 + i, 69, 90.0, 0.4) for i in range(3))))


def toy_source(broken: bool = False) -> str:
    """Source of the toy bell plugin, optionally the broken variant."""
    text = (FIXTURES / "toy_bell.py").read_text()
    return text.replace("BROKEN = False", "BROKEN = True") if broken else text


def toy_variant(old: str, new: str) -> str:
    """The toy bell's source with ``old`` (which must occur once) replaced by ``new``, registering
    no backend of its own: the good toy installed beside it provides ``toy_slide``."""
    source = toy_source()
    assert source.count(old) == 1, f"{old!r} must occur once in the toy"
    return source.replace(old, new).replace('registrar.backend("toy_slide", SlideBackend)', "pass")


@contextlib.contextmanager
def toy_registry(root: Path, dist: str, modules: dict[str, str]):
    """A :class:`~musician.registry.PluginRegistry` of ``modules`` (module ``toy_NAME`` is plugin
    ``NAME``) installed as distribution ``dist`` in ``root``; the modules are forgotten after."""
    from musician.registry import PluginRegistry

    root = write_distribution(root, dist, {m.removeprefix("toy_"): m for m in modules}, modules)
    sys.path.insert(0, str(root))
    try:
        yield PluginRegistry([ep for d in md.distributions(path=[str(root)])
                              for ep in d.entry_points if ep.group == "musician"])
    finally:
        sys.path.remove(str(root))
        for module in modules:
            sys.modules.pop(module, None)


@pytest.fixture
def fake_plugins(tmp_path, monkeypatch):
    """Install distributions in a temp dir; returns a function giving their entry points."""
    roots: list[Path] = []

    def install(dist: str, plugins: dict[str, str], modules: dict[str, str]):
        root = write_distribution(tmp_path / f"site_{len(roots)}", dist, plugins, modules)
        roots.append(root)
        monkeypatch.syspath_prepend(str(root))
        for module in modules:
            sys.modules.pop(module, None)
        return [ep for d in md.distributions(path=[str(r) for r in roots])
                for ep in d.entry_points if ep.group == "musician"]

    return install


def one_string_guzheng_world():
    """A PyBullet guzheng world with only F#4 explored, the arm told the robot's kinesthetic belief
    of the strings (seed 0), and the truth logged: ``(config, world, truth)``. Close the world."""
    from musician.truth import TruthLog
    from musician.world import World
    from musician_backends.pybullet_backend import PybulletBackend
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.instrument import GuzhengInstrument
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.percepts import GuzhengPercepts
    from musician_guzheng_pr2.robot import KukaPlectrum

    config = GuzhengConfig(strings=("fis4",), focus_strings=("fis4",))
    instrument, actuator = GuzhengInstrument(config), KukaPlectrum(config)
    learner = GuzhengLearner(config, instrument, actuator, GuzhengPercepts(config))
    for i, (head, bridge) in learner.kinesthetic_prior(0).items():
        actuator.set_string(i, head, bridge)
    truth = TruthLog()
    world = World(PybulletBackend(), instrument, actuator, seed=0, timestep_s=config.timestep_s,
                  truth=truth)
    return config, world, truth


@dataclass(frozen=True)
class SmallGuzhengRun:
    """The figures of one finished small guzheng run, kept from before any test resumes it."""

    out: Path
    """Its run directory (a test may resume it in place: read the fresh run's figures below)."""
    experience: Path
    """A copy of its ``experience/`` as the fresh run wrote it."""
    config: dict
    """Its resolved config (``config.json``)."""
    metrics: dict
    """Its ``metrics.json``."""
    report: dict
    """Its learner's ``report()``."""


def run_small_guzheng_e4_g4(out_dir: Path, **config):
    """tests/test_guzheng_pr2.py's small run (``SMALL``, seed 0, ``config`` on top) with the E4-G4
    piano fixture as its target, into ``out_dir`` (a fresh run, or a resume of one there):
    ``musician.runner.run``'s (run directory, result); the caller closes ``result.components``."""
    from musician.registry import PluginRegistry
    from musician.runner import run
    from test_guzheng_pr2 import SMALL

    return run(PluginRegistry(), "guzheng_pr2", [{**SMALL, **config}], seed=0, out_dir=out_dir,
               target_path=FIXTURES / "cross_instrument" / "piano_e4_g4.flac")


@pytest.fixture(scope="session")
def small_guzheng_e4_g4_run(tmp_path_factory) -> SmallGuzhengRun:
    """tests/test_guzheng_pr2.py's small run (``SMALL``, seed 0, the defaults otherwise, so
    ``melody_rehearsals = 3``) with the E4-G4 piano fixture as its target, made once for the
    tests that start from that very run (test_guzheng_pr2_resume_truth.py and
    test_guzheng_pr2_rehearsal.py made it three times)."""
    pytest.importorskip("pybullet")
    root = tmp_path_factory.mktemp("small_guzheng")
    out, result = run_small_guzheng_e4_g4(root / "run")
    try:
        report = result.learner.report()
    finally:
        result.components.close()
    shutil.copytree(out / "experience", root / "experience_as_written")
    return SmallGuzhengRun(out, root / "experience_as_written",
                           json.loads((out / "config.json").read_text()),
                           json.loads((out / "metrics.json").read_text()), report)
