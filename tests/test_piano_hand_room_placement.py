"""piano_hand: a heard recording whose quiet frames ring close to its loud ones (a room's decay
between the notes, ``percepts.reverberant``) is placed at the mean of the brightness map's
placement and that of the map refit without the babbling's smallest principal direction of
brightness (``learner.room_map``), which a room colours and on which a learner's map may put a
large weight (config ``placement_room_pcr``; issue 14, session 18, third round)."""

from __future__ import annotations

import numpy as np

from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.learner import (BabblingData, PerceptModels, TimbreLevel,
                                         fit_timbre_level, room_map)
from musician_piano_hand.percepts import ROOM_FLOOR_DB, Spectra, quiet_floor, reverberant

FRAME_S = 0.01


def _babbling(n: int = 400, seed: int = 0) -> BabblingData:
    """Babbled blows at 30-60 dB whose brightness follows the level in band 4 and, in band 1,
    a direction the babbling hardly varies (scatter 0.05 dB) that still tracks the level."""
    rng = np.random.default_rng(seed)
    level = rng.uniform(30.0, 60.0, n)
    new_db = np.full((n, 1, 3), -200.0)
    new_db[:, 0, 1] = level
    bright = np.full((n, 6), -20.0) + rng.normal(0.0, 1.0, (n, 6))
    bright[:, 4] = (level - 80.0) / 2.0 + rng.normal(0.0, 2.0, n)
    bright[:, 1] = -20.0 + 0.05 * rng.normal(0.0, 1.0, n) + 0.004 * (level - 45.0)
    zeros = np.zeros(n)
    return BabblingData(new_db, new_db, zeros, zeros.astype(int), zeros.astype(int), zeros, 0.0,
                        n, brightness=bright)


def _spectra(tail_db: float | None, noise_db: float | None, seconds: float = 20.0) -> Spectra:
    """Octave-band power (6 x frames) of a note every 0.5 s lasting 0.2 s (0 dB, falling with
    frequency), with silence (-200 dB) between the notes, a room's decay from ``tail_db`` at
    60 dB/s filling the gaps, or white noise ``noise_db`` (rising 3 dB per octave band)."""
    t = np.arange(0.0, seconds, FRAME_S)
    phase = t % 0.5
    tilt = -6.0 * np.arange(6)[:, None]
    db = np.where(phase < 0.2, 0.0, -200.0)[None, :] + tilt
    if tail_db is not None:
        db = np.maximum(db, np.where(phase >= 0.2, tail_db - 60.0 * (phase - 0.2), -200.0)[None, :] + tilt)
    power = 10.0 ** (db / 10.0)
    if noise_db is not None:
        power = power + 10.0 ** ((noise_db + 3.0 * np.arange(6)[:, None] - 10.0) / 10.0)
    zeros = np.zeros(len(t))
    return Spectra(zeros, t, zeros, np.zeros(0), np.zeros((1, len(t))), t, power)


def test_a_room_is_told_from_a_dry_or_a_noisy_recording():
    dry, room, noisy = _spectra(None, None), _spectra(-20.0, None), _spectra(None, -35.0)
    assert not reverberant(dry, "floor") and reverberant(room, "floor")  # session 18's rule
    assert not reverberant(noisy, "floor")
    floor_db, tilt_db = quiet_floor(room)
    assert ROOM_FLOOR_DB < floor_db < 0.0 and tilt_db < 0.0
    assert quiet_floor(noisy)[1] > 0.0  # hiss rises with frequency
    assert quiet_floor(dry)[0] < ROOM_FLOOR_DB
    assert not reverberant(Spectra(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(0),
                                   np.zeros((1, 1)), np.zeros(1), None), "floor")


def test_the_room_map_leaves_out_the_direction_the_babbling_hardly_varies():
    data = _babbling()
    timbre = fit_timbre_level(data, False)
    x = np.asarray(data.brightness, float)
    xc = x - x.mean(axis=0)
    smallest = np.linalg.svd(xc, full_matrices=False)[2][-1]
    assert abs(np.asarray(timbre.weights) @ smallest) > 1.0  # the full map leans on it
    assert abs(np.asarray(timbre.room_weights) @ smallest) < 1e-9
    assert np.allclose(timbre.room_weights, room_map(xc, data.new_db[:, 0, 1] - data.new_db[:, 0, 1].mean()))
    assert TimbreLevel(**timbre.to_json()) == timbre
    assert room_map(xc[:, :1], xc[:, 0]) is None


def test_a_room_colouring_that_direction_moves_the_placement_half_as_much():
    """A recording whose notes' band-1 share a room lowered by 0.5 dB (ten times the babbling's
    scatter there): the full map reads it several dB off, the room placement half-way back."""
    data = _babbling()
    timbre = fit_timbre_level(data, False)
    new_db, bright = data.new_db[:60], np.asarray(data.brightness, float)[:60].copy()
    dry = timbre.reference_for(new_db, bright)
    bright[:, 1] -= 0.5
    coloured = timbre.reference_for(new_db, bright)
    room = timbre.reference_for(new_db, bright, room=True)
    assert abs(coloured - dry) > 1.0
    assert abs(room - dry) < 0.6 * abs(coloured - dry)
    without = TimbreLevel(timbre.weights, timbre.intercept, timbre.reference_db, False)
    assert without.reference_for(new_db, bright, room=True) == without.reference_for(new_db, bright)


def test_the_config_switch_passes_the_room_to_the_placement():
    timbre = fit_timbre_level(_babbling(), False)
    data = _babbling(60, 1)
    models = PerceptModels(PianoHandConfig(placement_room_pcr=True), None, None, [48.0], [0.0], (1, 3),
                           3, timbre)
    assert models.heard_reference_db(data.new_db, data.brightness, None, False, True) == \
        timbre.reference_for(data.new_db, data.brightness, None, True, room=True)
    assert PianoHandConfig().placement_room_pcr  # on by default since session 19 (decay detector)
    assert not PianoHandConfig(placement_room_pcr=False).placement_room_pcr
