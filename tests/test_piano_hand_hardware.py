"""The piano hand's realistic hardware (issue 14, item 1): every finger, tendon and key differs,
every press differs, all of it drawn from the run's seed; ``hardware = "ideal"`` keeps the exact
behaviour of the drawings."""

from __future__ import annotations

import numpy as np
import pytest

from musician.errors import ConfigError
from musician.truth import TruthLog
from musician.world import World

from musician_backends.mujoco_backend import MujocoBackend
from musician_piano_hand.actuator import HandActuator, Press
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.instrument import PianoKeyboard

REPEATS = 8


def _strikes(config: PianoHandConfig, seed: int, finger: int, profile: int) -> np.ndarray:
    """(delay from command to strike s, key speed m/s) of REPEATS identical presses."""
    keyboard, hand, truth = PianoKeyboard(config), HandActuator(config), TruthLog()
    world = World(MujocoBackend(), keyboard, hand, seed=seed, timestep_s=config.timestep_s,
                  truth=truth)
    try:
        plan = [(0.5 * i, Press(finger, profile, 0.875)) for i in range(REPEATS)]
        world.perform(plan)
        strikes = truth.last.extra["strikes"]
        assert len(strikes) == REPEATS
        return np.array([(t - 0.5 * i, v) for i, (t, _, v) in enumerate(strikes)])
    finally:
        world.close()


def test_ideal_hardware_repeats_every_press_exactly():
    s = _strikes(PianoHandConfig(hardware="ideal"), 0, 1, 1)
    # (the first press, from rest, differs by 0.3 % in speed; the others are exact)
    assert np.ptp(s[:, 0]) < 1e-9 and np.ptp(s[1:, 1]) < 1e-9 and np.ptp(s[:, 1]) < 0.005 * s[0, 1]


def test_realistic_presses_vary_from_trial_to_trial_within_the_documented_magnitudes():
    config = PianoHandConfig()
    assert config.hardware == "realistic"  # the default
    s = _strikes(config, 0, 1, 1)
    timing_ms, speed = 1000 * s[:, 0], s[:, 1]
    # control jitter 2 ms sd and 4 % activation noise: visible, but a few ms / percent, not more
    assert 0.5 <= np.std(timing_ms) <= 8.0, timing_ms
    assert 0.01 <= np.std(speed) / np.mean(speed) <= 0.25, speed
    ideal = _strikes(PianoHandConfig(hardware="ideal"), 0, 1, 1)
    assert np.mean(timing_ms) > 1000 * ideal[0, 0] + 2.0  # latency (4 ms) + slack + friction


def test_each_robot_is_drawn_from_the_seed_and_its_fingers_differ():
    config = PianoHandConfig()
    same = [_strikes(config, 5, f, 3) for f in range(4)]
    again = _strikes(config, 5, 0, 3)
    np.testing.assert_array_equal(same[0], again)  # same seed, same robot, same presses
    other = _strikes(config, 6, 0, 3)
    assert not np.allclose(other, same[0])  # another seed: another robot
    hand = HandActuator(config)
    World(MujocoBackend(), PianoKeyboard(config), hand, seed=5, timestep_s=config.timestep_s).close()
    tau = hand.hardware.motor_time_constant_s
    assert np.ptp(tau) > 0.1 * np.mean(tau) and np.ptp(hand.hardware.motor_force_n) > 0.5
    # the fingers' loud presses differ (speed or timing) by more than their trial-to-trial scatter
    speeds = [np.mean(s[:, 1]) for s in same]
    delays = [np.mean(s[:, 0]) for s in same]
    assert (np.ptp(speeds) > max(np.std(s[:, 1]) for s in same)
            or np.ptp(delays) > max(np.std(s[:, 0]) for s in same)), (speeds, delays)


def test_keys_differ_in_preload_and_friction():
    config = PianoHandConfig()
    keyboard = PianoKeyboard(config)
    World(MujocoBackend(), keyboard, HandActuator(config), seed=0,
          timestep_s=config.timestep_s).close()
    keys = keyboard.hardware
    assert len(set(np.round(keys.preload_rad, 6))) == 4 and len(set(np.round(keys.friction_nm, 6))) == 4
    assert np.all(keys.friction_nm > 0)
    assert PianoKeyboard(PianoHandConfig(hardware="ideal")).hardware is None


def test_unknown_hardware_is_a_config_error():
    with pytest.raises(ConfigError, match="hardware must be 'realistic' or 'ideal'"):
        PianoHandConfig(hardware="perfect")
