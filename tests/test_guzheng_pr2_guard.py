"""guzheng_pr2's force guard: once the sensed finger force passes the guard, the arm backs off
along its path instead of holding the plectrum pressed against the string."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import one_string_guzheng_world


@pytest.fixture(scope="module")
def guarded_world():
    config, world, truth = one_string_guzheng_world()
    yield config, world, truth
    world.close()


def _deep(guarded_world, guard_n, direction):
    from musician_guzheng_pr2.robot import PluckCommand

    config, world, truth = guarded_world
    cmd = PluckCommand(12, direction, 0.5, 0.04, -0.004, 0.6, guard_n).array()
    world.reset(seed=7)
    take = world.perform([(0.0, cmd)], duration_s=world.actuator.command_duration_s(cmd) + 0.2)
    force = np.asarray(take.sensors["pressure"], float) - 1.0
    return force, truth.last.max_contact_force_n


def test_a_tripped_guard_backs_off_and_stays_within_the_safe_force(guarded_world):
    """A deep pluck that overloads the string without a guard stays within the safe string force
    with it; after the trip the sensed force falls back below a third of the guard (the plectrum
    is lifted off, not held pressed: holding it ended at 7.4 N)."""
    config, direction = guarded_world[0], 1
    limit = config.max_string_force_n
    guard = config.force_guard_share * limit
    _, free_peak = _deep(guarded_world, 0.0, direction)
    assert free_peak > limit, free_peak
    force, peak = _deep(guarded_world, guard, direction)
    assert peak <= limit, (peak, limit)
    trip = int(np.argmax(force > guard))
    assert force[trip] > guard
    assert force[-1] < guard / 3.0, force[trip:]
    assert force.max() < guard + 0.15 * limit, force.max()


def test_the_guard_trips_on_the_rising_force_so_an_outward_deep_pluck_stays_safe(guarded_world):
    """The guard trips on the force extrapolated one control period ahead (the servo answers a
    period late). Outwards, the same deep pluck overloaded the string with a guard on the force
    now (14.9 N true contact force while the finger sensed 7.4 N); tripping on the rise, the arm
    backs off before that contact builds up."""
    config = guarded_world[0]
    limit = config.max_string_force_n
    guard = config.force_guard_share * limit
    _, free_peak = _deep(guarded_world, 0.0, -1)
    assert free_peak > limit, free_peak  # unguarded, this pluck does overload the string
    force, peak = _deep(guarded_world, guard, -1)
    assert peak <= limit, (peak, limit)
    assert force.max() < guard + 0.05 * limit, force.max()
