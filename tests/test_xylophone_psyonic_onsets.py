"""Strikes at their continuous contact time (config ``subsample_onsets``, session 20)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from musician.modal import subsample_onset
from musician_xylophone_psyonic.audio import BarModes, render
from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.env import XylophoneEnv

SR = 44100
HOLD = (2, 3)
STRIKE = [HOLD, HOLD, HOLD, (0, 3), (0, 3), (5, 3), (5, 3)]


def test_subsample_onset_gives_the_first_sample_after_the_onset_and_its_delay():
    assert subsample_onset(0.5, SR) == (22050, 0.0)
    start, delay = subsample_onset(100.25 / SR, SR)
    assert start == 101 and delay == pytest.approx(0.75)
    start, delay = subsample_onset(100.25 / SR, SR, first_sample=90)
    assert start == 11 and delay == pytest.approx(0.75)


def modes() -> BarModes:
    cfg = XylophoneConfig()
    return BarModes(cfg.bar_notes, cfg.tuning_a4_hz, cfg.mallet_modulus_pa)


def continuous(m: BarModes, note: int, speed: float, onset_s: float, n: int) -> np.ndarray:
    """The impact's partials sampled at their exact times (zero before the onset)."""
    i = m.index[note]
    t = np.arange(n) / SR - onset_s
    amp, sigma, f = m.amplitudes(note, speed), m.decay_per_s[i], m.freqs_hz[i]
    ring = (amp[:, None] * np.exp(-sigma[:, None] * t) * np.sin(2 * np.pi * f[:, None] * t)).sum(0)
    return np.where(t >= 0, ring, 0.0)


@pytest.mark.parametrize("onset_s", [0.03321, 1469.6 / SR, 0.1000113])
def test_an_impact_between_samples_sounds_as_the_continuous_strike_sampled(onset_s):
    m = modes()
    y = render(m, [(onset_s, 95, 2.6)], [], 0.2, SR, 0.0, subsample_onsets=True)
    assert np.max(np.abs(y - continuous(m, 95, 2.6, onset_s, len(y)))) < 1e-9
    # the old synthesiser starts on the nearest whole sample at zero phase instead
    old = render(m, [(onset_s, 95, 2.6)], [], 0.2, SR, 0.0)
    assert np.max(np.abs(old - continuous(m, 95, 2.6, onset_s, len(y)))) > 0.05


def test_b6_is_not_softer_than_the_other_bars_at_every_phase_alike():
    """Over onsets spread across one physics step, B6's mean sampled peak is within 4 % of every
    other bar's (the whole-sample synthesiser always puts B6 4-6 % below C6, G6 and C7)."""
    m = modes()
    onsets = 0.1 + np.random.default_rng(0).uniform(0, 1 / 600, 40)

    def peak(note: int, sub: bool) -> float:
        return float(np.mean([np.max(np.abs(render(m, [(t, note, 2.6)], [], 0.2, SR, 0.0,
                                                   subsample_onsets=sub))) for t in onsets]))

    b6 = peak(95, True)
    for note in (84, 91, 96):
        assert abs(peak(note, True) / b6 - 1) < 0.035
        assert peak(note, False) / peak(95, False) - 1 > 0.045


def impacts(subsample: bool) -> list[tuple[float, int, float]]:
    cfg = dataclasses.replace(XylophoneConfig(), subsample_onsets=subsample)
    env = XylophoneEnv("thumb_wrist", config=cfg)
    out = []
    for seed in range(3):
        env.reset(seed=seed)
        done, k = False, 0
        while not done:
            _, _, done, _, _ = env.step(STRIKE[k] if k < len(STRIKE) else HOLD)
            k += 1
        out += list(env.instrument.tracker.impacts)
    env.close()
    return out


def test_contacts_start_within_the_physics_step_not_on_its_grid():
    old, new = impacts(False), impacts(True)
    assert len(old) == len(new) >= 3
    dt = XylophoneConfig().timestep_s
    grid = [abs(t / dt - round(t / dt)) for t, _, _ in new]
    assert max(grid) > 0.05  # off the 600 Hz grid
    for (t_old, note_old, v_old), (t_new, note_new, v_new) in zip(old, new):
        assert note_old == note_new and v_old == pytest.approx(v_new)
        assert 0.0 <= t_new - t_old <= dt + 1e-12  # later than the step's start, within the step
