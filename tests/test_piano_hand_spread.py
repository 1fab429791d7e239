"""piano_hand: the heard-velocity spread (config ``heard_velocity_spread``) narrows the heard
dynamics in dB about the mp/mf edge, and only there: the pivot stays, 1 is the identity, and a
note heard just into forte through a law 1.15x too wide is heard back in mezzo-forte."""

from __future__ import annotations

import numpy as np

from musician_piano_hand.learner import SPREAD_PIVOT_VELOCITY, narrowed_spread
from musician_piano_hand.evaluator import velocity_level


def test_the_spread_divides_the_velocity_in_db_about_the_pivot():
    v = np.array([20.0, 40.0, 60.0, 74.0, 90.0, 110.0])
    out = narrowed_spread(v, 1.15)
    assert np.allclose(20 * np.log10(out / SPREAD_PIVOT_VELOCITY),
                       20 * np.log10(v / SPREAD_PIVOT_VELOCITY) / 1.15)
    assert out[3] == SPREAD_PIVOT_VELOCITY
    # soft notes are heard louder, loud ones softer: the dynamics come closer to the pivot
    assert np.all(out[:3] > v[:3]) and np.all(out[4:] < v[4:])


def test_a_spread_of_one_changes_nothing():
    v = np.array([1.0, 33.0, 74.0, 127.0])
    assert np.array_equal(narrowed_spread(v, 1.0), v)


def test_a_mezzo_forte_heard_through_a_too_wide_law_is_heard_mezzo_forte_again():
    """A note at velocity 97 (mf, under the f edge at 100) heard through a law whose dB spread is
    1.15x the target's lands at about 101 (f); the spread brings it back into mf. Without it the
    level is wrong."""
    mf = 97.0
    too_wide = SPREAD_PIVOT_VELOCITY * (mf / SPREAD_PIVOT_VELOCITY) ** 1.15
    assert velocity_level(too_wide) != velocity_level(mf)
    assert velocity_level(float(narrowed_spread(np.array([too_wide]), 1.15)[0])) == velocity_level(mf)
