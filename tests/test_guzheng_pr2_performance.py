"""guzheng_pr2's melody playing (performance.py): the surest pluck, one loudness scale, and the
sound latency learnt from the robot's own plucks. Pure arithmetic: no physics."""

from __future__ import annotations

import numpy as np
import pytest

from musician_guzheng_pr2.performance import (SoundLatency, common_range, explored_range,
                                              heard_level_db, level_on_string,
                                              surest_pluck, touch_start_s)


def test_the_surest_of_two_plucks_at_the_level_is_chosen():
    actions = np.array([[0.3, 0.01, 0.0, 0.9], [0.6, 0.02, 0.0, 0.5], [0.5, 0.0, 0.0, 1.0]])
    feasible = [(1, actions, np.array([40.0, 40.5, 30.0]), np.array([8.0, 1.0, 1.0]))]
    direction, action = surest_pluck(feasible, 40.0)
    assert direction == 1 and np.allclose(action, actions[1])  # not the 40.0 dB guess of std 8
    assert surest_pluck([(1, actions[:0], np.zeros(0), np.zeros(0))], 40.0) is None
    other = [(-1, actions[2:], np.array([39.9]), np.array([0.5]))]
    assert surest_pluck(feasible + other, 40.0)[0] == -1


def test_a_pluck_the_validity_model_doubts_loses_to_a_sure_one_near_the_level():
    actions = np.array([[0.3, 0.01, 0.0, 0.9], [0.6, 0.02, 0.0, 0.5]])
    mean, std = np.array([40.0, 42.0]), np.array([1.0, 1.0])
    doubted = [(1, actions, mean, std, np.array([0.80, 0.999]))]
    assert np.allclose(surest_pluck(doubted, 40.0)[1], actions[1])  # 2 dB off, but it sounds
    sure = [(1, actions, mean, std, np.array([0.99, 0.999]))]
    assert np.allclose(surest_pluck(sure, 40.0)[1], actions[0])  # both sound: the level wins
    far = [(1, actions, np.array([40.0, 55.0]), std, np.array([0.80, 0.999]))]
    assert np.allclose(surest_pluck(far, 40.0)[1], actions[0])  # not at any price in loudness


def test_the_melody_scale_is_unweighted_so_a_low_string_is_not_played_louder():
    import musician_guzheng_pr2.performance as performance

    d4, d6 = performance.string_weight_db(62), performance.string_weight_db(86)
    assert d6 - d4 > 6.0  # the plugin's dBA adds about 7 dB more at D6's fundamental
    ranges, weights = {0: (40.0, 60.0), 1: (40.0, 60.0)}, {0: d4, 1: d6}
    scale = performance.unweighted_scale(ranges, weights)
    low = performance.note_level_dba(0.5, scale, ranges[0], d4)
    high = performance.note_level_dba(0.5, scale, ranges[1], d6)
    assert high - low > 6.0  # the same unweighted level: more dBA on D6 than on D4
    assert 40.0 <= low <= 60.0 and 40.0 <= high <= 60.0  # within what each string has
    assert performance.note_level_dba(1.0, scale, ranges[1], d6) == pytest.approx(60.0)  # clipped


def test_the_melody_plays_on_one_loudness_scale_for_its_strings():
    scale = common_range([(30.0, 50.0), (36.0, 56.0), (40.0, 52.0)])
    assert scale == (30.0, 56.0)  # the whole span the melody's strings have
    assert common_range([]) is None
    assert level_on_string(0.5, scale, (30.0, 50.0)) == 43.0  # the same level on every string
    assert level_on_string(0.5, scale, (40.0, 60.0)) == 43.0
    assert level_on_string(0.0, scale, (40.0, 60.0)) == 40.0  # clipped to what the string has
    assert level_on_string(1.0, scale, (30.0, 50.0)) == 50.0
    assert touch_start_s(1.0, 1.5, 0.2) == 1.5 - 0.02 - 0.2  # as late as it fits
    assert touch_start_s(1.4, 1.5, 0.2) is None  # the arm is still plucking
    values = np.linspace(0.0, 100.0, 101)
    low, high = explored_range([(1, np.zeros((101, 4)), values, np.ones(101))])
    assert low == 5.0 and high == 95.0
    assert explored_range([]) is None


def test_a_soft_note_on_a_string_still_ringing_louder_is_raised_until_it_is_heard():
    from musician_guzheng_pr2 import performance as gp

    rise, decay = gp.REPLUCK_RISE_DB, gp.RING_DECAY_DB_PER_S
    assert heard_level_db(40.0, None, 1.0, 60.0) == 40.0  # the string's first note: as planned
    # plucked at 56 dB 1 s before, it still rings at 56 - decay: the re-pluck must rise above it
    raised = heard_level_db(40.0, (0.0, 56.0), 1.0, 70.0)
    assert raised == pytest.approx(56.0 - decay + rise) and raised > 56.0 - decay
    assert heard_level_db(40.0, (0.0, 56.0), 10.0, 70.0) == 40.0  # long faded: as planned
    assert heard_level_db(65.0, (0.0, 56.0), 1.0, 70.0) == 65.0  # louder anyway
    assert heard_level_db(40.0, (0.0, 56.0), 1.0, 55.0) == 55.0  # no louder than the string plays
    assert gp.ringing_floor_db(50.0, 2.0) == pytest.approx(50.0 - 2.0 * decay + rise)


def test_the_melody_plays_its_softest_notes_no_softer_than_surely_sounded():
    from musician_guzheng_pr2 import performance as gp

    raise_db = gp.SOFT_END_RAISE_DB
    assert raise_db > 0.0
    assert gp.soft_end_raised((30.0, 56.0)) == (30.0 + raise_db, 56.0)  # the loud end kept
    assert gp.soft_end_raised((50.0, 52.0)) == (51.0, 52.0)  # a narrow scale keeps a span
    assert gp.soft_end_raised((50.0, 50.5)) == (50.0, 50.5)  # never lowered
    assert gp.soft_end_raised(None) is None  # no string of the melody has a range
    scale = gp.soft_end_raised((30.0, 56.0))
    assert gp.level_on_string(0.0, scale, (30.0, 56.0)) == 30.0 + raise_db  # the softest note
    # the ranks of the melody's notes are kept: the place-to-level map still rises
    levels = [gp.level_on_string(p, scale, (30.0, 56.0)) for p in (0.0, 0.25, 0.5, 1.0)]
    assert levels == sorted(levels) and len(set(levels)) == 4


def test_the_sound_latency_is_learnt_from_the_plucks():
    rng = np.random.default_rng(0)
    records = []
    for _ in range(200):
        r = {"phase": "avpe", "valid": 1, "delta_y": rng.uniform(-0.008, 0.04),
             "delta_z": rng.uniform(-0.008, 0.001), "rho": rng.uniform(0.2, 1.4),
             "direction": int(rng.choice([-1, 1])), "duration": rng.uniform(0.4, 0.75)}
        onset = 0.05 + 0.5 * r["duration"] + 2.0 * r["delta_y"] + rng.normal(0.0, 0.005)
        records.append({**r, "onsets": [[onset, 66]]})
    latency = SoundLatency.fit(records, lambda r: r["duration"], fallback_s=0.28)
    probe = {"delta_y": 0.02, "delta_z": -0.002, "rho": 0.9, "direction": 1}
    assert abs(latency.predict_s(0.6, probe) - (0.05 + 0.3 + 0.04)) < 0.01
    few = SoundLatency.fit(records[:10], lambda r: r["duration"], fallback_s=0.28)
    assert few.predict_s(0.6, probe) == 0.28  # too few plucks: the fixed latency
    invalid = [{**r, "valid": -1} for r in records]  # as validation.validate marks them
    assert SoundLatency.fit(invalid, lambda r: r["duration"], 0.28).coef is None
