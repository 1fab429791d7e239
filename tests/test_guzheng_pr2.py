"""Tests of the guzheng_pr2 plugin ("Pluck and Play"): small configurations, real behaviour."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from musician.types import Audio, Excitation, NoteEvent, Score, Take

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.gp import LoudnessGP, ValidityGP
from musician_guzheng_pr2.instrument import GuzhengInstrument
from musician_guzheng_pr2.percepts import GuzhengPercepts, NoiseFloor, Onset, analyse
from musician_guzheng_pr2.robot import Kinematics, KukaPlectrum, PluckCommand
from musician_guzheng_pr2.strings import displaced_strings, measured_strings
from musician_guzheng_pr2.validation import tactile_plucks, validate

SMALL = {"strings": ["fis4", "a4"], "focus_strings": ["fis4"], "geometry_valid_plucks": 10,
         "geometry_max_plucks": 40, "avpe_plucks": 8, "focus_plucks": 10, "baseline_plucks": 6,
         "test_plucks": 6, "truth_grid": [3, 3], "target_levels": 2, "mc_candidates": 100}


def small_config(**extra) -> GuzhengConfig:
    from musician.config import build_config

    return build_config(GuzhengConfig, {**SMALL, **extra})


TRUTH: dict = {}
"""The ground truth of each test world, by id (a world hides it from its users)."""


@pytest.fixture(scope="module")
def world():
    from musician.world import World
    from musician_backends.pybullet_backend import PybulletBackend

    config = GuzhengConfig()
    instrument, actuator = GuzhengInstrument(config), KukaPlectrum(config)
    from musician.truth import TruthLog

    truth = TruthLog()
    w = World(PybulletBackend(), instrument, actuator, seed=0, timestep_s=config.timestep_s,
              truth=truth)
    TRUTH[id(w)] = truth
    yield w
    w.close()


def test_strings_are_d_major_pentatonic_with_seeded_bridges():
    strings = measured_strings()
    assert len(strings) == 21 and strings[0].midi == 38 and strings[-1].midi == 86
    assert {s.midi % 12 for s in strings} == {2, 4, 6, 9, 11}  # D E F# A B
    a, b = displaced_strings(3, 0.006), displaced_strings(3, 0.006)
    c = displaced_strings(4, 0.006)
    assert all(np.allclose(x.bridge_m, y.bridge_m) for x, y in zip(a, b))
    moved = [np.linalg.norm(x.bridge_m - y.bridge_m) for x, y in zip(a, c)]
    assert np.mean(moved) > 0.002
    same = displaced_strings(3, 0.0)
    assert all(np.allclose(x.bridge_m, y.bridge_m) for x, y in zip(same, strings))


def _pluck(world, string: int, direction: int, eta: float, delta_y: float, seed: int = 1):
    config = world.actuator.config
    cmd = PluckCommand(string, direction, eta, delta_y, config.delta_z_m, config.rho_rad).array()
    world.reset(seed=seed)
    take = world.perform([(0.0, cmd)], duration_s=world.actuator.command_duration_s(cmd) + 0.2)
    return take, TRUTH[id(world)].last


def test_deeper_plucks_deflect_more_in_both_directions_within_the_force_limit(world):
    limit = world.actuator.config.max_string_force_n
    for direction in (1, -1):
        deflections = []
        for dy in (0.002, 0.006, 0.011):
            _, truth = _pluck(world, 12, direction, 0.5, dy)
            fis4 = [e.strength for e in truth.excitations if e.element == 66]
            assert fis4, f"no F#4 release at delta_y={dy} direction={direction}"
            deflections.append(fis4[0])
            assert truth.max_contact_force_n <= limit
        assert deflections[0] < deflections[1] < deflections[2], deflections


def test_path_error_is_direction_dependent_and_unsensed(world):
    import pybullet as p

    kin = Kinematics(world.actuator)
    try:
        gaps = {}
        for direction in (1, -1):
            take, _ = _pluck(world, 12, direction, 0.5, 0.004)
            client = world.backend.native
            uid = world.actuator._uid[client]
            true_tip = np.asarray(p.getLinkState(uid, 9, computeForwardKinematics=True, physicsClientId=client)[4])
            sensed = kin.tip_m(np.array([take.sensors[f"q{j}"][-1] for j in range(7)]))
            gaps[direction] = true_tip - sensed
        assert min(np.linalg.norm(g) for g in gaps.values()) > 0.003  # several mm, unseen by the sensors
        assert np.linalg.norm(gaps[1] - gaps[-1]) > 0.005  # and it depends on the direction
    finally:
        kin.close()


def test_loudness_is_linear_in_deflection_and_notes_are_heard():
    config = GuzhengConfig()
    instrument = GuzhengInstrument(config)
    rng = np.random.default_rng(0)
    noise = NoiseFloor.measure(instrument.sound([], 0.6, rng).samples, 44100, config)
    levels = []
    for q in (0.0005, 0.005):
        audio = instrument.sound([Excitation(0.2, 66, q, None, {"position": 0.4})], 0.6, rng)
        onsets = analyse(audio.samples, 44100, config, noise)
        assert [o.midi for o in onsets] == [66]
        assert abs(onsets[0].time_s - 0.2) < 0.02
        levels.append(onsets[0].loudness_db)
    assert 18.0 < levels[1] - levels[0] < 22.0  # amplitude linear in deflection: x10 = +20 dB
    score = Score(tuple(NoteEvent(0.5 + i, p, 90.0) for i, p in enumerate((38, 62, 86))))
    heard = GuzhengPercepts(config, noise).extract(instrument.render(score, rng))
    assert [n.pitch for n in heard] == [38, 62, 86]
    # a pluck near the end of the string has a weaker fundamental than at the centre (comb filter)
    centre = instrument.sound([Excitation(0.2, 66, 0.002, None, {"position": 0.5})], 0.6, rng)
    edge = instrument.sound([Excitation(0.2, 66, 0.002, None, {"position": 0.05})], 0.6, rng)
    l_centre = analyse(centre.samples, 44100, config, noise)[0].loudness_db
    l_edge = analyse(edge.samples, 44100, config, noise)[0].loudness_db
    assert l_edge < l_centre


def test_pluck_validation_rules():
    pressure = np.r_[np.ones(10), np.linspace(1, 4, 10), [1.0] * 10]
    assert tactile_plucks(pressure, 0.25) == [20]
    clock = np.arange(len(pressure)) * 0.01
    take = Take(Audio(np.zeros(100, np.float32)), {"pressure": pressure, "clock_s": clock}, 100.0)
    t = clock[20] - 0.005
    one = [Onset(t + 0.01, 66, 30.0, 1.0)]
    assert validate(take, one, 66, 0.25, 0.05).valid == 1
    assert validate(take, one, 69, 0.25, 0.05).reason == "wrong note"
    assert validate(take, [], 66, 0.25, 0.05).reason == "no onset"
    late = [Onset(t + 0.2, 66, 30.0, 1.0)]
    assert validate(take, late, 66, 0.25, 0.05).valid == -1
    two = one + [Onset(t + 0.02, 69, 20.0, 1.0)]
    assert validate(take, two, 66, 0.25, 0.05).reason == "several onsets"
    flat = Take(take.audio, {"pressure": np.ones(30), "clock_s": clock}, 100.0)
    assert validate(flat, one, 66, 0.25, 0.05).reason == "no tactile pluck"


def test_incremental_gp_equals_refit_and_validity_probit():
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 1, (60, 2))
    y = np.sin(4 * X[:, 0]) + X[:, 1]
    gp = LoudnessGP(np.array([0.2, 0.3]), 1.0, 0.05)
    for x, v in zip(X, y):
        gp.add(x, v)
    Xs = rng.uniform(0, 1, (20, 2))
    mean_inc, std_inc = gp.predict(Xs)
    gp.refit()
    mean_ref, std_ref = gp.predict(Xs)
    assert np.allclose(mean_inc, mean_ref, atol=1e-8) and np.allclose(std_inc, std_ref, atol=1e-8)
    v = ValidityGP(np.array([0.2, 0.2]), 1.0, 0.5)
    for x in X:
        v.add(x, 1.0 if x[0] < 0.5 else -1.0)
    p = v.validity(np.array([[0.2, 0.5], [0.8, 0.5]]))
    assert p[0] > 0.9 and p[1] < 0.1


def test_fast_gp_matches_a_direct_cholesky_solve_on_random_data():
    """The incremental model (inverse factor grown row by row, blocked candidate product) gives
    the same posterior as a from-scratch Cholesky solve, across a block boundary."""
    from musician_guzheng_pr2.gp import BLOCK_ROWS, IncrementalGP, direct_posterior

    rng = np.random.default_rng(3)
    n = BLOCK_ROWS + 37
    X = rng.uniform(0, 1, (n, 4))
    y = np.sin(5 * X[:, 0]) - X[:, 2] + 0.1 * rng.standard_normal(n)
    Xs = rng.uniform(0, 1, (150, 4))
    scales = np.array([0.25, 0.25, 0.4, 0.4])
    for noise in (0.05, 0.5):
        gp = LoudnessGP(scales, 1.0, noise)
        plain = IncrementalGP(scales, 1.0, noise)
        for x, v in zip(X, y):
            gp.add(x, v)
            plain.add(x, v)
        mean, std = gp.predict(Xs)
        ref_mean, ref_var = direct_posterior(X, (y - y.mean()) / y.std(), Xs, scales, 1.0, noise)
        assert np.max(np.abs(mean - (y.mean() + y.std() * ref_mean))) < 1e-8
        assert np.max(np.abs(std - y.std() * np.sqrt(ref_var))) < 1e-8
        mean, std = plain.predict(Xs)
        ref_mean, ref_var = direct_posterior(X, y, Xs, scales, 1.0, noise)
        assert np.max(np.abs(mean - ref_mean)) < 1e-8 and np.max(np.abs(std - np.sqrt(ref_var))) < 1e-8
        assert np.std(std) > 1e-3  # the candidates' uncertainties differ: the check is not vacuous


def test_joint_interpolation_is_bit_identical_to_np_interp():
    """The controller's one-step interpolation of all joints gives exactly np.interp's values
    (a faster path must not change what a run measures)."""
    from musician_guzheng_pr2.robot import interp_rows

    rng = np.random.default_rng(1)
    for _ in range(200):
        duration = float(rng.uniform(0.1, 0.6))
        times = np.r_[np.arange(0.0, duration, 0.045), duration]
        table = rng.standard_normal((len(times), 7))
        for t in [*rng.uniform(-0.02, duration + 0.02, 4), *times]:
            ref = np.array([np.interp(t, times, table[:, i]) for i in range(7)])
            assert np.array_equal(interp_rows(float(t), times, table), ref)


def test_one_pass_partial_synthesis_is_bit_identical_to_lfilter():
    """The compiled additive synthesis gives exactly what filtering an impulse per partial with
    scipy's lfilter and adding the partials in order gives."""
    from scipy.signal import lfilter

    from musician_guzheng_pr2.synthesis import partial_sum

    rng = np.random.default_rng(2)
    m = 20000
    impulse = np.zeros(m)
    impulse[0] = 1.0
    for count in (1, 7, 30):
        w = rng.uniform(0.01, 2.8, count)
        r = np.exp(-1.0 / (rng.uniform(0.05, 4.0, count) * 44100.0))
        c, a1, a2 = rng.normal(0.0, 0.01, count) * np.sin(w), -2 * r * np.cos(w), r * r
        ref = np.zeros(m)
        for k in range(count):
            ref += lfilter([0.0, c[k]], [1.0, a1[k], a2[k]], impulse)
        assert np.array_equal(partial_sum(c, a1, a2, m), ref)
    assert np.array_equal(partial_sum(np.zeros(0), np.zeros(0), np.zeros(0), 5), np.zeros(5))


def test_small_run_explores_plays_and_is_safe(tmp_path):
    from musician.registry import PluginRegistry
    from musician.runner import run_pipeline

    registry = PluginRegistry()
    info = registry.get("guzheng_pr2")
    result = run_pipeline(registry, info, small_config(), seed=0, workdir=tmp_path / "experience")
    try:
        m = result.metrics
        records = [json.loads(line) for line in (tmp_path / "experience" / "plucks.jsonl").read_text().splitlines()]
        geometry = [r for r in records if r["phase"] == "geometry"]
        assert sum(r["valid"] > 0 for r in geometry) >= 10
        assert {r["phase"] for r in records} >= {"noise", "geometry", "avpe", "focus", "baseline", "test", "target"}
        assert m["safety_violations"] == 0
        assert m["plucks"] == len(records) - 1
        assert 0.0 <= m["iou_final"] <= 1.0
        # the small run's few onsets give 2.5-6 mm over seeds 0-2 (2.47, 2.83, 5.79 mm before the
        # blade's sprung mount of session 8, 5.95, 2.85, 4.51 mm with it); the default run's
        # figure is verify's projection_error claim
        assert m["projection_error_mm"] < 6.5
        # its 22 own valid onsets do not determine the calibration's force term (standard error
        # about 0.45 mm/N > calibration.FORCE_SE_MAX_M_PER_N): it stays 0
        assert result.learner.calibration.h_m_per_n == 0.0, result.learner.calibration
        assert m["note_accuracy"] > 0.8
        assert len(result.performance.audio.samples) > 0
        assert m["melody_note_accuracy"] is not None
    finally:
        result.components.close()


def test_killed_run_resumes_without_losing_plucks(tmp_path):
    out = tmp_path / "run"
    config = tmp_path / "small.json"
    config.write_text(json.dumps(SMALL))
    cmd = [sys.executable, "-m", "musician.cli", "run", "--plugin", "guzheng_pr2", "--config", str(config),
           "--out", str(out), "--quiet"]
    db = out / "experience" / "plucks.jsonl"
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 90
    while time.time() < deadline and (not db.is_file() or len(db.read_text().splitlines()) < 12):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = db.read_text().splitlines()
    assert len(before) >= 12
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    after = db.read_text().splitlines()
    complete = [line for line in before if line.endswith("}")]
    assert after[:len(complete)] == complete  # nothing lost, nothing rewritten
    assert len(after) > len(before)
    indices = [json.loads(line)["i"] for line in after]
    assert indices == list(range(len(after)))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["plucks"] == len(after) - 1
    # the killed session's takes kept their truth: every pluck record of both sessions has its own
    # take in truth.jsonl, so the random plucks' safety count covers them all (None if one lacked it)
    takes = [json.loads(line)["run_take"] for line in after if "run_take" in line]
    assert len(takes) == len(after) - 1 and len(set(takes)) == len(takes)
    assert max(takes) < len((out / "truth.jsonl").read_text().splitlines())
    assert metrics["random_safety_violations"] is not None and metrics["note_accuracy"] is not None
