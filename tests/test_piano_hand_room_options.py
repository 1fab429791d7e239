"""piano_hand: the room placement's two settings (issue 14, session 20): how far a room recording
is placed towards the room map (``placement_room_weight``: 0.5 the mean of the two placements, as
since session 18; 1 the room map's alone; 0 the brightness map's) and the decay detector's
threshold (``room_decay_db_s``: a recording whose silences all die away slower than it is heard in
a room)."""

from __future__ import annotations

import numpy as np
import pytest

from musician.config import build_config
from musician.errors import ConfigError
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.learner import PerceptModels, TimbreLevel, fit_timbre_level
from musician_piano_hand.percepts import ROOM_DECAY_DB_S, reverberant, silence_decays

from test_piano_hand_room_decay import _melody
from test_piano_hand_room_placement import _babbling


def _coloured() -> tuple[TimbreLevel, np.ndarray, np.ndarray]:
    """The room test's timbre map and 60 notes whose band-1 share a room lowered by 0.5 dB."""
    data = _babbling()
    timbre = fit_timbre_level(data, False)
    bright = np.asarray(data.brightness, float)[:60].copy()
    bright[:, 1] -= 0.5
    return timbre, data.new_db[:60], bright


def test_the_room_weight_moves_the_placement_from_one_map_to_the_other():
    timbre, new_db, bright = _coloured()
    full = timbre.reference_for(new_db, bright)  # the brightness map's placement
    half = timbre.reference_for(new_db, bright, room=True)
    alone = timbre.reference_for(new_db, bright, room=True, room_weight=1.0)
    three = timbre.reference_for(new_db, bright, room=True, room_weight=0.75)
    assert abs(alone - full) > 1.0
    assert half == pytest.approx(0.5 * (full + alone), abs=1e-9)
    assert three == pytest.approx(0.25 * full + 0.75 * alone, abs=1e-9)
    assert timbre.reference_for(new_db, bright, room=True, room_weight=0.0) == pytest.approx(full)
    assert timbre.reference_for(new_db, bright, room=True, room_weight=0.5) == half
    assert timbre.reference_for(new_db, bright, room_weight=1.0) == full  # not a room: unchanged


def test_the_config_passes_the_room_weight_to_the_placement():
    timbre, new_db, bright = _coloured()
    for weight in (0.5, 1.0):
        models = PerceptModels(PianoHandConfig(placement_room_weight=weight), None, None, [48.0],
                               [0.0], (1, 3), 3, timbre)
        assert models.heard_reference_db(new_db, bright, None, False, True) == \
            timbre.reference_for(new_db, bright, None, True, room=True, room_weight=weight)
    assert PianoHandConfig().placement_room_weight == 0.5
    with pytest.raises(ConfigError):
        build_config(PianoHandConfig, {"placement_room_weight": 1.5})


def test_the_decay_threshold_decides_which_recordings_are_rooms():
    roomy = _melody(0.3, 16, room=True, gap_s=1.0)  # slowest silence about 60-72 dB/s
    fastest = float(silence_decays(roomy).max())
    assert reverberant(roomy) and PianoHandConfig().room_decay_db_s == ROOM_DECAY_DB_S == 75.0
    assert not reverberant(roomy, "decay", fastest)  # none dies away slower than its own fastest
    assert reverberant(roomy, "decay", fastest + 0.1)
    dense = _melody(0.3, 16, gap_s=1.0)  # dry: 80 dB/s dampers
    assert not reverberant(dense, "decay", 75.0) and reverberant(dense, "decay", 200.0)
    with pytest.raises(ConfigError):
        build_config(PianoHandConfig, {"room_decay_db_s": 0.0})
