"""piano_hand: a heard recording is placed on the babbling's level scale only by the notes whose
brightness the babbling measured (config ``placement_measured_bands``,
``learner.TimbreLevel.measured_bands``, ``learner.measured_notes``). A melody's note whose attack
adds less power in a band than what still rang there has that band's share floored at -60 dB,
far below any babbled blow's; the linear brightness-to-level map turned it into a far-off
offset that moved the median placement, and so every note's heard level (issue 14, session 18)."""

from __future__ import annotations

import dataclasses

import numpy as np

from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.learner import (PLACEMENT_MIN_NOTES, BabblingData, PerceptModels,
                                         TimbreLevel, fit_timbre_level, measured_notes)

FLOOR_DB = -60.0


def _babbling(n: int = 40, seed: int = 0) -> BabblingData:
    """Babbled percepts whose peak level follows the 3.2-6.4 kHz share; the top band (6.4-16
    kHz) floored in some of them, the other bands never."""
    rng = np.random.default_rng(seed)
    bright = rng.uniform(-30.0, -5.0, (n, 6))
    bright[::3, 5] = FLOOR_DB
    level = 2.0 * bright[:, 4] + 80.0 + rng.normal(0.0, 0.1, n)
    new_db = np.full((n, 1, 3), -200.0)
    new_db[:, 0, 1] = level
    zeros = np.zeros(n)
    return BabblingData(new_db, new_db, zeros, zeros.astype(int), zeros.astype(int), zeros, 0.0,
                        n, brightness=bright)


def _recording(n: int = 30, n_masked: int = 6):
    """A melody whose notes' levels follow ``timbre`` up to offsets spread over -4..+4 dB, but
    the first ``n_masked`` notes' 100-400 Hz share floored (masked by what still rang)."""
    timbre = TimbreLevel([3.0, 0.0, 0.0, 0.0, 2.0, 0.0], 80.0, 0.0, False,
                         [True, True, True, True, True, False])
    bright = np.full((n, 6), -20.0)
    bright[:, 4] = np.linspace(-40.0, -20.0, n)
    spread = np.random.default_rng(n).permutation(np.linspace(-4.0, 4.0, n))
    level = bright @ np.asarray(timbre.weights) + timbre.intercept + spread
    new_db = np.full((n, 1, 3), -200.0)
    new_db[:, 0, 1] = level
    heard = bright.copy()
    heard[:n_masked, 0] = FLOOR_DB
    return timbre, new_db, bright, heard


def test_the_babbling_records_which_bands_it_measured():
    timbre = fit_timbre_level(_babbling(), False)
    assert timbre.measured_bands == [True, True, True, True, True, False]
    again = TimbreLevel(**timbre.to_json())
    assert again == timbre
    old = timbre.to_json()
    del old["measured_bands"]  # a model saved before session 18
    assert TimbreLevel(**old).measured_bands is None


def test_masked_notes_do_not_move_the_placement():
    """Six of 30 notes with a floored low band: placed by all notes the recording sits far off
    (every heard level moves with it); placed by the measured notes, where the clean one does."""
    timbre, new_db, bright, heard = _recording()
    clean = timbre.reference_for(new_db, bright)
    assert abs(timbre.reference_for(new_db, heard) - clean) > 1.0
    unmasked = timbre.reference_for(new_db[6:], bright[6:])
    assert np.isclose(timbre.reference_for(new_db, heard, measured_only=True), unmasked, atol=1e-9)
    assert abs(unmasked - clean) < 0.5
    keep = measured_notes(heard, timbre.measured_bands)
    assert keep is not None and keep.tolist() == [False] * 6 + [True] * 24


def test_a_band_the_babbling_floored_too_does_not_drop_notes():
    timbre, new_db, bright, heard = _recording(n_masked=0)
    heard[:10, 5] = FLOOR_DB  # the top band: floored in babbling too, not a measurement there
    assert measured_notes(heard, timbre.measured_bands) is None
    assert timbre.reference_for(new_db, heard, measured_only=True) == \
        timbre.reference_for(new_db, heard)


def test_too_few_measured_notes_or_an_old_model_change_nothing():
    timbre, new_db, _, heard = _recording(n=PLACEMENT_MIN_NOTES + 5, n_masked=6)
    assert measured_notes(heard, timbre.measured_bands) is None  # 7 left: fewer than 8
    old = dataclasses.replace(timbre, measured_bands=None)
    assert old.reference_for(new_db, heard, measured_only=True) == old.reference_for(new_db, heard)
    clear = np.ones(len(heard), bool)
    clear[-1] = False  # the noise check's notes are kept as they are
    assert measured_notes(heard, timbre.measured_bands, clear) is clear


def test_the_config_switch_places_as_before():
    timbre, new_db, bright, heard = _recording()
    on = PerceptModels(PianoHandConfig(), None, None, [48.0], [0.0], (1, 3), 3, timbre)
    off = PerceptModels(PianoHandConfig(placement_measured_bands=False), None, None, [48.0], [0.0],
                        (1, 3), 3, timbre)
    assert np.isclose(on.heard_reference_db(new_db, heard),
                      timbre.reference_for(new_db[6:], bright[6:]))
    assert off.heard_reference_db(new_db, heard) == timbre.reference_for(new_db, heard)
