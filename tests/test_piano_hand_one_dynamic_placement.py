"""piano_hand: a heard recording played at one dynamic (the flat rule, ``learner.one_dynamic``) is
placed by the classical calibration estimate of its notes' levels, not by the regression's
(config ``placement_one_dynamic_calibrated``, ``learner.TimbreLevel.calibrated``). The babbling's
least-squares brightness-to-level map shrinks its predictions towards the babbling's mean level;
in a recording that spans the dynamics that cancels about its median note, but an all-loud
melody was placed, and so heard, 2-3 dB too soft (issue 14, session 18, second round)."""

from __future__ import annotations

import dataclasses

import numpy as np

from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.learner import (SPREAD_BRIGHTNESS_BAND, BabblingData, PerceptModels,
                                         TimbreLevel, fit_timbre_level, one_dynamic,
                                         recording_spread)


def _noisy_brightness(level: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Attack shares (dB) that follow the level in the 3.2-6.4 kHz band, with scatter (a
    blow's brightness is a noisy measurement of how loud it is)."""
    bright = np.full((len(level), 6), -20.0)
    bright[:, SPREAD_BRIGHTNESS_BAND] = (level - 80.0) / 2.0 + rng.normal(0.0, 2.0, len(level))
    return bright


def _as_percepts(level: np.ndarray) -> np.ndarray:
    new_db = np.full((len(level), 1, 3), -200.0)
    new_db[:, 0, 1] = level
    return new_db


def _babbling(n: int = 400, seed: int = 0) -> BabblingData:
    """Babbled blows at levels 30-60 dB, their brightness a noisy measurement of the level."""
    rng = np.random.default_rng(seed)
    level = rng.uniform(30.0, 60.0, n)
    new_db = _as_percepts(level)
    zeros = np.zeros(n)
    return BabblingData(new_db, new_db, zeros, zeros.astype(int), zeros.astype(int), zeros, 0.0,
                        n, brightness=_noisy_brightness(level, rng))


def _all_loud(level_db: float = 58.0, gain_db: float = 10.0, n: int = 40, seed: int = 1):
    """A melody played at one loud dynamic (every note ``level_db`` on the babbling's scale),
    recorded ``gain_db`` louder."""
    rng = np.random.default_rng(seed)
    level = np.full(n, level_db) + rng.normal(0.0, 0.3, n)
    return _as_percepts(level + gain_db), _noisy_brightness(level, rng)


def test_the_babbling_records_its_mean_level_and_the_maps_shrinkage():
    data = _babbling()
    timbre = fit_timbre_level(data, False)
    level = data.new_db[:, 0, 1]
    assert np.isclose(timbre.babbled_mean_db, level.mean())
    predicted = data.brightness @ np.asarray(timbre.weights) + timbre.intercept
    r2 = 1.0 - np.var(level - predicted) / np.var(level)
    assert 0.5 < timbre.calibration_slope < 0.99  # shrunk: the prediction varies less than the level
    assert abs(timbre.calibration_slope - r2) < 0.02
    assert TimbreLevel(**timbre.to_json()) == timbre
    old = timbre.to_json()
    del old["babbled_mean_db"], old["calibration_slope"]  # a model saved before this change
    assert TimbreLevel(**old).calibrated(np.array([58.0])).tolist() == [58.0]


def test_an_all_loud_recording_is_heard_at_its_level_when_placed_as_one_dynamic():
    """Placed by the regression the loud melody is heard too soft (its predictions are pulled
    towards the babbling's mean); placed by the calibration estimate within 1 dB of its level."""
    timbre = fit_timbre_level(_babbling(), False)
    new_db, bright = _all_loud()
    peak = new_db[:, 0, 1]
    regression = np.median(peak - timbre.reference_for(new_db, bright))
    calibrated = np.median(peak - timbre.reference_for(new_db, bright, one_dynamic=True))
    assert regression < 58.0 - 1.0
    assert abs(calibrated - 58.0) < 1.0


def test_calibration_leaves_a_level_at_the_babblings_mean_and_bad_slopes_alone():
    timbre = TimbreLevel([0.0] * 6, 45.0, 0.0, False, None, 45.0, 0.8)
    assert np.allclose(timbre.calibrated(np.array([45.0, 53.0, 37.0])), [45.0, 55.0, 35.0])
    for bad in (0.0, -0.5, 1.5, None):
        other = dataclasses.replace(timbre, calibration_slope=bad)
        assert other.calibrated(np.array([53.0])).tolist() == [53.0]


def test_one_dynamic_is_the_flat_rule_of_the_spread():
    rng = np.random.default_rng(3)
    level = rng.uniform(40.0, 60.0, 30)
    flat = _noisy_brightness(level, rng)
    flat[:, SPREAD_BRIGHTNESS_BAND] = -36.0 + rng.normal(0.0, 0.5, 30)
    varied = _noisy_brightness(level, rng)
    assert one_dynamic(level, flat, 2.5) and recording_spread(level, flat, 1.15, 1.0, 1.0, 2.5) == 1.0
    assert not one_dynamic(level, varied, 2.5)
    assert not one_dynamic(level, flat, 0.0)  # the rule off
    assert not one_dynamic(level[:5], flat[:5], 2.5)  # too few notes to tell


def test_the_config_switch_and_the_hearing_place_as_before_when_off():
    timbre = fit_timbre_level(_babbling(), False)
    new_db, bright = _all_loud()
    on = PerceptModels(PianoHandConfig(), None, None, [48.0], [0.0], (1, 3), 3, timbre)
    assert on.heard_reference_db(new_db, bright, None, True) == \
        timbre.reference_for(new_db, bright, None, True, one_dynamic=True)
    assert on.heard_reference_db(new_db, bright) == timbre.reference_for(new_db, bright, None, True)
    assert PianoHandConfig().placement_one_dynamic_calibrated
    assert not PianoHandConfig(placement_one_dynamic_calibrated=False).placement_one_dynamic_calibrated
