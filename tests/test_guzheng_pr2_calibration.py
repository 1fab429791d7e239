"""guzheng_pr2: the projection calibration learns how the release point moves with the waypoint."""

from __future__ import annotations

import numpy as np
import pytest

from musician_guzheng_pr2 import calibration
from musician_guzheng_pr2.calibration import (DELTA_REF_M, DELTA_Z_REF_M, FORCE_REF_N, RHO_REF_RAD,
                                              ProjectionCalibration, fit_calibration)
from musician_guzheng_pr2.strings import measured_strings


def _onsets(truth: ProjectionCalibration, rng: np.random.Generator, draw_waypoint_and_force,
            first: int = 8, n_strings: int = 6, per_string: int = 40, scatter_m: float = 0.001):
    """``per_string`` onsets on each of ``n_strings`` strings from string ``first`` (default 40
    on six) released with ``truth``'s offset, ``scatter_m`` scatter per axis (default 1 mm):
    ``(frames, samples (string, direction, delta_y, tip, delta_z, rho, force), points on the
    strings)``; ``draw_waypoint_and_force()`` gives each pluck's ``(delta_z m, rho rad, force N)``."""
    strings = list(enumerate(measured_strings()))[first:first + n_strings]
    frames = {i: (s.head_m, s.direction, s.lateral, np.cross(s.direction, s.lateral)) for i, s in strings}
    samples, on = [], []
    for i, s in strings:
        head, u, n, w = frames[i]
        lateral0, slope = rng.normal(0, 0.003), rng.normal(0, 0.005)
        for k in range(per_string):
            t = rng.uniform(0.05, 0.95) * s.length_m
            direction = 1 if k % 2 else -1
            dy = rng.uniform(-0.002, 0.02)
            dz, rho, force = draw_waypoint_and_force()
            point = head + t * u + (lateral0 + slope * t) * n
            tip = point + truth.offset(direction, dy, n, w, dz, rho, force) + rng.normal(0, scatter_m, 3)
            samples.append((i, direction, dy, tip, dz, rho, force))
            on.append(point)
    return frames, samples, on


def test_calibration_learns_the_release_shift_with_waypoint_height_and_angle():
    """Onsets whose release point moves with delta_z and rho (as AVPE's varied plucks do), 1 mm
    scatter: the fitted shape terms bring the projected onsets back onto their strings, where the
    calibration without them (fitted as if every pluck had the geometry stage's waypoint) leaves
    more than half as much again."""
    rng = np.random.default_rng(4)
    truth = ProjectionCalibration(0.007, 0.9, -0.001, -0.4, -0.006, 0.004)
    frames, samples, on = _onsets(truth, rng, lambda: (rng.uniform(-0.008, 0.001),
                                                       rng.uniform(0.2, 1.4), FORCE_REF_N))
    samples = [s[:6] for s in samples]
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


def test_calibration_learns_how_far_past_the_string_the_finger_force_puts_the_tip():
    """Onsets whose sensed tip lies further past the string the harder the finger pressed (the
    compliant finger lags the arm, the string deflects before it slips off: 1.5 mm/N on dev seed
    12), 1 mm scatter, forces of 0.3-6 N as AVPE's plucks sense them: the fitted force term is
    recovered and brings the projected onsets back onto their strings, where the calibration
    blind to the force (every onset at the reference force) leaves 1.5 times the error or more
    (measured 2.7 mm against 1.6)."""
    rng = np.random.default_rng(5)
    truth = ProjectionCalibration(0.007, 0.9, -0.001, h_m_per_n=0.0015)
    frames, samples, on = _onsets(truth, rng, lambda: (DELTA_Z_REF_M, RHO_REF_RAD,
                                                       rng.uniform(0.3, 6.0)))
    cal = fit_calibration(samples, frames)
    assert abs(cal.h_m_per_n - truth.h_m_per_n) < 0.0003, cal
    blind = fit_calibration([s[:6] for s in samples], frames)
    assert blind.h_m_per_n == 0.0
    err = [np.linalg.norm(cal.project(tip, d, dy, frames[i][2], frames[i][3], dz, rho, f) - p)
           for (i, d, dy, tip, dz, rho, f), p in zip(samples, on)]
    err_blind = [np.linalg.norm(blind.project(tip, d, dy, frames[i][2], frames[i][3], dz, rho,
                                              FORCE_REF_N) - p)
                 for (i, d, dy, tip, dz, rho, f), p in zip(samples, on)]
    assert np.mean(err) < 0.0018 and np.mean(err_blind) > 1.5 * np.mean(err), (np.mean(err), np.mean(err_blind))


def _avpe_like(rng: np.random.Generator):
    """A draw of ``(delta_z m, rho rad, force N)`` as AVPE's plucks of the small configuration
    sense them (seed 0: forces 2.3 +- 1.1 N, 0.45-5.6 N)."""
    return (rng.uniform(-0.008, 0.001), rng.uniform(0.2, 1.4),
            float(np.clip(rng.normal(2.3, 1.1), 0.3, 6.0)))


def test_the_force_term_waits_until_the_onsets_determine_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """The guard on ``h`` (calibration.FORCE_SE_MAX_M_PER_N): onsets offset by 1.5 mm/N of
    sensed force, 2 mm scatter per axis. As in the small configuration of the tests (two
    strings, 11 own valid onsets each; unguarded it fitted about 2 mm/N there and the
    cross-instrument melody fell to 0.778) the onsets do not determine ``h`` (standard error
    0.46 mm/N): it stays 0 and the calibration is exactly the one fitted without the forces.
    With 13 strings of 20 onsets (as the geometry stage's 200 valid onsets, with AVPE's varied
    waypoints; 0.12 mm/N) ``h`` is fitted and recovered."""
    from musician_guzheng_pr2.calibration import force_term_se

    truth = ProjectionCalibration(0.007, 0.9, -0.001, h_m_per_n=0.0015)
    rng = np.random.default_rng(7)
    frames, samples, _ = _onsets(truth, rng, lambda: _avpe_like(rng), first=12, n_strings=2,
                                 per_string=11, scatter_m=0.002)
    small = fit_calibration(samples, frames)
    assert small.h_m_per_n == 0.0, small
    assert small == fit_calibration([s[:6] for s in samples], frames)
    with monkeypatch.context() as m:  # the guard is what keeps h at 0 here: without it h is fitted
        m.setattr(calibration, "FORCE_SE_MAX_M_PER_N", float("inf"))
        assert fit_calibration(samples, frames).h_m_per_n > 0.0008
    rng = np.random.default_rng(8)
    frames, samples, _ = _onsets(truth, rng, lambda: _avpe_like(rng), first=8, n_strings=13,
                                 per_string=20, scatter_m=0.002)
    large = fit_calibration(samples, frames)
    assert abs(large.h_m_per_n - truth.h_m_per_n) < 0.0005, large
    # the standard error the guard reads: none without a spread of forces, small with many onsets
    A = np.c_[np.ones((30, 1)), np.linspace(0, 1, 30), np.full(30, 2.0)]
    assert force_term_se(A, np.zeros(30)) == float("inf")
    A[:, -1] = 0.0  # every onset at the reference force (logged without one): no force column
    assert force_term_se(A, np.zeros(30)) == float("inf")


def test_the_avpe_fit_learns_the_second_order_release_shift_and_the_height_terms():
    """Onsets released with a second-order dependence on the waypoint (lateral) and a height
    that moves with it (as AVPE's varied plucks have, session 15): the AVPE stage's fit
    (``waypoint_terms=True``) recovers the injected terms and brings the projections back onto
    their strings; the fit without them (the geometry stage's) leaves a third more error."""
    rng = np.random.default_rng(7)
    truth = ProjectionCalibration(0.007, 0.9, -0.001, -0.4, -0.006, 0.004,
                                  lateral2_m=(0.001, -0.002, -0.002, 0.0015, 0.002),
                                  height_m=(0.001, 0.0, -0.0005, 0.0))
    frames, samples, on = _onsets(truth, rng, lambda: (rng.uniform(-0.008, 0.001),
                                                       rng.uniform(0.2, 1.4), FORCE_REF_N))
    samples = [s[:6] for s in samples]
    avpe = fit_calibration(samples, frames, waypoint_terms=True)
    assert np.allclose(avpe.lateral2_m, truth.lateral2_m, atol=0.0008), avpe
    assert np.allclose(avpe.height_m[:3], truth.height_m[:3], atol=0.0005), avpe
    plain = fit_calibration(samples, frames)
    assert plain.lateral2_m == (0.0,) * 5 and plain.height_m == (0.0,) * 4

    def error(cal):
        return np.mean([np.linalg.norm(cal.project(tip, d, dy, frames[i][2], frames[i][3], dz, rho) - p)
                        for (i, d, dy, tip, dz, rho), p in zip(samples, on)])

    assert error(avpe) < 0.0018 and error(plain) > 1.3 * error(avpe), (error(avpe), error(plain))


def test_the_waypoint_terms_leave_the_geometry_waypoint_alone():
    """The second-order and height terms vanish at the geometry stage's waypoint, and a fit
    without them is the calibration of main's fit, term for term."""
    cal = ProjectionCalibration(0.007, 0.9, -0.001, lateral2_m=(0.001, -0.002, -0.002, 0.0015, 0.002),
                                height_m=(0.001, 0.002, -0.0005, 0.0))
    plain = ProjectionCalibration(0.007, 0.9, -0.001)
    n, w, tip = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([0.5, -0.3, 0.7])
    assert np.allclose(cal.project(tip, -1, DELTA_REF_M, n, w, DELTA_Z_REF_M, RHO_REF_RAD),
                       plain.project(tip, -1, DELTA_REF_M, n, w))
    assert not np.allclose(cal.project(tip, -1, 0.02, n, w, -0.006, 1.3),
                           plain.project(tip, -1, 0.02, n, w, -0.006, 1.3))


def test_the_waypoint_terms_wait_for_enough_of_avpes_onsets():
    """With fewer than ``WAYPOINT_MIN_ONSETS`` onsets of AVPE's varied waypoint angle (the small
    configuration has at most 16) the AVPE fit is exactly the one without the new terms."""
    rng = np.random.default_rng(8)
    truth = ProjectionCalibration(0.007, 0.9, -0.001, lateral2_m=(0.001, -0.002, -0.002, 0.0015, 0.002))
    frames, samples, _ = _onsets(truth, rng, lambda: (rng.uniform(-0.008, 0.001), rng.uniform(0.2, 1.4),
                                                      FORCE_REF_N), n_strings=2, per_string=8)
    samples = [s[:6] for s in samples]
    assert len(samples) < calibration.WAYPOINT_MIN_ONSETS
    assert fit_calibration(samples, frames, waypoint_terms=True) == fit_calibration(samples, frames)



def test_the_waypoint_terms_wait_for_avpes_onsets_whatever_the_geometry_stages_angle():
    """The geometry stage plucks at the config's ``rho_rad``: with ``--set rho_rad=0.8`` its many
    onsets (none of AVPE's) are not AVPE's varied angles, so the AVPE fit stays the one without the
    new terms (it counted every onset away from 0.9 as AVPE's, and fitted the nine terms from the
    geometry stage alone)."""
    rng = np.random.default_rng(9)
    truth = ProjectionCalibration(0.007, 0.9, -0.001)
    frames, samples, _ = _onsets(truth, rng, lambda: (DELTA_Z_REF_M, 0.8, FORCE_REF_N))
    samples = [s[:6] for s in samples]
    assert len(samples) >= calibration.WAYPOINT_MIN_ONSETS
    cal = fit_calibration(samples, frames, waypoint_terms=True, geometry_rho_rad=0.8)
    assert cal == fit_calibration(samples, frames, geometry_rho_rad=0.8)
    assert cal.lateral2_m == (0.0,) * 5 and cal.height_m == (0.0,) * 4

def _late_release_onsets(rng: np.random.Generator, drop_m: float = 0.00165, slope: float = 0.8,
                         jitter_m: float = 0.001, per_string: int = 24):
    """Geometry-stage onsets on six strings whose release is triggered by height, as in the
    simulator: the true tip runs ``drop_m`` lower in one direction (the one-way vertical
    backlash) and ``jitter_m`` up or down per pluck, so the string slips off that much later on
    the rising path: the sensed tip is that much higher and ``slope`` times that much further
    past the string. ``(frames, samples, slopes, points on the strings)``."""
    strings = list(enumerate(measured_strings()))[8:14]
    frames = {i: (s.head_m, s.direction, s.lateral, np.cross(s.direction, s.lateral)) for i, s in strings}
    samples, slopes, on = [], [], []
    for i, s in strings:
        head, u, n, w = frames[i]
        lateral0, height0 = rng.normal(0, 0.003), rng.normal(0, 0.002)
        for k in range(per_string):
            t = rng.uniform(0.05, 0.95) * s.length_m
            direction = 1 if k % 2 else -1
            late = (drop_m if direction < 0 else 0.0) + rng.normal(0, jitter_m)
            point = head + t * u + lateral0 * n + height0 * w
            tip = point + direction * (DELTA_REF_M + slope * late) * n + late * w
            samples.append((i, direction, DELTA_REF_M, tip))
            slopes.append(slope)
            on.append(point)
    return frames, samples, slopes, on


def _lateral_bias_m(cal: ProjectionCalibration, frames, samples, slopes, on) -> tuple[float, float]:
    """Mean signed and mean absolute lateral error (m) of the projected onsets."""
    errors = []
    for (i, d, dy, tip), k, p in zip(samples, slopes, on):
        head, u, n, w = frames[i]
        q = cal.project(tip, d, dy, n, w, slope=k, string=i, head=head, u=u)
        errors.append(float((q - p) @ n))
    return float(np.mean(errors)), float(np.mean(np.abs(errors)))


def test_the_release_slide_removes_the_late_release_bias_of_one_direction():
    """Onsets released later on their rising path in one direction (sensed higher and further
    past the string) shift every string by half that lateral difference under the
    symmetric-release fit (0.8 x 1.65 mm / 2 = 0.66 mm, the same sign on every string: what
    walks the string models at each refit); the release slide, which moves each sensed tip back
    along its own path to its string's height line, leaves under 0.15 mm, and its per-pluck
    lateral scatter is also smaller (the vertical jitter's share of it is removed)."""
    rng = np.random.default_rng(19)
    frames, samples, slopes, on = _late_release_onsets(rng)
    plain = fit_calibration(samples, frames)
    slid = fit_calibration(samples, frames, slopes=slopes)
    bias_plain, scatter_plain = _lateral_bias_m(plain, frames, samples, [None] * len(slopes), on)
    bias_slid, scatter_slid = _lateral_bias_m(slid, frames, samples, slopes, on)
    assert abs(bias_plain) > 0.0005, bias_plain
    assert abs(bias_slid) < 0.00015, bias_slid
    assert scatter_slid < 0.5 * scatter_plain, (scatter_slid, scatter_plain)
    assert dict((s, h0) for s, h0, _ in slid.height_lines).keys() == frames.keys()
    assert plain.height_lines == ()
