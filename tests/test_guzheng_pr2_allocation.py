"""guzheng_pr2's AVPE over the whole instrument (V-C): how its plucks are shared among the strings.

The smallest string's explored loudness range (``dynamic_range_db_min``) is set by the string that
drew the fewest AVPE plucks; before session 11 the long bass strings drew about half the treble's
(verify s11 seeds 0 and 1: b3 drew 19 and 23 of 520, d6 54 and 58, and b3 was the smallest range).
"""

from __future__ import annotations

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
    """With ``AVPE_FROM_MIDDLE`` (off by default, session 11), over the default 520 AVPE plucks of
    the 13 upper strings no string draws less than 0.7 of the mean share (40)."""
    import musician_guzheng_pr2.learner as module

    monkeypatch.setattr(module, "AVPE_FROM_MIDDLE", True)
    counts = _draws(learner, seed)
    assert sum(counts.values()) == 520
    assert min(counts.values()) >= 0.7 * 520 / len(counts), counts


def test_by_default_the_bass_strings_draw_fewer_than_the_treble(learner):
    """The default (distances from the last string's head) leaves the three lowest strings fewer
    than 0.7 of the mean share: what sets the smallest string's loudness range."""
    counts = _draws(learner, 0)
    assert max(counts[i] for i in learner.explored[:3]) < 0.7 * 520 / len(counts), counts
