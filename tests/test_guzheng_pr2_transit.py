"""guzheng_pr2: nothing of one take leaks into the next, and the melody's transits are safe."""

from __future__ import annotations

import numpy as np
import pytest

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.instrument import GuzhengInstrument
from musician_guzheng_pr2.robot import KukaPlectrum, PluckCommand
from musician_guzheng_pr2.strings import measured_strings

STRING_JOINTS = tuple(f"string_{s.key}_slide" for s in measured_strings())


@pytest.fixture(scope="module")
def world_and_truth():
    from musician.truth import TruthLog
    from musician.world import World
    from musician_backends.pybullet_backend import PybulletBackend

    config = GuzhengConfig()
    truth = TruthLog()
    world = World(PybulletBackend(), GuzhengInstrument(config), KukaPlectrum(config), seed=0,
                  timestep_s=config.timestep_s, truth=truth)
    yield world, truth
    world.close()


def test_a_take_cut_off_while_a_string_is_pressed_leaves_the_next_take_at_rest(world_and_truth):
    """A take that ends while the plectrum presses F#4 aside: after a reset the strings stay at
    rest in an empty take (the spring forces the instrument set after the last step of the first
    take once kicked the pressed string to 0.3 m/s at the start of the next one)."""
    world, truth = world_and_truth
    cmd = PluckCommand(12, 1, 0.5, 0.03, -0.004, 0.6).array()
    duration = world.actuator.command_duration_s(cmd)
    world.reset(seed=3)
    world.perform([(0.0, cmd)], duration_s=0.55 * duration)
    pressed = world.backend.joint_state(STRING_JOINTS)
    assert np.max(np.abs(pressed.positions)) > 0.003  # the take did end with a string deflected
    world.reset(seed=4)
    world.perform([], duration_s=0.1)
    after = world.backend.joint_state(STRING_JOINTS)
    assert np.max(np.abs(after.positions)) < 1e-6 and np.max(np.abs(after.velocities)) < 1e-5, (
        np.round(after.positions * 1000, 3))
    assert truth.last.max_contact_force_n == 0.0 and not truth.last.excitations


def _rms_db(x: np.ndarray) -> float:
    return float(20.0 * np.log10(np.sqrt(np.mean(np.asarray(x, float) ** 2)) + 1e-12))


def test_a_ringing_string_falls_silent_while_the_plectrum_replucks_it(world_and_truth):
    """Two plucks of F#4 in one take: while the plectrum rests on the ringing string before the
    second release, the first tone is damped (it used to ring on, under the second one)."""
    world, truth = world_and_truth
    cmd = PluckCommand(12, 1, 0.5, 0.008, -0.002, 0.9).array()
    duration = world.actuator.command_duration_s(cmd)
    world.reset(seed=5)
    take = world.perform([(0.0, cmd), (duration + 0.3, cmd)], duration_s=2 * duration + 0.6)
    plucks = sorted(e.time_s for e in truth.last.excitations if e.element == 66)
    assert len(plucks) == 2, truth.last.excitations
    sr = take.audio.sample_rate
    y = take.audio.samples
    ringing = _rms_db(y[int((plucks[0] + 0.1) * sr):int((plucks[0] + 0.2) * sr)])
    held = _rms_db(y[int((plucks[1] - 0.06) * sr):int((plucks[1] - 0.01) * sr)])
    assert held < ringing - 20.0, (ringing, held)
