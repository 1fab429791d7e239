"""Fitting melodies to an instrument and the common melody metrics, on constructed melodies."""

import math

import pytest

from musician.errors import ConfigError
from musician.melody import (MAJOR_PENTATONIC, MELODY_METRIC_SPECS, choose_transposition,
                             melody_dynamics_spearman, melody_metrics, melody_note_accuracy,
                             melody_onset_time_diff_ms, playable_pitches)
from musician.types import NoteEvent, Score

D_PENTATONIC = playable_pitches(50, 86, MAJOR_PENTATONIC, tonic=2)  # guzheng-like: D3..D6


def melody(pitches, onsets=None, velocities=None, loudness=None):
    onsets = onsets or [0.5 * i for i in range(len(pitches))]
    velocities = velocities or [64] * len(pitches)
    return Score(tuple(NoteEvent(t, p, v, 0.4, loudness_db=None if loudness is None else loudness[i])
                       for i, (t, p, v) in enumerate(zip(onsets, pitches, velocities))))


def test_playable_pitches_range_and_scale():
    assert sorted(playable_pitches(60, 64)) == [60, 61, 62, 63, 64]
    assert sorted(playable_pitches(60, 72, MAJOR_PENTATONIC, tonic=2)) == [62, 64, 66, 69, 71]
    with pytest.raises(ConfigError):
        playable_pitches(70, 60)


def test_auto_moves_a_melody_into_range():
    keys = playable_pitches(48, 53)  # C3..F3, as piano_hand's four keys widened
    t = choose_transposition([60, 62, 64, 65], keys)
    assert t.shift_semitones == -12 and t.pitches == (48, 50, 52, 53) and t.unplayable == ()


def test_auto_fits_c_major_pentatonic_onto_d_major_pentatonic():
    c_pentatonic_tune = [60, 62, 64, 67, 69, 72, 69, 67]
    t = choose_transposition(c_pentatonic_tune, D_PENTATONIC)
    assert t.shift_semitones == 2 and t.unplayable == ()
    # unshifted, C and G are not in D major pentatonic (D E F# A B)
    assert choose_transposition(c_pentatonic_tune, D_PENTATONIC, "none").unplayable == (0, 3, 5, 7)


def test_auto_lists_notes_no_shift_can_fit():
    # a chromatic run cannot fit a pentatonic scale: the best shift still leaves notes out
    t = choose_transposition([62, 63, 64], D_PENTATONIC)
    assert t.shift_semitones == 0 and t.unplayable == (1,)


def test_ties_take_the_smallest_shift_then_upward():
    # one note, equally playable one semitone up or down: +1 wins; 0 wins whenever it ties
    assert choose_transposition([61], {60, 62}).shift_semitones == 1
    assert choose_transposition([60, 61], {60, 62}).shift_semitones == 0
    assert choose_transposition([55], {60, 62}).shift_semitones == 5


def test_explicit_shift_and_bad_mode():
    t = choose_transposition([60, 90], playable_pitches(40, 80), "-12")
    assert t.shift_semitones == -12 and t.pitches == (48, 78) and t.unplayable == ()
    assert choose_transposition([60], {60}, 3).unplayable == (0,)
    with pytest.raises(ConfigError):
        choose_transposition([60], {60}, "sideways")


def test_note_accuracy_counts_missing_and_extra_notes():
    score = melody([60, 62, 64, 65])
    assert melody_note_accuracy(score, score) == 1.0
    late = melody([60, 62, 64, 65], onsets=[0.0, 0.58, 1.0, 1.5])  # 80 ms late: still matched
    assert melody_note_accuracy(score, late) == 1.0
    too_late = melody([60, 62, 64, 65], onsets=[0.0, 0.62, 1.0, 1.5])  # 120 ms: not matched
    assert melody_note_accuracy(score, too_late) == pytest.approx(3 / 5)
    missing = melody([60, 62, 64])
    assert melody_note_accuracy(score, missing) == pytest.approx(3 / 4)
    extra = Score(score.notes + (NoteEvent(0.25, 70),))
    assert melody_note_accuracy(score, extra) == pytest.approx(4 / 5)
    wrong_pitch = melody([60, 62, 63, 65])
    assert melody_note_accuracy(score, wrong_pitch) == pytest.approx(3 / 5)


def test_note_accuracy_uses_the_transposed_pitch():
    score = melody([60, 62, 64])
    played_up = melody([62, 64, 66])
    assert melody_note_accuracy(score, played_up, shift=2) == 1.0
    assert melody_note_accuracy(score, played_up, shift=0) == 0.0


def test_onset_difference_in_ms():
    score = melody([60, 62])
    played = melody([60, 62], onsets=[0.02, 0.46])
    assert melody_onset_time_diff_ms(score, played) == pytest.approx(30.0)
    assert math.isnan(melody_onset_time_diff_ms(score, melody([70, 71])))


def test_dynamics_spearman_follows_heard_loudness():
    score = melody([60, 62, 64, 65], velocities=[30, 60, 90, 120])
    rising = melody([60, 62, 64, 65], loudness=[-40.0, -30.0, -20.0, -10.0])
    falling = melody([60, 62, 64, 65], loudness=[-10.0, -20.0, -30.0, -40.0])
    assert melody_dynamics_spearman(score, rising) == pytest.approx(1.0)
    assert melody_dynamics_spearman(score, falling) == pytest.approx(-1.0)
    assert math.isnan(melody_dynamics_spearman(score, melody([60, 62])))


def test_metrics_and_specs_agree():
    score = melody([60, 62, 64, 65], velocities=[30, 60, 90, 120])
    t = choose_transposition(score.pitches, playable_pitches(48, 53))
    played = melody([48, 50, 52, 53], loudness=[-40.0, -30.0, -20.0, -10.0])
    metrics = melody_metrics(score, played, t)
    assert set(metrics) == set(MELODY_METRIC_SPECS)
    assert metrics["melody_note_accuracy"] == 1.0 and metrics["melody_transposition_semitones"] == -12
    assert metrics["melody_notes_unplayable"] == 0
    for key, spec in MELODY_METRIC_SPECS.items():
        if spec.perfect is not None:
            assert metrics[key] == pytest.approx(spec.perfect)
