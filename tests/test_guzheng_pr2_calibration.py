"""guzheng_pr2: the projection calibration learns how the release point moves with the waypoint."""

from __future__ import annotations

import numpy as np

from musician_guzheng_pr2.calibration import (DELTA_REF_M, DELTA_Z_REF_M, RHO_REF_RAD,
                                              ProjectionCalibration, fit_calibration)
from musician_guzheng_pr2.strings import measured_strings


def test_calibration_learns_the_release_shift_with_waypoint_height_and_angle():
    """Onsets whose release point moves with delta_z and rho (as AVPE's varied plucks do), 1 mm
    scatter: the fitted shape terms bring the projected onsets back onto their strings, where the
    calibration without them (fitted as if every pluck had the geometry stage's waypoint) leaves
    more than half as much again."""
    rng = np.random.default_rng(4)
    strings = list(enumerate(measured_strings()))[8:14]
    frames = {i: (s.head_m, s.direction, s.lateral, np.cross(s.direction, s.lateral)) for i, s in strings}
    truth = ProjectionCalibration(0.007, 0.9, -0.001, -0.4, -0.006, 0.004)
    samples, on = [], []
    for i, s in strings:
        head, u, n, w = frames[i]
        lateral0, slope = rng.normal(0, 0.003), rng.normal(0, 0.005)
        for k in range(40):
            t = rng.uniform(0.05, 0.95) * s.length_m
            direction = 1 if k % 2 else -1
            dy, dz, rho = rng.uniform(-0.002, 0.02), rng.uniform(-0.008, 0.001), rng.uniform(0.2, 1.4)
            point = head + t * u + (lateral0 + slope * t) * n
            tip = point + truth.offset(direction, dy, n, w, dz, rho) + rng.normal(0, 0.001, 3)
            samples.append((i, direction, dy, tip, dz, rho))
            on.append(point)
    cal = fit_calibration(samples, frames)
    assert abs(cal.e - truth.e) < 0.1 and abs(cal.f_m - truth.f_m) < 0.0015, cal
    shape_blind = fit_calibration([s[:4] for s in samples], frames)
    err = [np.linalg.norm(cal.project(tip, d, dy, frames[i][2], frames[i][3], dz, rho) - p)
           for (i, d, dy, tip, dz, rho), p in zip(samples, on)]
    blind = [np.linalg.norm(shape_blind.project(tip, d, dy, frames[i][2], frames[i][3], dz, rho) - p)
             for (i, d, dy, tip, dz, rho), p in zip(samples, on)]
    # 1 mm per axis of scatter alone leaves about 1.6 mm (the mean length of a 3-D normal)
    assert np.mean(err) < 0.0018 and np.mean(blind) > 1.5 * np.mean(err), (np.mean(err), np.mean(blind))


def test_onsets_of_the_geometry_waypoint_need_no_shape_terms():
    """At the geometry stage's own waypoint the shape terms change nothing."""
    cal = ProjectionCalibration(0.007, 0.9, -0.001, -0.4, -0.006, 0.004)
    n, w = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    plain = ProjectionCalibration(0.007, 0.9, -0.001)
    tip = np.array([0.5, -0.3, 0.7])
    assert np.allclose(cal.project(tip, 1, DELTA_REF_M + 0.002, n, w, DELTA_Z_REF_M, RHO_REF_RAD),
                       plain.project(tip, 1, DELTA_REF_M + 0.002, n, w))
