"""guzheng_pr2's melody rehearsal (rehearsal.py, ``melody_rehearsals``): each note's pluck tried
alone and heard by the robot's own ears before the take, the one heard nearest its level played."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import run_small_guzheng_e4_g4
from musician_guzheng_pr2.rehearsal import (DRESS_SEARCH_S, REHEARSAL_TOLERANCE_DB, dress_changes,
                                            heard_offsets, nearest_heard, settled, worse_play)


@contextlib.contextmanager
def small_rehearsed_run(tmp_path: Path, **config):
    """The small run (``SMALL``, seed 0, the E4-G4 piano fixture as its target) with ``config``
    on top: yields its ``metrics.json`` and the learner's report, and closes the run's
    components afterwards."""
    pytest.importorskip("pybullet")
    out, result = run_small_guzheng_e4_g4(tmp_path / "r", **config)
    try:
        yield json.loads((out / "metrics.json").read_text()), result.learner.report()
    finally:
        result.components.close()


def tries_by_note(tries: list[dict]) -> dict[int, list[dict]]:
    """The rehearsal's records grouped by their note's index ``k``, in the order played."""
    by_note: dict[int, list[dict]] = {}
    for r in tries:
        by_note.setdefault(r["k"], []).append(r)
    return by_note


def test_the_pluck_heard_nearest_its_level_is_kept_and_an_unheard_one_never():
    tries = [{"valid": 1, "loudness": 44.0}, {"valid": -1, "loudness": 50.0},
             {"valid": 1, "loudness": 51.0}, {"valid": 1, "loudness": None}]
    assert nearest_heard(tries, 50.0) == 2  # the invalid one at 50.0 does not count
    assert nearest_heard(tries, 45.0) == 0
    assert nearest_heard(tries[1:2] + tries[3:], 50.0) is None
    assert settled({"valid": 1, "loudness": 50.0 + REHEARSAL_TOLERANCE_DB}, 50.0)
    assert not settled({"valid": 1, "loudness": 52.0 + REHEARSAL_TOLERANCE_DB}, 50.0)
    assert not settled({"valid": -1, "loudness": 50.0}, 50.0)


def test_the_dress_rehearsal_finds_each_note_at_its_own_pitch_once_and_near_its_onset():
    notes = [(62, 1.0), (62, 1.6), (66, 2.2), (69, 3.0)]
    heard = [(1.02, 62), (1.83, 62), (2.21, 78), (3.0 + DRESS_SEARCH_S + 0.01, 69)]
    offsets = heard_offsets(notes, heard)
    assert offsets[0] == pytest.approx(0.02)
    assert offsets[1] == pytest.approx(0.23)  # the second 62, heard late; the first onset is taken
    assert offsets[2] is None  # heard only at another pitch
    assert offsets[3] is None  # too far off to be this note
    assert heard_offsets([(62, 1.0), (62, 1.1)], [(1.05, 62)]) == [pytest.approx(0.05), None]


def test_the_dress_rehearsal_raises_unheard_notes_and_moves_mistimed_ones():
    changes = dress_changes([0.02, 0.23, None, -0.08], shift_min_s=0.05)
    assert changes[0] == (0.0, False)  # heard in time: unchanged
    assert changes[1] == (pytest.approx(0.23), False)  # heard late: started earlier, not raised
    assert changes[2] == (0.0, True)  # not heard at its pitch: raised
    assert changes[3] == (pytest.approx(-0.08), False)  # heard early: started later


def test_a_rehearsed_melody_plays_each_note_by_the_pluck_heard_nearest_its_level(
        small_guzheng_e4_g4_run):
    """The small run of the cross-instrument test with ``melody_rehearsals = 3``: every note is
    rehearsed (at most 3 times, stopping once within the tolerance), the take plays the try heard
    nearest the note's level, and so the played plucks were heard nearer their levels than the
    first tries (the surest plucks main plays). ``melody_rehearsals = 3`` is the default: the run
    is conftest's ``small_guzheng_e4_g4_run``, shared with test_guzheng_pr2_resume_truth.py."""
    assert small_guzheng_e4_g4_run.config["melody_rehearsals"] == 3
    metrics, report = small_guzheng_e4_g4_run.metrics, small_guzheng_e4_g4_run.report
    tries = report["rehearsal"]
    planned = report["planned"]
    assert planned and tries
    assert all(r["phase"] == "rehearsal" for r in tries)
    by_note = tries_by_note(tries)
    assert len(by_note) == len(planned)  # every note rehearsed
    first, kept = [], []
    for (k, rs), p in zip(sorted(by_note.items()), planned):
        assert 1 <= len(rs) <= 3
        assert all(not settled(r, p["target_db"]) for r in rs[:-1])  # stopped once settled
        if nearest_heard(rs, p["target_db"]) is None:
            assert "rehearsed_db" not in p
            continue
        best = rs[nearest_heard(rs, p["target_db"])]
        assert p["rehearsed_db"] == best["loudness"]
        if rs[0]["valid"] > 0:
            first.append(abs(rs[0]["loudness"] - p["target_db"]))
            kept.append(abs(p["rehearsed_db"] - p["target_db"]))
    assert kept and np.mean(kept) <= np.mean(first)
    assert metrics["safety_violations"] == 0  # the rehearsal's plucks are guarded too
    assert metrics["melody_rehearsal_plucks"] == len(tries)  # the cost, reported
    # the take plays; issue 13's >= 0.9 on this small config is asked of the mean over seeds 0-4
    # in test_cross_instrument.py (0.886 since session 30, a strict xfail): this seed-0 run plays
    # 0.875 since its onsets moved to the attacks (one re-pluck damped its string unsounded)
    assert metrics["melody_note_accuracy"] >= 0.75, metrics


def test_a_dress_rehearsal_hears_every_note_and_counts_its_plucks(tmp_path):
    """The small cross-instrument run with one dress rehearsal (``melody_dress_rehearsals = 1``):
    the whole melody is played once before the take and each planned note is looked for; its
    plucks are counted in the rehearsal's cost, are guarded, and the take still plays the melody.

    The option is off by default (not kept, session 15). Since session 27 the melody's
    Monte-Carlo candidates come from the run's seed; with seed 0's draw the robot's ears hear 6 of
    the 8 dress-rehearsal notes and the take plays 0.8 of the notes (the constant draw before
    gave >= 0.8 heard and >= 0.9 played); the same run without the dress rehearsal played >= 0.9
    until session 30 (0.875 since, its onsets at the attacks; the acceptance is the mean over
    seeds 0-4 in test_cross_instrument.py), as session 15's development runs found (0 notes up,
    4 down)."""
    with small_rehearsed_run(tmp_path, melody_rehearsals=3, melody_dress_rehearsals=1) as (metrics, report):
        dress, planned = report["dress"], report["planned"]
        assert len(dress) == 1 and len(dress[0]["offsets"]) == len(planned) == dress[0]["plucks"]
        heard = [o for o in dress[0]["offsets"] if o is not None]
        assert len(heard) >= 0.75 * len(planned)  # the robot's own ears hear most of its own take
        assert all(abs(o) <= 0.05 for o in heard)  # each where it was planned (s)
        assert metrics["melody_rehearsal_plucks"] == len(report["rehearsal"]) + len(planned)
        assert metrics["safety_violations"] == 0
        assert metrics["melody_note_accuracy"] >= 0.75, metrics


def test_a_pluck_is_as_sure_as_its_worse_play():
    near, far, unheard = {"valid": 1, "loudness": 40.0}, {"valid": 1, "loudness": 44.0}, {"valid": 0}
    assert worse_play(near, far, 40.5) is far and worse_play(far, near, 40.5) is far
    assert worse_play(near, unheard, 40.0) is unheard and worse_play(unheard, near, 40.0) is unheard
    assert not settled(worse_play(near, far, 40.5), 40.5)  # one play off its level: tried again


def test_a_soft_note_rehearsed_twice_is_kept_only_if_both_plays_are_heard_at_its_level(tmp_path):
    """The small cross-instrument run with every note counted soft (``melody_soft_repeat_place =
    1``): each rehearsal pluck is played twice, the rehearsal stops only once both plays of a
    pluck were within the tolerance, the repeats are guarded and counted, and the take plays."""
    with small_rehearsed_run(tmp_path, melody_rehearsals=3, melody_soft_repeat_place=1.0) as (metrics, report):
        tries, planned = report["rehearsal"], report["planned"]
        by_note = tries_by_note(tries)
        assert len(by_note) == len(planned)
        for (k, rs), p in zip(sorted(by_note.items()), planned):
            assert len(rs) % 2 == 0 and 2 <= len(rs) <= 6
            firsts, repeats = rs[0::2], rs[1::2]
            assert all(r.get("repeat") == 1 for r in repeats) and not any(r.get("repeat") for r in firsts)
            for a, b in zip(firsts, repeats):  # the same pluck played again
                assert (a["eta"], a["delta_y"], a["delta_z"], a["rho"]) == (b["eta"], b["delta_y"], b["delta_z"], b["rho"])
            worse = [worse_play(a, b, p["target_db"]) for a, b in zip(firsts, repeats)]
            assert all(not settled(w, p["target_db"]) for w in worse[:-1])  # stopped once both settled
        assert metrics["melody_rehearsal_plucks"] == len(tries)
        assert metrics["safety_violations"] == 0
        # the take plays (this option is off by default and was not kept: the small run's
        # accuracy with every note repeated is 0.875, against >= 0.9 without, session 15)
        assert metrics["melody_note_accuracy"] >= 0.75, metrics


@pytest.mark.parametrize("key, value", [("melody_dress_rehearsals", 1), ("melody_soft_repeat_place", 0.5)])
def test_the_rehearsal_options_are_refused_without_the_notes_rehearsal(key, value):
    """The dress rehearsal and the soft notes' repeat act inside the notes' rehearsal: with
    ``melody_rehearsals = 0`` they would do nothing, so the config is refused with one error."""
    from musician.config import build_config
    from musician.errors import ConfigError
    from musician_guzheng_pr2.config import GuzhengConfig

    with pytest.raises(ConfigError, match="melody_rehearsals"):
        build_config(GuzhengConfig, {"melody_rehearsals": 0, key: value})
    build_config(GuzhengConfig, {"melody_rehearsals": 1, key: value})  # accepted with it
