"""piano_hand: a recording heard in a room placed by its notes' offsets read at one fixed level,
the spread's pivot (config ``placement_room_line``; issue 14, session 21). The median placement
reads a recording at its median note, so where a room compresses the notes' levels against their
brightness, the same room at the same gain placed a soft melody several dB away from a loud one;
read at the pivot, both land on the same level scale."""

from __future__ import annotations

import numpy as np
import pytest

from musician.config import build_config
from musician.errors import ConfigError
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.learner import (LoudnessLaw, PerceptModels, SPREAD_PIVOT_VELOCITY,
                                         fit_timbre_level, line_placement)

from test_piano_hand_room_placement import _babbling

GAIN_DB = -7.0
"""The room recording's gain against the babbling (dB)."""
ROOM_SLOPE = 0.6
"""How much of a blow's level difference the room leaves (reverb fills the soft notes)."""


def _models(line: str) -> PerceptModels:
    data = _babbling()  # blows at 30-60 dB, band 4's share following the level
    timbre = fit_timbre_level(data, False)
    models = PerceptModels(PianoHandConfig(placement_room_line=line), None, None, [48.0], [0.0],
                           (1, 3), 3, timbre)
    # the pivot velocity 74 sounds at 45 dB, the middle of the babbling
    models.loudness_law = LoudnessLaw(45.0 - 1.25 * 20.0 * np.log10(SPREAD_PIVOT_VELOCITY), 1.25)
    return models


def _room_melody(levels: np.ndarray, pivot_db: float) -> tuple[np.ndarray, np.ndarray]:
    """Percepts (new_db) and brightness of blows that the hand's keyboard would sound at
    ``levels`` (dB), heard in a room that keeps ``ROOM_SLOPE`` of their differences about
    ``pivot_db``, at ``GAIN_DB``."""
    n = len(levels)
    bright = np.full((n, 6), -20.0)
    bright[:, 4] = (levels - 80.0) / 2.0  # the babbling's brightness of such a blow
    bright[:, 1] = -20.0 + 0.004 * (levels - 45.0)
    heard = GAIN_DB + pivot_db + ROOM_SLOPE * (levels - pivot_db)
    new_db = np.full((n, 1, 3), -200.0)
    new_db[:, 0, 1] = heard
    return new_db, bright


def _placed(models: PerceptModels, levels: np.ndarray) -> float:
    """The loudness (dB re the babbling's reference) at which the room melody of ``levels``
    hears a blow the hand's keyboard sounds at the pivot level."""
    pivot = models.pivot_db()
    new_db, bright = _room_melody(levels, pivot)
    ref = models.heard_reference_db(new_db, bright, None, False, True)
    return GAIN_DB + pivot - ref


def test_a_soft_and_a_loud_melody_in_one_room_are_heard_on_one_scale():
    rng = np.random.default_rng(3)
    soft = rng.uniform(32.0, 44.0, 60)  # a melody played quietly (pp-mp)
    loud = rng.uniform(46.0, 58.0, 60)  # the same room, played loudly (mf-ff)
    median, line = _models("off"), _models("lstsq")
    pivot = line.pivot_db()
    # the median placement reads each at its own median note: the pivot blow heard ~5 dB apart
    assert abs(_placed(median, soft) - _placed(median, loud)) > 3.0
    # read at the pivot, both hear the pivot blow where the hand's keyboard sounds it
    for levels in (soft, loud):
        assert _placed(line, levels) == pytest.approx(pivot - line.timbre.reference_db, abs=0.5)
    assert abs(_placed(line, soft) - _placed(line, loud)) < 0.3
    for fit in ("theilsen", "siegel"):
        models = _models(fit)
        assert abs(_placed(models, soft) - _placed(models, loud)) < 0.3


def test_the_line_changes_only_recordings_heard_in_a_room():
    models, median = _models("lstsq"), _models("off")
    new_db, bright = _room_melody(np.random.default_rng(4).uniform(32.0, 44.0, 40), models.pivot_db())
    for flags in ((None, False, False), (None, True, False)):  # dry; one dynamic
        assert models.heard_reference_db(new_db, bright, *flags) == \
            median.heard_reference_db(new_db, bright, *flags)
    assert models.heard_reference_db(new_db, bright, None, False, True) != \
        median.heard_reference_db(new_db, bright, None, False, True)


def test_the_line_needs_enough_notes_at_more_than_one_level():
    assert line_placement(np.arange(5.0), np.arange(5.0), 0.0) is None
    assert line_placement(np.zeros(20), np.full(20, 3.0), 0.0) is None
    assert line_placement(np.arange(20.0), np.arange(20.0) / 2.0, 4.0) == pytest.approx(8.0)
    with pytest.raises(ValueError):
        line_placement(np.arange(20.0), np.arange(20.0), 0.0, "cubic")


def test_the_line_is_an_option_off_by_default_and_checked():
    assert PianoHandConfig().placement_room_line == "off"  # worse on test_s21_dyn (session 21)
    with pytest.raises(ConfigError):
        build_config(PianoHandConfig, {"placement_room_line": "median"})
