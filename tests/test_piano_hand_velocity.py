"""The hand's key sensors and what it learns from them (issue 14, fifth pass): the velocities it
reads for its own strikes agree with the keyboard's, and the velocity-to-loudness law learnt
from babbling inverts (the law on a learnt robot: tests/test_piano_hand.py)."""

from __future__ import annotations

import numpy as np
import pytest

from musician.truth import TruthLog
from musician.world import World
from musician_backends.mujoco_backend import MujocoBackend
from musician_piano_hand.actuator import HandActuator, Press
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.instrument import PianoKeyboard
from musician_piano_hand.key_sensor import sensed_strikes
from musician_piano_hand.learner import LoudnessLaw


def test_the_hand_reads_its_own_strike_velocities_as_the_keyboard_measures_them():
    config = PianoHandConfig()  # realistic hardware
    truth = TruthLog()
    keys = PianoKeyboard(config)
    world = World(MujocoBackend(), keys, HandActuator(config), seed=2,
                  timestep_s=config.timestep_s, truth=truth)
    try:
        plan = [(0.5 * i, Press(i % 4, (i // 4) % 4, 0.75 + 0.25 * ((i * 7) % 16) / 15))
                for i in range(16)]
        take = world.perform(plan, duration_s=8.5)
        sensed = sensed_strikes(take.sensors, take.sensor_rate_hz, config)
        keyboard = np.array([(t, keys.midi_velocity(speed))
                             for t, _, speed in truth.last.extra["strikes"]])
    finally:
        world.close()
    assert len(sensed) == len(keyboard) >= 14  # every strike, soft ones too
    assert np.abs(sensed[:, 0] - keyboard[:, 0]).max() < 0.005  # within a control period
    error = sensed[:, 2] - keyboard[:, 1]
    # measured (seed 0, 240 babbled strikes): mean -0.6, sd 2.7 velocity steps, worst 10
    assert abs(error.mean()) < 2.0 and np.abs(error).max() < 12.0, error
    assert np.ptp(keyboard[:, 1]) > 40  # soft and loud strikes were compared
    # the key index is the key that went down: finger i over key i on the paper's hand
    assert sensed[:, 1].tolist() == [p.finger for _, p in plan][:len(sensed)]


def test_the_loudness_law_turns_a_heard_level_back_into_its_velocity():
    law = LoudnessLaw(intercept_db=-56.0, slope=1.35)  # a keyboard's law as babbling fits it
    velocities = np.array([20.0, 47.0, 60.0, 90.0, 120.0])
    heard = law.intercept_db + law.slope * 20 * np.log10(velocities)
    assert np.allclose(law.velocity(heard), velocities)
    assert law.velocity(np.array([-200.0, 50.0])).tolist() == [1.0, 127.0]  # clipped to MIDI
    assert LoudnessLaw(**law.to_json()) == law


def test_a_per_key_loudness_law_learns_each_keys_own_loudness():
    from types import SimpleNamespace

    from musician_piano_hand.learner import fit_loudness_law

    rng = np.random.default_rng(0)
    keys = np.repeat(np.arange(4), 30)
    velocity = rng.uniform(20, 127, len(keys))
    offsets = np.array([-2.0, -1.8, 0.2, 0.0])  # C3 and D3 quieter, as Iowa's voiced samples are
    heard = -58.0 + 1.4 * 20 * np.log10(velocity) + offsets[keys] + rng.normal(0, 0.3, len(keys))
    frames = np.full((len(keys), 1, 3), -200.0)
    frames[:, 0, 0] = heard  # one band: a percept's peak level is this value
    data = SimpleNamespace(velocity=velocity, new_db=frames, reference_db=0.0, note_class=keys)
    law = fit_loudness_law(data, per_key=True)
    assert abs(law.slope - 1.4) < 0.05
    assert np.allclose(law.key_offsets_db, offsets - offsets.mean(), atol=0.15)
    one = fit_loudness_law(data)
    assert one.key_offsets_db is None
    # the same heard level is a louder strike on a quieter key, and per key the law inverts
    assert law.velocity(-5.0, 0) > law.velocity(-5.0, 3)
    errors = [np.abs(20 * np.log10(f.velocity(heard, keys if f is law else None) / velocity))
              for f in (law, one)]
    assert errors[0].mean() < 0.5 * errors[1].mean()
    assert LoudnessLaw(**law.to_json()) == law
    # a key struck too rarely gets the shared intercept, not a guess from one strike
    rare = SimpleNamespace(velocity=velocity[:92], new_db=frames[:92], reference_db=0.0,
                           note_class=keys[:92])
    assert fit_loudness_law(rare, per_key=True).key_offsets_db[3] == pytest.approx(0.0, abs=1e-9)


def test_the_sampled_voice_voices_every_key_to_one_level():
    from musician_piano_hand.sampled_voice import VOICING_S, load_samples

    n = int(VOICING_S * 44100)
    pitches = (48, 50, 52, 53)

    def spread_db(samples):
        rms = [20 * np.log10(np.sqrt(np.mean(samples[p][:n].astype(float) ** 2))) for p in pitches]
        return max(rms) - min(rms)

    assert spread_db(load_samples(pitches, even=True)) < 0.01
    assert spread_db(load_samples(pitches, even=False)) > 2.0  # each key also over its own peak
    assert max(np.abs(s).max() for s in load_samples(pitches, even=True).values()) < 1.5
