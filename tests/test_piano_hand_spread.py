"""piano_hand: the heard-velocity spread (config ``heard_velocity_spread``) narrows the heard
dynamics in dB about the mp/mf edge, and only there: the pivot stays, 1 is the identity, and a
note heard just into forte through a law 1.15x too wide is heard back in mezzo-forte."""

from __future__ import annotations

import numpy as np

from musician_piano_hand.learner import (SPREAD_BRIGHTNESS_BAND, SPREAD_PIVOT_VELOCITY,
                                         LoudnessLaw, heard_velocities, narrowed_spread,
                                         recording_spread)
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


def _recording(law_db_per_brightness_db: float, rng: np.random.Generator, n: int = 48):
    """Peak levels (dB, arbitrary gain) and six attack shares of ``n`` notes whose 3.2-6.4 kHz
    share follows the blow and whose level rises ``law_db_per_brightness_db`` per dB of it."""
    band = rng.uniform(-30.0, -15.0, n)
    bright = rng.normal(-10.0, 1.0, (n, 6))
    bright[:, SPREAD_BRIGHTNESS_BAND] = band
    level = 40.0 + law_db_per_brightness_db * band + rng.normal(0.0, 0.3, n)
    return level, bright


def test_a_recording_whose_level_rises_faster_with_brightness_is_heard_with_a_wider_spread():
    """The same blows through a steeper loudness law (level rising three times as fast per dB of
    brightness) give a larger spread than through a gentle one, and both move from the
    configured constant only the configured part of the way."""
    rng = np.random.default_rng(0)
    gentle = recording_spread(*_recording(0.5, rng), 1.15, 0.5, 1.4)
    steep = recording_spread(*_recording(1.5, rng), 1.15, 0.5, 1.4)
    assert gentle < 1.15 < steep
    assert np.isclose(gentle, 1.15 + 0.5 * (1.4 * 0.5 - 1.15), atol=0.03)
    assert np.isclose(steep, 1.15 + 0.5 * (1.4 * 1.5 - 1.15), atol=0.03)


def test_the_spread_stays_the_constant_when_brightness_does_not_follow_the_level():
    """A band filled with noise: the recording tells nothing about its law, and the constant is
    kept (with or without the one-dynamic rule); weight 0 keeps it always."""
    rng = np.random.default_rng(1)
    level, bright = _recording(1.0, rng)
    noisy = bright.copy()
    noisy[:, SPREAD_BRIGHTNESS_BAND] = rng.normal(-20.0, 3.0, len(level))
    assert recording_spread(level, noisy, 1.15, 0.5, 1.4) == 1.15
    assert recording_spread(level, noisy, 1.15, 0.5, 1.4, 2.5) == 1.15
    assert recording_spread(level, bright, 1.15, 0.0, 1.4) == 1.15
    assert recording_spread(level, bright, 1.15, 0.0, 1.4, 2.5) == 1.15


def test_a_melody_played_at_one_dynamic_is_heard_without_narrowing():
    """All notes about equally bright (an all-loud melody, its brightness at the hammer's
    ceiling): with the one-dynamic rule (``flat_db``) it is heard with spread 1, so narrowing
    about the mp/mf pivot does not pull a forte melody into mezzo-forte; without the rule the
    constant is kept as before. A melody with dynamics keeps its own estimate either way."""
    rng = np.random.default_rng(2)
    level, bright = _recording(1.0, rng)
    flat = bright.copy()
    flat[:, SPREAD_BRIGHTNESS_BAND] = rng.normal(-20.0, 1.0, len(level))
    assert recording_spread(level, flat, 1.15, 0.5, 1.4) == 1.15
    assert recording_spread(level, flat, 1.15, 0.5, 1.4, 2.5) == 1.0
    assert recording_spread(level, bright, 1.15, 0.5, 1.4, 2.5) == \
        recording_spread(level, bright, 1.15, 0.5, 1.4)
    # what it changes: a note struck at 102 (forte), heard there, stays forte with spread 1
    v = np.array([102.0])
    assert velocity_level(float(narrowed_spread(v, 1.15)[0])) == 2
    assert velocity_level(float(narrowed_spread(v, 1.0)[0])) == 3


def test_comparing_each_keys_notes_recovers_a_steep_law_that_the_keys_own_timbres_hide():
    """Four keys, each with its own share of the 3.2-6.4 kHz band at one blow (up to 6 dB apart,
    as a piano's pitches are), played through a steep law: pooled, the keys' offsets blur the
    level-on-brightness slope towards zero and the spread comes out too narrow; compared within
    each key the law's slope is found."""
    rng = np.random.default_rng(3)
    n = 64
    keys = np.arange(n) % 4
    blow = rng.uniform(-12.0, 0.0, n)  # how hard each note was struck, as its share moves
    bright = rng.normal(-10.0, 1.0, (n, 6))
    bright[:, SPREAD_BRIGHTNESS_BAND] = -38.0 + blow + np.array([3.0, 1.0, -1.0, -3.0])[keys]
    level = 40.0 + 1.5 * blow + rng.normal(0.0, 0.3, n)
    pooled = recording_spread(level, bright, 1.15, 0.6, 1.25, 2.5)
    within = recording_spread(level, bright, 1.15, 0.6, 1.25, 2.5, keys)
    assert np.isclose(within, 1.15 + 0.6 * (1.25 * 1.5 - 1.15), atol=0.03)
    assert pooled < within - 0.2
    # a key heard fewer than three times is left out; too few notes left keeps the constant:
    # 13 notes (enough pooled) on keys heard 3, 3, 3, 2 and 2 times leave 9 within keys
    few = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 4, 4])
    blow13 = np.linspace(-12.0, 0.0, len(few))
    bright13 = np.full((len(few), 6), -10.0)
    bright13[:, SPREAD_BRIGHTNESS_BAND] = -38.0 + blow13
    level13 = 40.0 + 1.5 * blow13
    assert recording_spread(level13, bright13, 1.15, 0.6, 1.25, 2.5, few) == 1.15
    assert recording_spread(level13, bright13, 1.15, 0.6, 1.25, 2.5) != 1.15


def test_an_all_loud_melody_on_many_keys_is_heard_as_one_dynamic_within_keys():
    """17 keys, each with its own share of the band at one blow (spread over 16 dB, as on
    C3-C5), all struck about equally hard: pooled, the keys' shares look like dynamics (sd
    above the 2.5 dB rule) and the melody is narrowed; within keys (``flat_per_key``) it is one
    dynamic and is heard with spread 1. A melody with dynamics is not taken for one."""
    rng = np.random.default_rng(4)
    n = 68
    keys = np.arange(n) % 17
    bright = rng.normal(-10.0, 1.0, (n, 6))
    offsets = np.linspace(-8.0, 8.0, 17)
    bright[:, SPREAD_BRIGHTNESS_BAND] = -38.0 + offsets[keys] + rng.normal(0.0, 0.4, n)
    level = 60.0 + rng.normal(0.0, 0.5, n)
    assert np.std(bright[:, SPREAD_BRIGHTNESS_BAND]) > 2.5
    assert recording_spread(level, bright, 1.15, 0.6, 1.25, 2.5, keys) != 1.0
    assert recording_spread(level, bright, 1.15, 0.6, 1.25, 2.5, keys, True) == 1.0
    blow = rng.uniform(-12.0, 0.0, n)
    dyn = bright.copy()
    dyn[:, SPREAD_BRIGHTNESS_BAND] += blow
    assert recording_spread(40.0 + 1.5 * blow, dyn, 1.15, 0.6, 1.25, 2.5, keys, True) != 1.0


def test_floored_shares_are_left_out_of_the_gate_only_when_asked():
    """Notes whose 3.2-6.4 kHz share sits at the -60 dB floor (their attack adds no measurable
    power there) are no measurement of the blow. A steep law with a fifth of its notes floored
    fails the correlation gate and keeps the constant; with ``gate_measured`` the gate reads the
    measured notes and the recording gets its own, wider spread. A band filled with noise is still
    rejected either way."""
    rng = np.random.default_rng(5)
    level, bright = _recording(1.5, rng, n=60)
    floored = bright.copy()
    floored[:12, SPREAD_BRIGHTNESS_BAND] = -60.0
    assert recording_spread(level, floored, 1.15, 0.6, 1.25, 2.5) == 1.15
    own = recording_spread(level, floored, 1.15, 0.6, 1.25, 2.5, gate_measured=True)
    assert own > 1.4
    noisy = floored.copy()
    noisy[12:, SPREAD_BRIGHTNESS_BAND] = rng.normal(-20.0, 3.0, 48)
    assert recording_spread(level, noisy, 1.15, 0.6, 1.25, 2.5, gate_measured=True) == 1.15
    # nothing floored: the option changes nothing
    assert (recording_spread(level, bright, 1.15, 0.6, 1.25, 2.5, gate_measured=True)
            == recording_spread(level, bright, 1.15, 0.6, 1.25, 2.5))


def test_a_note_louder_than_the_keyboards_loudest_is_heard_forte_through_a_wide_spread():
    """A target piano whose level in dB rises 1.96x as fast with velocity as the hand's
    keyboard's, heard through the keyboard's loudness law and narrowed by that spread (1.96, the
    spread ``test_s15_dyn``'s v^3 render was heard with, session 16): its forte notes sound
    louder than the keyboard's velocity 127 and are heard forte, every level in its bin, when the
    law's velocity is clipped to MIDI only after the narrowing. Clipped before, the loudest that
    spread 1.96 can hear is about 97, and no forte note is heard forte."""
    law = LoudnessLaw(intercept_db=-40.0, slope=2.0)  # the keyboard: level = -40 + 40 log10 v
    score = np.array([30.0, 40.0, 55.0, 65.0, 80.0, 95.0, 105.0, 115.0, 122.0])
    # the target, placed so that its pivot velocity sounds where the keyboard's does
    pivot_db = law.intercept_db + 20 * law.slope * np.log10(SPREAD_PIVOT_VELOCITY)
    heard_db = pivot_db + 1.96 * 20 * law.slope * np.log10(score / SPREAD_PIVOT_VELOCITY)
    raw = law.velocity(heard_db, clip=False)
    assert raw.max() > 127.0 and np.allclose(law.velocity(heard_db), np.clip(raw, 1, 127))
    heard = heard_velocities(law, heard_db, None, 1.96)
    assert 1.0 <= heard.min() and heard.max() <= 127.0
    levels = [velocity_level(v) for v in score]
    assert [velocity_level(v) for v in heard] == levels
    clipped_first = narrowed_spread(law.velocity(heard_db), 1.96)
    assert clipped_first.max() < 100.0
    assert [velocity_level(v) for v in clipped_first].count(3) == 0 < levels.count(3)


def test_the_narrowing_clips_to_midi_whatever_the_spread():
    v = np.array([0.2, 1.0, 74.0, 127.0, 400.0])
    for spread in (0.8, 1.0, 1.15, 1.96):
        out = narrowed_spread(v, spread)
        assert out.min() >= 1.0 and out.max() <= 127.0
        assert out[2] == SPREAD_PIVOT_VELOCITY
    assert narrowed_spread(v, 1.0).tolist() == [1.0, 1.0, 74.0, 127.0, 127.0]
