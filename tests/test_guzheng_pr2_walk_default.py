"""guzheng_pr2's default learner since session 21: the geometry stage's string models take their
place across the string from the prior and their onsets' innovations (``geometry_model_deoffset``)
and the projection calibration slides each onset along its own sensed path
(``calibration_release_slide``). On dev seeds 10-19 (plugin README, "Session 21") the pair took
the models' mean absolute across error 3.00 -> 1.11 mm and the one-sided string/direction pairs
12 -> 0; main's default fit let each refit re-add the one-way release bias (a walk)."""

from __future__ import annotations

import numpy as np

A4 = 13
"""Index of the string the records below pluck."""


def _default_learner():
    """A learner of four strings with every other field at its default, and the measured
    geometry as the robot's kinesthetic prior (no simulator is needed)."""
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.robot import KukaPlectrum
    from musician_guzheng_pr2.strings import measured_strings

    config = GuzhengConfig(strings=("fis4", "a4", "b4", "e5"), focus_strings=("fis4",))
    learner = GuzhengLearner(config, None, KukaPlectrum(config), None)
    prior = {i: (s.head_m.copy(), s.bridge_m.copy()) for i, s in enumerate(measured_strings())}
    learner.use_prior(prior)
    return learner, prior


def _default_walk(plucks: int = 60) -> list[float]:
    """The geometry stage's loop on one string with the default learner's own methods, records
    made as its geometry stage makes them (``model_across`` recorded when its config asks for
    it): each onset projects near the commanding model (a quarter of the way to the true string,
    1 mm across from the prior; dev seeds: 0.72 of a model's offset stays in its onsets) and
    0.65 mm to one side (the late release of one direction), 0.2 mm scatter; the model is
    refitted after each. Returns the model's across offset from the true string (mm) after each
    pluck."""
    from musician_guzheng_pr2.learner import along_and_across

    learner, prior = _default_learner()
    rng = np.random.default_rng(0)
    head, bridge = prior[A4]
    n = along_and_across(head, bridge)[1]
    true_m, k, bias_m = 0.001, 0.25, -0.00065
    learner.actuator.set_string(A4, head, bridge)
    records, errors = [], []
    for j in range(plucks):
        eta = 0.1 + 0.8 * rng.random()
        model_m = learner.model_across_m(A4, eta)
        across = model_m + k * (true_m - model_m) + bias_m + 0.0002 * rng.standard_normal()
        record = {"phase": "geometry", "string": A4, "direction": 1 if j % 2 else -1, "eta": eta,
                  "delta_y": 0.006, "delta_z": -0.002, "rho": 0.9, "valid": 1,
                  "note": learner.midi[A4], "reason": "valid",
                  "projection": (head + eta * (bridge - head) + across * n).tolist()}
        if learner.config.geometry_model_deoffset:
            record["model_across"] = model_m
        records.append(record)
        learner.actuator.set_string(A4, *learner.string_models(records, prior, {A4})[A4])
        errors.append(1000.0 * (learner.model_across_m(A4, 0.5) - true_m))
    return errors


def test_the_default_learners_string_model_does_not_walk_to_one_side():
    """A default run's geometry stage: the model settles within 1.5 mm of the string and stays
    (main's default walked past 1.95 mm, still moving after 60 plucks), and the default
    calibration slides the onsets (the one-way release bias is removed at its source)."""
    from musician_guzheng_pr2.config import GuzhengConfig

    errors = _default_walk()
    assert abs(errors[-1]) < 1.5, errors[-1]
    assert abs(errors[-1] - errors[30]) < 0.1, (errors[30], errors[-1])
    assert GuzhengConfig().calibration_release_slide
