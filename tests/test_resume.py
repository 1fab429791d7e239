"""A run killed with SIGKILL resumes from its experience/ and ends with the same metrics.json as
an uninterrupted run (piano_hand: babbling takes; xylophone_psyonic: PPO checkpoints). The
guzheng's resume test is in test_guzheng_pr2.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from musician.audio_io import read_audio

PIANO_SMALL = {"babbling_s": 16.0, "cv_folds": 2, "augment_copies": 2, "babbling_take_s": 2.0}
"""32 babbling actions in 8 takes of 2 s."""
XYLO_SMALL = {"train_steps": 600, "n_steps": 100, "batch_size": 50, "n_epochs": 2,
              "eval_episodes": 2, "twinkle_notes": 2, "checkpoint_every_steps": 200,
              "checkpoint_episodes": 2}
"""Six PPO rollouts of 100 steps (a resumable checkpoint after each), three trial checkpoints."""


def command(plugin: str, config: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "musician.cli", "run", "--plugin", plugin, "--config",
            str(config), "--out", str(out), "--quiet", *extra]


def piano_m3(config: Path, out: Path) -> list[str]:
    """The small piano run with M3 (10 s) as its target instead of the default 43-s test set:
    what is resumed is the babbling, which the target does not change (the resumed run still
    performs and is scored; about a quarter of the performing and scoring)."""
    from musician_piano_hand.plugin import DATA

    return command("piano_hand", config, out, "--target", str(DATA / "m3.flac"),
                   "--score", str(DATA / "m3.mid"))


def kill_when(cmd: list[str], ready, timeout_s: float = 120.0) -> None:
    """Start ``cmd`` and SIGKILL its process group as soon as ``ready()`` is true."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + timeout_s
    while time.time() < deadline and proc.poll() is None and not ready():
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def finish(cmd: list[str]) -> subprocess.CompletedProcess:
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return done


def test_piano_killed_while_babbling_resumes_to_the_same_metrics(tmp_path):
    config = tmp_path / "small.json"
    config.write_text(json.dumps(PIANO_SMALL))
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    finish(piano_m3(config, whole))
    takes = killed / "experience" / "babbling"
    kill_when(piano_m3(config, killed), lambda: (takes / "take_0002.npz").is_file())
    kept = sorted(p.name for p in takes.glob("take_*.npz"))
    assert 3 <= len(kept) < 8, kept  # killed in the middle of babbling
    assert not (killed / "metrics.json").exists()
    finish(piano_m3(config, killed))
    assert json.loads((killed / "metrics.json").read_text()) == \
        json.loads((whole / "metrics.json").read_text())
    for name in ("babbling.wav", "performance.wav"):  # the audio too, sample for sample
        assert np.array_equal(read_audio(killed / "audio" / name).samples,
                              read_audio(whole / "audio" / name).samples)
    assert f"{len(kept)} of 8 takes read back" in (killed / "run.log").read_text()


def test_xylophone_killed_while_training_resumes_to_the_same_metrics(tmp_path):
    config = tmp_path / "small.json"
    config.write_text(json.dumps(XYLO_SMALL))
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    finish(command("xylophone_psyonic", config, whole))
    checkpoint = killed / "experience" / "ppo_checkpoint.pt"
    versions: set[int] = set()

    def two_checkpoints() -> bool:  # killed after the second update, in the middle of an episode
        if checkpoint.is_file():
            versions.add(checkpoint.stat().st_mtime_ns)
        return len(versions) >= 2

    kill_when(command("xylophone_psyonic", config, killed), two_checkpoints)
    assert checkpoint.is_file() and not (killed / "metrics.json").exists()
    finish(command("xylophone_psyonic", config, killed))
    log = (killed / "run.log").read_text()
    resumed = [int(line.split(" at ")[-1].split()[0]) for line in log.splitlines()
               if "PPO training resumed" in line]
    assert len(resumed) == 1 and 0 < resumed[0] < XYLO_SMALL["train_steps"], log[-2000:]
    assert resumed[0] % 45 != 0  # the unfinished episode was rebuilt, not started afresh
    assert json.loads((killed / "metrics.json").read_text()) == \
        json.loads((whole / "metrics.json").read_text())
    for name in ("performance.wav", "learned_strike.wav"):
        assert np.array_equal(read_audio(killed / "audio" / name).samples,
                              read_audio(whole / "audio" / name).samples)


def test_a_babbling_take_of_another_config_or_seed_is_recorded_again(tmp_path, caplog):
    from musician_piano_hand.actuator import Press
    from musician_piano_hand.config import PianoHandConfig
    from musician_piano_hand.takes import TakeArchive, take_digest

    commands = [(0.0, Press(0, 1, 0.8)), (0.5, Press(2, 3, 0.9))]
    config = PianoHandConfig(babbling_s=16.0)
    digest = take_digest(config, 0, commands)
    archive = TakeArchive(tmp_path / "babbling")
    samples = np.linspace(-0.5, 0.5, 1000, dtype=np.float32)
    archive.save(0, digest, samples, 44100)
    assert np.array_equal(archive.load(0, digest, 44100), samples)
    for other in (take_digest(config, 1, commands),
                  take_digest(PianoHandConfig(babbling_s=16.0, key_stiffness_nm_per_rad=2.0), 0,
                              commands)):
        assert other != digest and archive.load(0, other, 44100) is None
    assert "recorded with other commands, config or seed" in caplog.text
    assert archive.load(1, digest, 44100) is None  # not recorded yet


def test_a_ppo_checkpoint_of_another_seed_is_ignored_and_a_finished_one_is_not_retrained(
        tmp_path, caplog):
    import logging

    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.types import Audio, Target
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import DATA_DIR, read_reference
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.learner import PPOLearner
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm

    config = XylophoneConfig(train_steps=100, n_steps=50, batch_size=25, n_epochs=1,
                             checkpoint_every_steps=0)
    target = Target(Audio(read_reference(DATA_DIR / "amp06_013.wav", 44100).astype(np.float32)), ())

    def train(seed: int, workdir: Path) -> PPOLearner:
        xylophone, arm = Xylophone(config), PsyonicArm(config)
        world = World(MujocoBackend(), xylophone, arm, seed=seed, timestep_s=config.timestep_s)
        learner = PPOLearner(config, xylophone, arm, StrikePercepts(config))
        learner.explore(world, target, RunContext(seed, np.random.default_rng(seed), SILENT, workdir))
        world.close()
        return learner

    first = train(0, tmp_path / "a")
    with caplog.at_level(logging.INFO):
        other_seed = train(1, tmp_path / "a")
    assert "belongs to another config, seed or target; training starts afresh" in caplog.text
    fresh = train(1, tmp_path / "b")
    assert other_seed.report()["learning_curve"] == fresh.report()["learning_curve"]
    caplog.clear()
    with caplog.at_level(logging.INFO):
        again = train(1, tmp_path / "b")  # finished: read back, not trained again
    assert "resumed from" in caplog.text and "at 100 environment steps" in caplog.text
    assert again.report()["learning_curve"] == fresh.report()["learning_curve"]
    weights = [v for v in again.policy.state_dict().values()]
    assert all(np.array_equal(a.numpy(), b.numpy())
               for a, b in zip(weights, fresh.policy.state_dict().values()))
    assert first.report()["learning_curve"] != fresh.report()["learning_curve"]
