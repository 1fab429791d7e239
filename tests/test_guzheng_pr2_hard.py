"""guzheng_pr2 made as hard as the PR2's problem: a physical valid-set boundary, a binding force
limit, the projection calibration learnt from the robot's own onsets, AVPE against random."""

from __future__ import annotations

import numpy as np
import pytest

from musician_guzheng_pr2.calibration import DELTA_REF_M, ProjectionCalibration, fit_calibration
from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.strings import measured_strings
from conftest import one_string_guzheng_world


def _frames(strings):
    out = {}
    for i, s in strings:
        u = s.direction
        n = s.lateral
        out[i] = (s.head_m, u, n, np.cross(u, n))
    return out


@pytest.mark.parametrize("a_true, b_true, c_true", [(0.011, 0.7, 0.0015), (0.004, 1.2, -0.002)])
def test_calibration_recovers_an_injected_offset(a_true, b_true, c_true):
    """Onsets made with a known release offset (not the nominal one) and 1 mm scatter: the
    procedure finds the offset, and the calibrated inward and outward onsets share one line."""
    rng = np.random.default_rng(3)
    strings = list(enumerate(measured_strings()))[8:14]
    frames = _frames(strings)
    samples, truth = [], []
    for i, s in strings:
        head, u, n, w = frames[i]
        lateral0, slope = rng.normal(0, 0.003), rng.normal(0, 0.005)
        for k in range(16):
            t = rng.uniform(0.05, 0.95) * s.length_m
            direction = 1 if k % 2 else -1
            dy = DELTA_REF_M + rng.choice([-0.0015, 0.0, 0.0, 0.0015, 0.003])
            on_string = head + t * u + (lateral0 + slope * t) * n
            tip = (on_string + direction * (a_true + b_true * (dy - DELTA_REF_M)) * n
                   + direction * c_true * w + rng.normal(0, 0.001, 3))
            samples.append((i, direction, dy, tip))
            truth.append(on_string)
    cal = fit_calibration(samples, frames)
    assert abs(cal.a_m - a_true) < 0.0005
    assert abs(cal.c_m - c_true) < 0.0005
    assert abs(cal.b - b_true) < 0.3
    errors = [np.linalg.norm(cal.project(tip, d, dy, frames[i][2], frames[i][3]) - p)
              for (i, d, dy, tip), p in zip(samples, truth)]
    nominal = ProjectionCalibration()
    before = [np.linalg.norm(nominal.project(tip, d, dy, frames[i][2], frames[i][3]) - p)
              for (i, d, dy, tip), p in zip(samples, truth)]
    assert np.mean(errors) < 0.0025 < np.mean(before) or np.mean(errors) < 0.5 * np.mean(before)


def test_calibration_is_nominal_without_data():
    cal = fit_calibration([], {})
    assert cal == ProjectionCalibration()


@pytest.fixture(scope="module")
def robot_world():
    config, world, truth = one_string_guzheng_world()
    yield world, truth
    world.close()


def _released(robot_world, eta, dy, dz, rho, direction=1):
    from musician_guzheng_pr2.robot import PluckCommand

    world, truth = robot_world
    cmd = PluckCommand(12, direction, eta, dy, dz, rho).array()
    world.reset(seed=5)
    world.perform([(0.0, cmd)], duration_s=world.actuator.command_duration_s(cmd) + 0.05)
    return {int(e.element): e.strength for e in truth.last.excitations}, truth.last.max_contact_force_n


def test_the_valid_set_has_physical_boundaries(robot_world):
    """Through the simulated contacts: a moderate pluck releases only F#4; a deep one presses
    F#4 into its neighbour (and exceeds the force limit): inwards both strings are released;
    outwards, since the blade's sprung mount (session 8), the two strings stay jammed under the
    blade at the path's end (29.5 mm on the finger's spring, 14.2 N; before, both were released at
    13.3 N); a deep, flat waypoint stalls under the string; a steep one slips over it early, with
    less deflection."""
    limit = robot_world[0].actuator.config.max_string_force_n
    for direction in (1, -1):
        normal, force = _released(robot_world, 0.5, 0.008, -0.002, 0.9, direction)
        assert set(normal) == {66} and force < limit, (direction, normal, force)
        deep, deep_force = _released(robot_world, 0.5, 0.04, -0.004, 0.6, direction)
        if direction > 0:
            assert len(deep) >= 2 and 66 in deep, (direction, deep)  # the neighbour was touched
        else:
            assert set(deep) != {66}, (direction, deep)  # not a valid pluck of F#4 alone
        assert deep_force > limit
    stall, _ = _released(robot_world, 0.5, 0.004, -0.008, 0.25)
    assert 66 not in stall, stall
    flat = [_released(robot_world, eta, 0.012, -0.002, 0.6, d)[0].get(66, 0.0)
            for eta in (0.3, 0.6) for d in (1, -1)]
    steep = [_released(robot_world, eta, 0.012, -0.002, 1.4, d)[0].get(66, 0.0)
             for eta in (0.3, 0.6) for d in (1, -1)]
    assert np.mean(steep) < 0.85 * np.mean(flat), (flat, steep)


FIG7_SMALL = {"strings": ["fis4"], "focus_strings": ["fis4"], "geometry_valid_plucks": 12,
              "geometry_max_plucks": 40, "avpe_plucks": 1, "focus_plucks": 40, "baseline_plucks": 40,
              "test_plucks": 10, "truth_grid": [5, 6], "target_levels": 1, "mc_candidates": 150}
"""Fig. 7 on one string: AVPE and the run's own random stage from the same geometry data."""


@pytest.fixture(scope="module")
def fig7_runs(tmp_path_factory):
    """Metrics of the small Fig. 7 configuration for seeds 0, 1, 2 (one run each)."""
    from musician.config import build_config
    from musician.registry import PluginRegistry
    from musician.runner import run_pipeline

    registry = PluginRegistry()
    info = registry.get("guzheng_pr2")
    out = []
    for seed in (0, 1, 2):
        config = build_config(GuzhengConfig, FIG7_SMALL)
        result = run_pipeline(registry, info, config, seed=seed,
                              workdir=tmp_path_factory.mktemp(f"fig7_{seed}"))
        try:
            out.append(dict(result.metrics))
        finally:
            result.components.close()
    return out


def test_avpe_stays_safe_where_random_plucks_do_not(fig7_runs):
    """Over three seeds AVPE's own plucks never exceed the safe string force while the random
    plucks of the same runs do, and the true valid set is far from trivial."""
    for m in fig7_runs:
        assert m["safety_violations"] == 0, m
        assert m["random_safety_violations"] > 0, m
        assert 0.2 <= m["true_valid_fraction"] <= 0.75, m


def test_avpe_beats_random_over_seeds(fig7_runs):
    """Fig. 7: after the same plucks AVPE's valid set is closer to the truth than random's. This was
    a strict xfail up to session 6 (mean 0.431 against 0.472 over seeds 0-2); it passes at 8391712
    (the link compliance, and V's latent prior variance 0.25: learner.VALIDITY_SIGNAL_VAR): 0.438
    against 0.368 (seeds 0-2: 0.475/0.406, 0.507/0.479, 0.333/0.219). On the default config,
    verify s7 shows AVPE above the random learner at 70 plucks (+0.094, p = 0.031) but not
    clearly above its own random stage (+0.082, p = 0.16; seeds 0 and 1 below it). Session 8's
    physics (the blade's sprung mount) made it a strict xfail again (0.560 against 0.571); since
    session 21's geometry-stage defaults (``calibration_release_slide``, ``geometry_model_deoffset``)
    it passes: 0.629 against 0.471 (seeds 0-2: 0.581/0.388, 0.638/0.464, 0.667/0.562)."""
    avpe = [m["iou_final"] for m in fig7_runs]
    random = [m["iou_final_random"] for m in fig7_runs]
    assert np.mean(avpe) > np.mean(random), (avpe, random)
