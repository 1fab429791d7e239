"""The generator's level choice (``levels.py``): each finger pulls as hard as its own babbling says
it must to sound the loudness G wants."""

from __future__ import annotations

import numpy as np

from musician_piano_hand.levels import LevelMap, fit_level_map


def _babbling(rng: np.random.Generator, n: int = 480):
    """Synthetic babbled presses: profile p sounds at -18 / -9 / -4 / 0 dB, finger 1 is 3 dB
    weaker and finger 3 2 dB stronger, 10 dB per unit of ln(level), 0.5 dB noise."""
    finger = rng.integers(0, 4, n)
    profile = rng.integers(0, 4, n)
    level = rng.uniform(0.75, 1.0, n)
    base = np.array([-18.0, -9.0, -4.0, 0.0])[profile]
    offset = np.array([0.0, -3.0, 0.0, 2.0])[finger]
    heard = base + offset + 10.0 * np.log(level) + rng.normal(0, 0.5, n)
    latency = 0.03 + 0.01 * (3 - profile) + 0.002 * finger
    return heard, finger, profile, level, latency


def test_a_weak_finger_pulls_harder_for_the_same_loudness():
    heard, finger, profile, level, latency = _babbling(np.random.default_rng(0))
    lm = fit_level_map(heard, finger, profile, level, latency, 4, 4, 0.75, 1.0)
    assert abs(lm.slope - 10.0) < 1.0
    for wanted in (-19.0, -10.0, -6.0, -2.0):
        commands = {f: lm.command(f, wanted) for f in range(4)}
        for f, (p, lv) in commands.items():
            error = abs(lm.predicted_db(f, p, lv) - wanted)
            reachable = any(lm.predicted_db(f, q, 0.75) <= wanted <= lm.predicted_db(f, q, 1.0)
                            for q in range(4))
            if reachable:  # met within half a dB
                assert error < 0.5, (f, wanted, p, lv)
            else:  # else the nearest press it knows
                assert error <= min(min(abs(lm.predicted_db(f, q, x) - wanted) for x in (0.75, 1.0))
                                    for q in range(4)) + 1e-9
        # the weak finger (1) needs a stronger command than the average (0), the strong one (3) less
        strength = {f: (p, lv) for f, (p, lv) in commands.items()}
        assert strength[1] > strength[0] > strength[3], strength
    assert lm.latency_s[2][0] > lm.latency_s[2][3]  # its own latency per finger and profile
    assert LevelMap(**lm.to_json()) == lm  # saved with the model as plain JSON


def test_a_press_never_heard_while_babbling_is_not_asked_for_again():
    heard, finger, profile, level, latency = _babbling(np.random.default_rng(1))
    missed = np.array([[2, 0, 0.9]])  # finger 2's softest profile at 0.9 made no sound
    lm = fit_level_map(heard, finger, profile, level, latency, 4, 4, 0.75, 1.0, missed)
    p, lv = lm.command(2, -20.0)  # softer than anything it babbled
    assert p == 0 and lv >= 0.93
    everything_missed = np.array([[0, q, 1.0] for q in range(4)])
    lm = fit_level_map(heard, finger, profile, level, latency, 4, 4, 0.75, 1.0, everything_missed)
    assert lm.command(0, -20.0) == (3, 1.0)  # nothing else is known to sound: its loudest press
