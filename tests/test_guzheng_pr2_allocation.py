"""guzheng_pr2's AVPE over the whole instrument (V-C): how its plucks are shared among the strings.

The smallest string's explored loudness range (``dynamic_range_db_min``) is set by the string that
drew the fewest AVPE plucks; before session 11 the long bass strings drew about half the treble's
(verify s11 seeds 0 and 1: b3 drew 19 and 23 of 520, d6 54 and 58, and b3 was the smallest range).
These tests draw 520 strings, the fixed AVPE budget of every verify up to session 15; since session
17 the default AVPE stage fills the paper's 1300 V-C plucks (870-994 AVPE plucks on verify s15's
seeds), so a run draws more.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest


def _draws(learner, seed: int, plucks: int = 520) -> dict[int, int]:
    """AVPE's string draws alone (no plucks played), as the learner's loop makes them."""
    counts = {i: 0 for i in learner.explored}
    last = None
    for k in range(plucks):
        s = learner.avpe_string(counts, last, np.random.default_rng([seed, 5, k]))
        counts[s] += 1
        last = s
    return counts


@pytest.fixture(scope="module")
def learner():
    """The default run's learner (the 13 upper strings) with the measured geometry frozen."""
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.robot import KukaPlectrum
    from musician_guzheng_pr2.strings import measured_strings

    config = GuzhengConfig()
    out = GuzhengLearner(config, None, KukaPlectrum(config), None)
    strings = measured_strings()
    out.frozen = {i: (strings[i].head_m.copy(), strings[i].bridge_m.copy()) for i in out.explored}
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_from_the_middle_the_long_bass_strings_draw_their_share(learner, seed, monkeypatch):
    """With ``avpe_distance_from = "middle"`` (session 11; the default is ``head``), over the
    520 AVPE plucks of the 13 upper strings (the budget before session 17) no string draws less
    than 0.7 of the mean share (40)."""
    monkeypatch.setattr(learner, "config", dataclasses.replace(learner.config,
                                                                avpe_distance_from="middle"))
    counts = _draws(learner, seed)
    assert sum(counts.values()) == 520
    assert min(counts.values()) >= 0.7 * 520 / len(counts), counts


def test_by_default_the_draws_are_those_every_verify_ran_with(learner):
    """The default (distances from the last string's head) draws, on seed 0, what session 10's
    inline loop drew (the same rng calls; session 11's review compared 520 draws on seeds 0-2),
    the bass strings a3, b3, d4 drawing about half the treble's."""
    assert learner.config.avpe_distance_from == "head"
    counts = _draws(learner, 0)
    assert [counts[i] for i in learner.explored] == [21, 23, 24, 32, 36, 38, 36, 45, 43, 49, 50,
                                                     60, 63]
