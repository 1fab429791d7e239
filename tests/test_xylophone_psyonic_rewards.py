"""Eq. 3-8 of "Learning Tone", one test per term, on constructed audio of known strikes."""

from __future__ import annotations

import numpy as np
import pytest

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.percepts import dtw_accumulated, log_filterbank
from musician_xylophone_psyonic.rewards import Reference, RewardFunction

SR = 44100
N = 2 * SR
RATIOS = (1.0, 2.70, 4.38)
DECAYS = (1.7, 28.0, 8.5)  # 1/s: the recorded bar's (calibration.json)


def strike(onset_s: float, peak: float, extra_decay: float = 0.0) -> np.ndarray:
    """A struck B6 bar: decaying partials starting at ``onset_s`` with the given peak."""
    t = np.arange(N) / SR - onset_s
    y = np.zeros(N)
    on = t >= 0
    for ratio, sigma in zip(RATIOS, DECAYS):
        y[on] += np.exp(-(sigma + extra_decay) * t[on]) * np.sin(2 * np.pi * 1989.0 * ratio * t[on])
    return y * peak / np.max(np.abs(y))


def noise(level_db: float = -60.0, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal(N) * 10 ** (level_db / 20)


def rewards_for(reference: np.ndarray, **overrides) -> RewardFunction:
    config = XylophoneConfig(**overrides)
    return RewardFunction(config, Reference.from_audio(reference, SR, config), SR)


REF = strike(0.5, 0.6) + noise()


def test_eq3_step_reward_in_and_out_of_the_window_and_between_strikes():
    rewards = rewards_for(REF)
    period = SR // 30
    # a strike 0.05 s after the reference's: inside W (0.1 s), beta = 1 - 0.5 * 0.05 / 0.1
    step = int((0.5 + 0.05) / (1 / 30))
    start_s = step / 30
    segment = strike(0.5 + 0.05, 0.6)[step * period:(step + 1) * period]
    reward, _ = rewards.step_reward(step, segment, 0.0, start_s)
    t_rec = start_s + np.argmax(np.abs(segment)) / SR
    assert reward == pytest.approx(5 * (1 - 0.5 * abs(t_rec - rewards.reference.strikes.times_s[0])
                                        / 0.1))
    assert 2.5 < reward < 5.0
    # the same strike 0.5 s early: outside W
    early = int(0.0 / (1 / 30))
    segment = strike(0.0, 0.6)[early * period:(early + 1) * period]
    assert rewards.step_reward(early, segment, 0.0, 0.0)[0] == -1.0
    # no strike: minus the difference of the mean absolute amplitudes
    quiet = np.full(period, 0.01)
    expected = -abs(0.01 - rewards.reference.step_mean_abs[3])
    assert rewards.step_reward(3, quiet, 0.0, 0.1)[0] == pytest.approx(expected)


def test_eq4_movement_is_the_commanded_joint_movement_in_table_units():
    from musician_xylophone_psyonic.env import XylophoneEnv

    assert RewardFunction.movement(np.array([-5.0, 3.75]), np.array([15.0, 0.0])) == \
        pytest.approx(-(20.0 + 3.75))
    env = XylophoneEnv("thumb_wrist", config=XylophoneConfig(thumb_noise_deg=0.0))
    env.reset(seed=0)
    _, _, _, _, info = env.step((0, 6))  # thumb -20 deg, wrist +0.075 rad
    assert info["terms"]["movement"] == pytest.approx(-(20.0 + 7.5), abs=1e-6)
    _, _, _, _, info = env.step((2, 3))  # no move, no movement
    assert info["terms"]["movement"] == 0.0
    env.close()


def test_eq5_amplitude_relative_peak_error():
    rewards = rewards_for(REF)
    for peak in (0.6, 0.45, 0.3):
        terms, heard = rewards.end_terms(strike(0.5, peak) + noise(seed=1))
        assert len(heard) == 1
        assert terms["amplitude"] == pytest.approx(1 - abs(peak - 0.6) / 0.6, abs=0.02)
    assert rewards.end_terms(noise(seed=2))[0]["amplitude"] == 0.0  # a missing strike counts 1


def test_eq6_timing_never_goes_flat_and_a_miss_costs_the_most():
    rewards = rewards_for(strike(0.2, 0.6) + noise())
    values = []
    for delay_s in (0.0, 0.2, 0.6, 1.0, 1.2):
        terms, heard = rewards.end_terms(strike(0.2 + delay_s, 0.6) + noise(seed=3))
        assert len(heard) == 1
        assert terms["timing"] == pytest.approx(1 - delay_s / 0.5, abs=0.05)
        values.append(terms["timing"])
    assert np.all(np.diff(values) < -0.3)  # still falling at 1.2 s: no cap
    missing = rewards.end_terms(noise(seed=4))[0]["timing"]
    assert missing == pytest.approx(1 - 2.0 / 0.5) and missing < min(values)
    # the paper's printed normaliser (2 s)
    printed = rewards_for(strike(0.2, 0.6) + noise(), timing_scale_s=2.0)
    assert printed.end_terms(strike(0.6, 0.6) + noise(seed=3))[0]["timing"] == \
        pytest.approx(0.8, abs=0.02)


def test_eq7_shape_discriminates_as_the_authors_normalisation_does():
    rewards = rewards_for(REF)
    same = rewards.end_terms(REF)[0]["shape"]
    lifted = rewards.end_terms(strike(0.5, 0.6) + noise(seed=5))[0]["shape"]
    pressed = rewards.end_terms(strike(0.5, 0.6, extra_decay=30.0) + noise(seed=5))[0]["shape"]
    silence = rewards.end_terms(noise(seed=5))[0]["shape"]
    assert same == pytest.approx(0.0, abs=1e-6)
    assert same > lifted > pressed > silence >= -20.0
    # the authors' scale (DTW cost / 1000): a pressed strike costs about a point more than a
    # lifted one, and silence a few points more than a strike (issue 16: ~1.0 and ~2.9)
    assert 0.5 < lifted - pressed < 4.0
    assert 1.5 < lifted - silence < 8.0


def test_eq8_hitting_times_counts_strikes_and_is_capped():
    rewards = rewards_for(REF)
    assert rewards.end_terms(strike(0.5, 0.6) + noise())[0]["times"] == 0.0
    two = strike(0.3, 0.6) + strike(1.0, 0.6)
    assert rewards.end_terms(two + noise())[0]["times"] == -1.0
    assert rewards.end_terms(noise())[0]["times"] == -1.0
    dense = rewards_for(REF, onset_wait_s=0.03)
    many = sum(strike(0.05 + 0.07 * k, 0.5, extra_decay=60.0) for k in range(26))
    terms, heard = dense.end_terms(many / np.max(np.abs(many)) * 0.6)
    assert len(heard) >= 22 and terms["times"] == -20.0


def test_authors_filterbank_and_exact_dtw():
    import logging

    from python_speech_features import logfbank

    y = strike(0.4, 0.5) + noise()
    logging.disable(logging.WARNING)
    try:
        library = logfbank(y, SR).T
    finally:
        logging.disable(logging.NOTSET)
    assert np.allclose(log_filterbank(y, SR), library, atol=1e-9)
    rng = np.random.default_rng(0)
    X, Y = rng.standard_normal((3, 9)), rng.standard_normal((3, 6))
    cost = np.sqrt(((X[:, :, None] - Y[:, None, :]) ** 2).sum(0))
    D = np.full((10, 7), np.inf)
    D[0, 0] = 0.0
    for i in range(1, 10):
        for j in range(1, 7):
            D[i, j] = cost[i - 1, j - 1] + min(D[i - 1, j], D[i, j - 1], D[i - 1, j - 1])
    assert dtw_accumulated(X, Y) == pytest.approx(D[9, 6])
