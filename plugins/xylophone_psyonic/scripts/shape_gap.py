"""Why PPO loses the shape claim (``ppo_beats_scripted_shape``): a look at a verify run's audio.

For every cell of a ``musician verify`` / ``musician sweep`` output directory (``cells/`` with
``audio/performance.wav`` and ``audio/target.wav``) and every evaluation episode (2 s) this
prints, per learner, mean over seeds and episodes:

* the evaluator's metric ``dtw_shape_distance`` (DTW of log mel / 100, path-length normalised);
* the reward's own shape term, Eq. 7 as trained (``-min(DTW(logfbank) / 1000, 20)``), and the
  correlation of the two over episodes (is the metric measuring what the reward rewards?);
* the strike: its time error and peak against the reference's first strike;
* how the strike rings: level 0.3-0.8 s and 0.8-1.4 s after the strike relative to its first
  100 ms (dB; a mallet left resting on the bar damps it), and the level above 12 kHz after the
  strike (dB re full scale; the bars have little energy there, the servos' noise does).

With ``--contacts`` it also loads each ``ppo`` and ``scripted`` cell's saved model and replays 5
closed-loop episodes (seeds 100-104) to read the simulation's truth: the seconds per episode the
mallet rests on the bar (contact beyond ``rest_after_s``, which damps it) and in contact at all.

Run: ``python plugins/xylophone_psyonic/scripts/shape_gap.py /work/verify/xylophone_psyonic_s4
[--contacts]`` (reads the cells; no training).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def ring_figures(y: np.ndarray, strike_s: float, sr: int) -> tuple[float, float, float]:
    """Decay 0.3-0.8 s and 0.8-1.4 s after ``strike_s`` relative to its first 100 ms (dB), and
    the level above 12 kHz from 0.3 s after the strike to the end (dB re full scale)."""
    from scipy.signal import butter, sosfilt

    def level_db(x: np.ndarray) -> float:
        return float(20.0 * np.log10(np.sqrt(np.mean(x ** 2)) + 1e-12)) if len(x) else np.nan

    i = int(strike_s * sr)
    cut = lambda a, b: y[i + int(a * sr):i + int(b * sr)]  # noqa: E731
    attack = level_db(cut(0.0, 0.1))
    high = sosfilt(butter(4, 12000, "highpass", fs=sr, output="sos"), y)
    return (level_db(cut(0.3, 0.8)) - attack, level_db(cut(0.8, 1.4)) - attack,
            level_db(high[i + int(0.3 * sr):]))


def cell_episodes(cell: Path, config, sr: int) -> np.ndarray:
    """Rows (metric, reward shape term, |dt| ms, peak, decay 0.3-0.8, decay 0.8-1.4, high dB)."""
    from musician.audio_io import read_audio

    from musician_xylophone_psyonic.percepts import (detect_strikes, dtw_cost, log_filterbank,
                                                     shape_features)
    from musician_xylophone_psyonic.rewards import Reference, RewardFunction

    n = int(round(config.episode_s * sr))
    ref = np.asarray(read_audio(cell / "audio" / "target.wav", sr).samples, float)[:n]
    ref = np.pad(ref, (0, n - len(ref)))
    perf = np.asarray(read_audio(cell / "audio" / "performance.wav", sr).samples, float)
    rewards = RewardFunction(config, Reference.from_audio(ref, sr, config), sr)
    ref_features = shape_features(ref, sr, config.n_mels)
    ref_strikes = detect_strikes(ref, sr, config)
    rows = []
    for k in range(len(perf) // n):
        y = perf[k * n:(k + 1) * n]
        heard = detect_strikes(y, sr, config)
        t = float(heard.times_s[0]) if len(heard) else np.nan
        dt = 1000.0 * abs(t - float(ref_strikes.times_s[0])) if len(heard) and len(ref_strikes) else np.nan
        ring = ring_figures(y, t, sr) if len(heard) else (np.nan,) * 3
        rows.append((dtw_cost(shape_features(y, sr, config.n_mels), ref_features),
                     rewards.shape(log_filterbank(y, sr)), dt,
                     float(heard.amplitudes[0]) if len(heard) else 0.0, *ring))
    return np.array(rows, float)


def contact_seconds(cell: Path, learner: str, config) -> tuple[float, float]:
    """Mean seconds per episode of resting and of contact, 5 replayed episodes of the cell's
    saved ``ppo`` or ``scripted`` model (simulation truth)."""
    from musician_xylophone_psyonic.env import XylophoneEnv
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.learner import PPOLearner, play_episode
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm
    from musician_xylophone_psyonic.scripted import ScriptedStrike

    kind = {"ppo": PPOLearner, "scripted": ScriptedStrike}[learner]
    model = kind(config, Xylophone(config), PsyonicArm(config), StrikePercepts(config))
    model.load(cell / "model")
    env = XylophoneEnv(config=config)
    rest, contact = [], []
    for seed in range(100, 105):
        play_episode(env, model.episode_actor(), seed)
        tracker = env.instrument.tracker
        rests = tracker.rests + tracker.open_rest(config.episode_s)
        rest.append(sum(end - start for _, start, end in rests))
        contact.append(sum(tracker.contact_durations_s))
    env.close()
    return float(np.mean(rest)), float(np.mean(contact))


def main(argv: list[str]) -> int:
    from musician_xylophone_psyonic.config import XylophoneConfig

    contacts = "--contacts" in argv
    argv = [a for a in argv if a != "--contacts"]
    if len(argv) != 1 or not (Path(argv[0]) / "cells").is_dir():
        print("usage: shape_gap.py VERIFY_OR_SWEEP_DIR (with cells/) [--contacts]", file=sys.stderr)
        return 2
    config, sr = XylophoneConfig(), 44100
    by_learner: dict[str, list[np.ndarray]] = {}
    for cell in sorted((Path(argv[0]) / "cells").iterdir()):
        if (cell / "audio" / "performance.wav").is_file():
            learner = cell.name.split("__")[0].split("=", 1)[1]
            by_learner.setdefault(learner, []).append(cell_episodes(cell, config, sr))
    print("learner   cells  metric  reward-shape  corr  |dt| ms  peak   decay 0.3-0.8 / 0.8-1.4 dB  >12 kHz after dB")
    for learner, cells in by_learner.items():
        a = np.concatenate(cells)
        corr = np.corrcoef(a[:, 0], a[:, 1])[0, 1]
        m = np.nanmean(a, axis=0)
        print(f"{learner:9s} {len(cells):5d}  {m[0]:6.3f}  {m[1]:+12.3f}  {corr:+.2f}  {m[2]:7.1f}  "
              f"{m[3]:.3f}  {m[4]:+13.1f} / {m[5]:+6.1f}      {m[6]:8.1f}")
    cell = sorted((Path(argv[0]) / "cells").iterdir())[0]
    from musician.audio_io import read_audio
    from musician_xylophone_psyonic.percepts import detect_strikes

    ref = np.asarray(read_audio(cell / "audio" / "target.wav", sr).samples, float)[:2 * sr]
    t = float(detect_strikes(ref, sr, config).times_s[0])
    d1, d2, high = ring_figures(ref, t, sr)
    print(f"reference                                                  {d1:+13.1f} / {d2:+6.1f}      {high:8.1f}")
    if contacts:
        print("learner   cell                                     resting s / contact s per episode")
        for cell in sorted((Path(argv[0]) / "cells").iterdir()):
            learner = cell.name.split("__")[0].split("=", 1)[1]
            if learner in ("ppo", "scripted") and (cell / "model").is_dir():
                rest, contact = contact_seconds(cell, learner, config)
                print(f"{learner:9s} {cell.name:40s} {rest:.3f} / {contact:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
