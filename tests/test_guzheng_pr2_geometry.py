"""guzheng_pr2's geometry stage: which heard onsets may move a string's model (dev seed 11: one
misheard onset moved A4's model three strings over and the stage never recovered)."""

from __future__ import annotations

import numpy as np
import pytest

A4, B4, E5, FIS4 = 13, 14, 16, 12
"""Indices of the strings the records below pluck or hear."""


@pytest.fixture(scope="module")
def learner_and_prior():
    """A learner of four strings and a kinesthetic estimate of every string: the measured
    geometry (what the robot's own estimate is near; no simulator is needed)."""
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.robot import KukaPlectrum
    from musician_guzheng_pr2.strings import measured_strings

    config = GuzhengConfig(strings=("fis4", "a4", "b4", "e5"), focus_strings=("fis4",))
    learner = GuzhengLearner(config, None, KukaPlectrum(config), None)
    prior = {i: (s.head_m.copy(), s.bridge_m.copy()) for i, s in enumerate(measured_strings())}
    return learner, prior


def _across(prior: dict, i: int) -> np.ndarray:
    head, bridge = prior[i]
    u = (bridge - head) / np.linalg.norm(bridge - head)
    n = np.cross([0.0, 0.0, 1.0], u)
    return n / np.linalg.norm(n)


def _onset(learner, prior: dict, plucked: int, heard: int, eta: float, across_m: float) -> dict:
    """A geometry record of a pluck of string ``plucked`` heard as string ``heard``'s note, its
    projection ``across_m`` across from ``heard``'s estimate at ``eta`` along it."""
    head, bridge = prior[heard]
    point = head + eta * (bridge - head) + across_m * _across(prior, heard)
    valid = 1 if heard == plucked else -1
    return {"phase": "geometry", "string": plucked, "direction": 1, "eta": eta, "delta_y": 0.006,
            "delta_z": -0.002, "rho": 0.9, "valid": valid, "note": learner.midi[heard],
            "projection": point.tolist(), "reason": "valid" if valid > 0 else "wrong note"}


def _offset_mm(prior: dict, model: tuple, i: int) -> float:
    """Mean distance across of a string model from the estimate of string ``i`` (mm)."""
    n = _across(prior, i)
    head, bridge = prior[i]
    return 1000.0 * float(np.mean([np.dot(model[0] - head, n), np.dot(model[1] - bridge, n)]))


def test_a_misheard_onset_strings_away_does_not_move_that_notes_model(learner_and_prior):
    """Dev seed 11's start: A4 has one onset of its own 1 mm from its estimate, then a pluck of
    E5 is heard as A4, 43 mm (three strings) away. A4's model stays where its own onset put it
    (before: it moved 22 mm, half the way to E5, and A4's plucks then sounded E5)."""
    learner, prior = learner_and_prior
    records = [_onset(learner, prior, A4, A4, 0.5, 0.001),
               _onset(learner, prior, E5, A4, 0.3, 0.043)]
    models = learner.string_models(records, prior)
    assert abs(_offset_mm(prior, models[A4], A4) - 1.0) < 0.5
    assert not learner.near_own_estimate(learner.midi[A4], records[1]["projection"], prior)
    assert learner.near_own_estimate(learner.midi[A4], records[0]["projection"], prior)


def test_a_neighbours_onsets_do_not_pull_a_string_with_its_own_onsets(learner_and_prior):
    """Dev seed 11 after the gate: plucks of F#4 heard as A4 project 8 mm to one side of A4's
    estimate, plucks of B4 heard as A4 10 mm to the other; A4's own three onsets lie within
    3 mm. A4's model follows its own onsets (before: RANSAC took the B4 cluster, 9 mm over)."""
    learner, prior = learner_and_prior
    own = [_onset(learner, prior, A4, A4, eta, a) for eta, a in ((0.25, -0.003), (0.7, 0.0036),
                                                                 (0.48, 0.0021))]
    from_b4 = [_onset(learner, prior, B4, A4, eta, 0.0095 + 0.0005 * k)
               for k, eta in enumerate((0.2, 0.35, 0.4, 0.46, 0.5, 0.6))]
    from_fis4 = [_onset(learner, prior, FIS4, A4, eta, -0.008) for eta in (0.25, 0.3, 0.35)]
    models = learner.string_models(own + from_b4 + from_fis4, prior)
    assert abs(_offset_mm(prior, models[A4], A4) - 0.9) < 1.0


def test_a_string_that_only_sounds_its_neighbour_moves_beyond_it(learner_and_prior):
    """A string with no onset of its own whose plucks sound B4 is moved one spacing beyond B4's
    onsets, as before: B4 heard 30 % of a spacing towards A4's estimate moves A4's model by as
    much; a misheard onset of B4 far across from B4's estimate moves nothing."""
    learner, prior = learner_and_prior
    mid = {i: 0.5 * (prior[i][0] + prior[i][1]) for i in (A4, B4)}
    n = _across(prior, A4)
    spacing_mm = 1000.0 * float(np.dot(mid[A4] - mid[B4], n))
    record = _onset(learner, prior, A4, B4, 0.4, 0.0)
    near = [{**record, "projection": (np.asarray(record["projection"]) + 0.3 * (mid[A4] - mid[B4])).tolist()}]
    models = learner.string_models(near, prior)
    assert abs(_offset_mm(prior, models[A4], A4) - 0.3 * spacing_mm) < 0.5
    far = [{**record, "projection": (np.asarray(record["projection"]) + 3.0 * (mid[B4] - mid[A4])).tolist()}]
    models = learner.string_models(far, prior)
    assert abs(_offset_mm(prior, models[A4], A4)) < 1e-6
