"""The strike repertoire: one learnt strike per loudness level, melodies from a score or heard."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musician.errors import PluginError, TargetError
from musician.interfaces import RunContext
from musician.melody import match_notes
from musician.progress import SILENT
from musician.types import Audio, NoteEvent, Score, Target

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.percepts import StrikePercepts, detect_strikes
from musician_xylophone_psyonic.repertoire import (CoreEars, Level, ScriptedRepertoire,
                                                   nearest_level, target_peak)

SMALL = dict(scripted_lead_steps=(1,), scripted_hold_steps=(1, 2), scripted_trials=1,
             strike_threshold_sd_deg=0.0, repertoire_peaks=(0.3, 0.6), twinkle=False)
"""Two levels, a small open-loop grid, the strike threshold at its mean (firm and soft strikes
sound in every trial, so that the test can compare them)."""


@pytest.fixture(scope="module")
def repertoire(tmp_path_factory):
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.robot import PsyonicArm

    config = XylophoneConfig(**SMALL)
    xylophone, arm = Xylophone(config), PsyonicArm(config)
    world = World(MujocoBackend(), xylophone, arm, seed=0, timestep_s=config.timestep_s)
    learner = ScriptedRepertoire(config, xylophone, arm, StrikePercepts(config))
    workdir = tmp_path_factory.mktemp("repertoire")
    learner.explore(world, Target(None, ()), RunContext(0, np.random.default_rng(0), SILENT, workdir))
    learner.fit(None, RunContext(0, np.random.default_rng(1), SILENT, workdir))
    yield learner, world, workdir
    world.close()


def test_level_choice_and_target_loudness():
    levels = [Level(0.3, 0.13, 0.3), Level(0.6, 0.13, 0.6)]
    assert nearest_level(0.2, levels) == 0 and nearest_level(0.5, levels) == 1
    assert nearest_level(0.42, levels) == 0  # nearer in ratio (dB) to 0.3 than to 0.6
    # a score note: velocity / 127; a heard note: the recording's peak at its onset
    assert target_peak(NoteEvent(0.0, 84, velocity=63.5), None) == pytest.approx(0.5)
    y = np.zeros(44100)
    y[22050:22100] = 0.4 * np.hanning(50)
    assert target_peak(NoteEvent(0.5, 84, velocity=10.0), Audio(y, 44100)) == pytest.approx(0.4, rel=0.01)
    assert target_peak(NoteEvent(0.2, 84), Audio(y, 44100)) == 0.0


def test_a_score_is_played_with_the_nearest_level_and_scored_per_note(repertoire):
    learner, world, _ = repertoire
    # each level's strike sounds near its level
    assert [lv.peak for lv in learner.levels] == [0.3, 0.6]
    assert [lv.played_peak for lv in learner.levels] == pytest.approx([0.3, 0.6], rel=0.35)
    score = (NoteEvent(0.5, 84, velocity=0.3 * 127), NoteEvent(2.5, 91, velocity=0.6 * 127),
             NoteEvent(4.5, 88, velocity=0.3 * 127), NoteEvent(6.5, 84, velocity=0.6 * 127))
    plan = learner.plan(Target(None, score))
    assert [a[:2] for _, a in plan] == [[84, 0], [91, 1], [88, 0], [84, 1]]
    take = learner.perform(world, plan, RunContext(0, np.random.default_rng(2), SILENT, Path(".")))
    notes = learner.report()["melody_notes"]
    assert [n["note"] for n in notes] == [84, 91, 88, 84]
    assert all(n["strikes"] == 1 and n["pitch"] == n["note"] and not n["clipped"] for n in notes)
    # loud notes louder than soft ones; each within the melody's loudness error of its target
    soft, loud = [notes[0]["peak"], notes[2]["peak"]], [notes[1]["peak"], notes[3]["peak"]]
    assert min(loud) > max(soft)
    assert learner.report()["melody_loudness_error"] < 0.35
    # the strikes sound at the score's onsets (the hand's own ears on the summed melody)
    heard = detect_strikes(np.asarray(take.audio.samples, np.float64), take.audio.sample_rate,
                           learner.config)
    assert len(heard) == 4
    assert np.allclose(heard.times_s, [0.5, 2.5, 4.5, 6.5], atol=0.08)
    # a melody heard by the core's transcriber (here: the robot's own performance) is replayed
    # with the levels it was played with
    # (the core's ears may hear an extra note in the robot's sound: at most one here)
    percepts = tuple(CoreEars(learner.config).extract(take.audio))
    pairs = match_notes(Score(score), Score(percepts))
    assert [i for i, _ in pairs] == [0, 1, 2, 3] and len(percepts) <= 5, percepts
    replay = learner.plan(Target(take.audio, percepts))
    assert [replay[j][1][1] for _, j in pairs] == [0, 1, 0, 1]


def test_repertoire_saves_loads_and_refuses(repertoire, tmp_path):
    learner, _, _ = repertoire
    learner.save(tmp_path)
    fresh = ScriptedRepertoire(learner.config, learner.instrument, learner.actuator, None)
    fresh.load(tmp_path)
    assert fresh.levels == learner.levels
    score = (NoteEvent(0.5, 84, velocity=40.0), NoteEvent(2.5, 96, velocity=120.0))
    assert fresh.plan(Target(None, score)) == learner.plan(Target(None, score))
    with pytest.raises(TargetError):
        fresh.plan(Target(None, (NoteEvent(0.5, 60),)))  # not a bar
    with pytest.raises(PluginError):
        ScriptedRepertoire(learner.config, learner.instrument, learner.actuator, None).load(tmp_path / "none")
