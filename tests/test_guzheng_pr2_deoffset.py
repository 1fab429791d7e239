"""guzheng_pr2's geometry stage with ``geometry_model_deoffset``: a string model's place across
the string comes from the prior and its onsets' innovations, not from projections that follow
the model that commanded them (sessions 18-19: every refit moved the models ~0.65 mm to one side,
and main's models ended 2.5 mm off on dev seeds 10-19)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

A4 = 13
"""Index of the string the records below pluck."""


def _learner(deoffset: bool):
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.robot import KukaPlectrum
    from musician_guzheng_pr2.strings import measured_strings

    config = dataclasses.replace(GuzhengConfig(strings=("fis4", "a4", "b4", "e5"),
                                               focus_strings=("fis4",)),
                                 geometry_model_deoffset=deoffset)
    learner = GuzhengLearner(config, None, KukaPlectrum(config), None)
    prior = {i: (s.head_m.copy(), s.bridge_m.copy()) for i, s in enumerate(measured_strings())}
    learner.use_prior(prior)
    return learner, prior


def _across(prior: dict, i: int) -> np.ndarray:
    """The unit vector across string ``i``'s prior, in the horizontal plane."""
    from musician_guzheng_pr2.learner import along_and_across

    return along_and_across(*prior[i])[1]


def _walk(deoffset: bool, plucks: int = 30) -> list[float]:
    """The geometry stage's loop on one string, with the robot's own methods: each pluck is
    commanded on the current model (recorded as the learner records it), its onset projects where
    the projections of the simulator's plucks do, near the commanding model (a quarter of the way
    to the true string, 1 mm across from the prior) and 0.65 mm to one side (the late release of
    one direction), and the model is refitted. Returns the model's across offset from the true
    string (mm) after each pluck."""
    learner, prior = _learner(deoffset)
    rng = np.random.default_rng(0)
    n = _across(prior, A4)
    true_m, k, bias_m = 0.001, 0.25, -0.00065
    learner.actuator.set_string(A4, *prior[A4])
    records, errors = [], []
    for j in range(plucks):
        eta = 0.1 + 0.8 * rng.random()
        model_m = learner.model_across_m(A4, eta)
        across = model_m + k * (true_m - model_m) + bias_m + 0.0002 * rng.standard_normal()
        head, bridge = prior[A4]
        point = head + eta * (bridge - head) + across * n
        records.append({"phase": "geometry", "string": A4, "direction": 1 if j % 2 else -1,
                        "eta": eta, "delta_y": 0.006, "delta_z": -0.002, "rho": 0.9, "valid": 1,
                        "note": learner.midi[A4], "projection": point.tolist(), "reason": "valid",
                        "model_across": model_m})
        model = learner.string_models(records, prior, {A4})[A4]
        learner.actuator.set_string(A4, *model)
        errors.append(1000.0 * (learner.model_across_m(A4, 0.5) - true_m))
    return errors


def test_the_models_place_across_does_not_walk_with_the_projections_bias():
    """Off (main): each refit adds the bias again and the model walks past the prior's error
    plus the bias (1.65 mm), towards bias / k beyond the string (2.0 mm after 60 plucks here;
    main's models end 2.5 mm off on dev seeds 10-19). On: it settles at (prior's error + bias) /
    (1 + k), 1.3 mm, within 1.65 mm and nearer the string than main's."""
    off, on = _walk(False, 60), _walk(True, 60)
    assert off[-1] < -1.95 and off[-1] < off[30] < off[5]
    assert abs(on[-1]) < 1.5 and abs(on[-1] - on[30]) < 0.1
    assert abs(on[-1]) < abs(off[-1]) - 0.5


def test_the_commanding_models_offset_is_measured_from_the_prior():
    """``model_across_m``: 0 on the prior itself, the shift of a model moved across by 2 mm."""
    learner, prior = _learner(True)
    n = _across(prior, A4)
    learner.actuator.set_string(A4, *prior[A4])
    assert learner.model_across_m(A4, 0.3) == pytest.approx(0.0, abs=1e-9)
    learner.actuator.set_string(A4, prior[A4][0] + 0.002 * n, prior[A4][1] + 0.002 * n)
    assert learner.model_across_m(A4, 0.7) == pytest.approx(0.002, abs=1e-7)


def test_off_the_fit_is_mains_whatever_the_records_say():
    """Off: a recorded ``model_across`` changes nothing (records of either code give main's fit)."""
    learner, prior = _learner(False)
    head, bridge = prior[A4]
    n = _across(prior, A4)
    recs = [{"phase": "geometry", "string": A4, "direction": 1, "eta": e, "delta_y": 0.006,
             "delta_z": -0.002, "rho": 0.9, "valid": 1, "note": learner.midi[A4],
             "projection": (head + e * (bridge - head) + 0.003 * n).tolist(), "reason": "valid"}
            for e in (0.2, 0.4, 0.6, 0.8)]
    plain = learner.string_models(recs, prior, {A4})[A4]
    tagged = learner.string_models([dict(r, model_across=0.003) for r in recs], prior, {A4})[A4]
    assert np.allclose(plain[0], tagged[0]) and np.allclose(plain[1], tagged[1])
