"""Tests that hold the piano hand to what its README claims (issue 14, item 6): the shipped
melodies' audio keeps to their scores, comparing nothing with nothing is not a perfect score, and
the learner's outputs do not depend on the simulation's ground truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musician.audio_io import read_audio, read_score
from musician.interfaces import RunContext
from musician.progress import SILENT
from musician.truth import TruthLog
from musician.types import GroundTruth, NoteEvent, Target
from musician.world import World

from musician_backends.mujoco_backend import MujocoBackend
from musician_piano_hand.actuator import HandActuator
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.evaluator import compare
from musician_piano_hand.instrument import PianoKeyboard
from musician_piano_hand.learner import PlayByEar
from musician_piano_hand.percepts import HandListener

DATA = Path(__file__).resolve().parents[1] / "plugins/piano_hand/musician_piano_hand/data"
ONSET_N_FFT = 512
"""Window of the onset envelope used to locate the audio's onsets (11.6 ms at 44.1 kHz)."""


def _audio_onset_errors_ms(name: str) -> np.ndarray:
    """Audio onset minus score onset (ms) of each note of a shipped melody: the peak of
    librosa's onset strength (512-sample window, 64-sample hop) within 30 ms of the score's
    onset, less the envelope's own lag of half a window (5.8 ms)."""
    import librosa

    audio, score = read_audio(DATA / f"{name}.flac"), read_score(DATA / f"{name}.mid")
    env = librosa.onset.onset_strength(y=audio.samples, sr=audio.sample_rate, n_fft=ONSET_N_FFT,
                                       hop_length=64, fmax=8000, n_mels=40)
    times = librosa.times_like(env, sr=audio.sample_rate, hop_length=64)
    lag_s = ONSET_N_FFT / 2 / audio.sample_rate
    errors = []
    for note in score:
        near = np.abs(times - note.onset_s) < 0.03
        errors.append(1000 * (times[near][np.argmax(env[near])] - lag_s - note.onset_s))
    return np.asarray(errors)


@pytest.mark.parametrize("name", ["m1", "m2", "m3"])
def test_shipped_melodies_sound_where_their_scores_say(name):
    errors = _audio_onset_errors_ms(name)
    # measured: m1 within 3.0 ms, m2 within 1.9 ms; m3 12 of 14 (a pp note under a ringing
    # f and another soft note are located up to 11.3 ms off by the envelope)
    assert np.mean(np.abs(errors) <= 10.0) >= 0.85, errors
    assert np.all(np.abs(errors) <= 15.0), errors
    assert abs(np.median(errors)) <= 3.0, errors


def test_shipped_melody_check_sees_a_shifted_render(monkeypatch):
    """The check above fails for audio 15 ms late (it is not satisfied by any audio)."""
    original = read_audio

    def late(path, *args, **kwargs):
        audio = original(path, *args, **kwargs)
        pad = np.zeros(int(0.015 * audio.sample_rate), np.float32)
        return type(audio)(np.concatenate([pad, audio.samples]), audio.sample_rate)

    monkeypatch.setattr(f"{__name__}.read_audio", late)
    assert abs(np.median(_audio_onset_errors_ms("m2"))) > 10.0


def test_comparing_nothing_with_nothing_is_not_perfect():
    empty = compare([], [])
    assert empty["note"] == 0.0 and empty["intensity"] == 0.0
    assert np.isnan(empty["diff_ms"])
    assert compare([NoteEvent(1.0, 48, 60.0)], [])["note"] == 0.0


def _learn_and_plan(config: PianoHandConfig, tmp_path: Path, poison: bool, monkeypatch) -> tuple:
    """Babble, learn and plan M3 once; with ``poison`` every ground truth the simulation records
    is replaced by lies (strikes on other keys, other times and speeds)."""
    if poison:
        rng = np.random.default_rng(99)

        def lying_record(self, truth, world_seed=None):
            fake = tuple(type(e)(float(rng.uniform(0, 5)), int(rng.choice([48, 50, 52, 53])),
                                 float(rng.uniform(0, 2)), None, {}) for e in truth.excitations)
            self._takes.append(GroundTruth(fake, 1e6, truth.duration_s, {"strikes": []}))

        monkeypatch.setattr(TruthLog, "record", lying_record)
        monkeypatch.setattr(PianoKeyboard, "truth", lambda self: {"strikes": [[0.0, 60, 9.9]]})
    keyboard, hand = PianoKeyboard(config), HandActuator(config)
    world = World(MujocoBackend(), keyboard, hand, seed=4, timestep_s=config.timestep_s,
                  truth=TruthLog())
    learner = PlayByEar(config, keyboard, hand, HandListener(config))
    streams = np.random.SeedSequence(4).spawn(2)
    try:
        experience = learner.explore(world, Target(None, ()), RunContext(
            4, np.random.default_rng(streams[0]), SILENT, tmp_path / ("p" if poison else "c")))
        learner.fit(experience, RunContext(4, np.random.default_rng(streams[1]), SILENT, tmp_path))
        heard = tuple(learner.extractor().extract(read_audio(DATA / "m3.flac")))
        plan = learner.plan(Target(None, heard))
    finally:
        world.close()
        monkeypatch.undo()
    return plan[0][1].values, learner.report(), [(n.onset_s, n.pitch, n.intensity) for n in heard]


def test_poisoned_ground_truth_changes_nothing_the_learner_returns(tmp_path, monkeypatch):
    config = PianoHandConfig(babbling_s=16.0, cv_folds=2, augment_copies=1)
    clean = _learn_and_plan(config, tmp_path, False, monkeypatch)
    poisoned = _learn_and_plan(config, tmp_path, True, monkeypatch)
    np.testing.assert_array_equal(clean[0], poisoned[0])  # the activation sequence A(t)
    assert clean[1] == poisoned[1]  # cross-validation, latencies, pitches
    assert clean[2] == poisoned[2]  # what it heard in the target
