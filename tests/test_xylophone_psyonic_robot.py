"""The simulated hand against the real robot's recordings, and the real hand's uncertainty."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import soundfile

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.env import XylophoneEnv
from musician_xylophone_psyonic.robot_sound import (ROBOT_CALIBRATION_FILE, is_silent,
                                                    measure_recording, split_decays)

ROBOT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "xylophone_psyonic" / "robot"
HOLD = (2, 3)
LIFTED = [HOLD, HOLD, HOLD, (0, 3), (0, 3), (5, 3), (5, 3)]
PRESSED = [HOLD, HOLD, HOLD, (0, 3), (0, 3), (0, 3)]


def episode(env: XylophoneEnv, actions, seed: int) -> tuple[np.ndarray, dict]:
    env.reset(seed=seed)
    done, k, info = False, 0, {}
    while not done:
        _, _, done, _, info = env.step(actions[k] if k < len(actions) else HOLD)
        k += 1
    return env.episode_audio(), info


@pytest.fixture(scope="module")
def real() -> list[dict]:
    if not ROBOT.is_dir():
        pytest.skip("../shared/data/xylophone_psyonic/robot is not here")
    out = []
    for path in sorted(ROBOT.glob("ref/*.wav")) + sorted(ROBOT.glob("training_*/*.wav")):
        y = soundfile.read(path, always_2d=True)[0][:, 0]
        if not is_silent(y):
            out.append(measure_recording(y, 44100))
    return out


def test_the_fit_is_the_plugins_default_and_read_from_the_recordings(real):
    cal = json.loads(ROBOT_CALIBRATION_FILE.read_text())
    defaults = XylophoneConfig()
    for name, value in cal["fit"].items():
        assert getattr(defaults, name) == pytest.approx(value), name
    # the measured figures are those of the recordings, not stored numbers re-read
    floors = [m["floor_db"] for m in real]
    assert len(real) == 33  # 35 recordings, two of digital silence
    assert np.median(floors) == pytest.approx(cal["measured"]["floor_db_median"], abs=0.01)
    peaks = [p for m in real for p in m["strike_peaks"]]
    assert max(peaks) == pytest.approx(cal["measured"]["peak_range"][1], abs=1e-6)
    lifted, resting = split_decays([m["decay_per_s"] for m in real])
    assert np.median(lifted) < 2.0 < 5.0 < np.median(resting)


def test_simulated_strikes_match_the_real_robot(real):
    env = XylophoneEnv("thumb_wrist")
    lifted, pressed = [], []
    for seed in range(4):
        y, _ = episode(env, LIFTED, seed)
        lifted.append(measure_recording(y, 44100))
        y, _ = episode(env, PRESSED, seed)
        pressed.append(measure_recording(y, 44100))
    env.close()
    sim_floor = np.median([m["floor_db"] for m in lifted + pressed])
    assert abs(sim_floor - np.median([m["floor_db"] for m in real])) <= 3.0
    real_lifted, real_resting = split_decays([m["decay_per_s"] for m in real])
    sim_lifted = np.median([m["decay_per_s"] for m in lifted if m["decay_per_s"]])
    sim_pressed = np.median([m["decay_per_s"] for m in pressed if m["decay_per_s"]])
    assert sim_lifted == pytest.approx(np.median(real_lifted), rel=0.3)
    assert sim_pressed > 4 * sim_lifted and sim_pressed == pytest.approx(np.median(real_resting),
                                                                         rel=0.6)
    peaks = [p for m in lifted for p in m["strike_peaks"]]
    real_peaks = [p for m in real for p in m["strike_peaks"]]
    assert min(real_peaks) < min(peaks) and max(peaks) <= max(real_peaks) + 0.1


def test_the_thumb_problem_a_strike_near_the_threshold_is_uncertain():
    env = XylophoneEnv("thumb_wrist")
    near = [HOLD, HOLD, (0, 3), (1, 3), (5, 3), (5, 3)]  # -20 then -10 deg
    counts = [len(episode(env, near, seed)[1]["strikes"]["times_s"]) for seed in range(10)]
    assert 0 < sum(c > 0 for c in counts) < 10, counts  # sometimes it strikes, sometimes not
    firm = [len(episode(env, LIFTED, seed)[1]["strikes"]["times_s"]) for seed in range(6)]
    assert firm == [1] * 6
    # without the trial-to-trial threshold the same move is decided by the seed's noise alone
    fixed = XylophoneEnv("thumb_wrist", config=XylophoneConfig(strike_threshold_sd_deg=0.0,
                                                               mallet_slip_sd_deg=0.0))
    fixed_counts = [len(episode(fixed, near, seed)[1]["strikes"]["times_s"]) for seed in range(10)]
    fixed.close()
    assert fixed_counts != counts
    env.close()


def test_servo_latency_encoder_noise_and_seeding():
    config = XylophoneConfig()
    env = XylophoneEnv("thumb_wrist", config=config)
    early = XylophoneEnv("thumb_wrist", config=dataclasses.replace(
        config, servo_latency_s=0.0, servo_latency_jitter_s=0.0))
    late_t = [episode(env, LIFTED, s)[1]["strikes"]["times_s"][0] for s in range(3)]
    early_t = [episode(early, LIFTED, s)[1]["strikes"]["times_s"][0] for s in range(3)]
    assert np.mean(late_t) - np.mean(early_t) == pytest.approx(config.servo_latency_s, abs=0.03)
    early.close()
    # the encoders are noisy: the same state reads differently, seeded
    obs = [env.reset(seed=s)[0] for s in (1, 2, 1)]
    assert not np.array_equal(obs[0], obs[1]) and np.array_equal(obs[0], obs[2])
    assert abs(obs[0][0] - obs[1][0]) < np.deg2rad(3 * config.encoder_noise_deg) * 3
    a, _ = episode(env, LIFTED, 7)
    b, _ = episode(env, LIFTED, 7)
    assert np.array_equal(a, b)
    env.close()
