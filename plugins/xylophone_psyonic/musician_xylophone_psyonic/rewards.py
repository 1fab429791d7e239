"""The reward function of Sec. IV-C: smoothed step reward, movement penalty, end-of-episode terms.

Step terms (every 30 Hz step ``t``):

* Eq. 3, smoothed step reward: the step strikes when the peak amplitude of its audio exceeds the
  previous step's by more than ``strike_jump`` (0.1). A strike whose time lies within the window W
  (``window_s`` either side) of a reference strike earns ``5 * beta``, where beta falls linearly
  from 1 (same time) to 0.5 (edge of W); a strike outside W earns -1; a step without a strike
  earns ``-|mean|d_rec_t| - mean|d_ref_t||`` (mean absolute amplitude of the step's audio).
* Eq. 4, movement penalty: ``-|a(t) - a(t-1)|`` with the moves in the units of Tables I and II
  (thumb degrees; wrist 10^-2 rad), summed over the controlled joints.

End-of-episode terms (on the whole 2 s):

* Eq. 5 amplitude ``1 - sum_i |d_rec_i - d_ref_i| / d_ref_i`` over the reference strikes, matched in
  order (a missing strike contributes 1);
* Eq. 6 timing ``1 - sum_i min(|t_rec_i - t_ref_i| / timing_scale_s, 1)`` (a missing strike
  contributes 1; default ``timing_scale_s`` 0.5 s; the paper prints 2 s, the episode length);
* Eq. 7 shape ``-DTW(M_rec, M_ref)`` of the mel filterbanks (negated: the paper's DTW is a
  distance, and a reward must grow as the shapes agree);
* Eq. 8 hitting times ``-min(|n_rec - n_ref|, 20)``.

Weights are Table III's (``weight_*`` in the config).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.percepts import (Strikes, detect_strikes, dtw_cost, match_strikes,
                                                 power_spectrogram, shape_features)

STEP_TERMS = ("step", "movement")
END_TERMS = ("amplitude", "timing", "shape", "times")
TERMS = STEP_TERMS + END_TERMS


@dataclass
class Reference:
    """The reference recording, prepared once: audio, strikes, per-step means, mel features."""

    audio: np.ndarray
    strikes: Strikes
    step_mean_abs: np.ndarray
    features: np.ndarray

    @classmethod
    def from_audio(cls, y: np.ndarray, sr: int, config: XylophoneConfig) -> "Reference":
        """Cut or pad ``y`` to the episode and hear it."""
        n = int(round(config.episode_s * sr))
        y = np.asarray(y, np.float64)[:n]
        if len(y) < n:
            y = np.pad(y, (0, n - len(y)))
        period = int(round(sr / config.control_hz))
        steps = config.episode_steps
        means = np.array([np.mean(np.abs(y[i * period:(i + 1) * period])) for i in range(steps)])
        return cls(y, detect_strikes(y, sr, config), means, shape_features(y, sr, config.n_mels))


def amplitude_weight(config: XylophoneConfig, reference: Reference) -> float:
    """Table III: 30 for the double-hit experiment, 10 otherwise."""
    double = config.double_hit if config.double_hit is not None else len(reference.strikes) >= 2
    return config.weight_amplitude_double if double else config.weight_amplitude


class RewardFunction:
    """Eq. 3-8 for one reference."""

    def __init__(self, config: XylophoneConfig, reference: Reference, sample_rate: int) -> None:
        self.config = config
        self.reference = reference
        self.sample_rate = sample_rate
        self.weights = {"step": config.weight_step, "movement": config.weight_movement,
                        "amplitude": amplitude_weight(config, reference),
                        "timing": config.weight_timing, "shape": config.weight_shape,
                        "times": config.weight_times}

    def step_reward(self, step: int, segment: np.ndarray, previous_peak: float,
                    segment_start_s: float) -> tuple[float, float]:
        """Eq. 3 for step ``step`` with audio ``segment``; returns (reward, this step's peak)."""
        peak = float(np.max(np.abs(segment))) if len(segment) else 0.0
        if peak - previous_peak > self.config.strike_jump:
            t_rec = segment_start_s + float(np.argmax(np.abs(segment))) / self.sample_rate
            ref_times = self.reference.strikes.times_s
            if len(ref_times):
                distance = float(np.min(np.abs(ref_times - t_rec)))
                if distance <= self.config.window_s:
                    return 5.0 * (1.0 - 0.5 * distance / self.config.window_s), peak
            return -1.0, peak
        ref_mean = self.reference.step_mean_abs[min(step, len(self.reference.step_mean_abs) - 1)]
        return -abs(float(np.mean(np.abs(segment))) - float(ref_mean)), peak

    @staticmethod
    def movement(move: np.ndarray, previous_move: np.ndarray) -> float:
        """Eq. 4: ``-|a(t) - a(t-1)|`` (moves in Table I/II units)."""
        return -float(np.sum(np.abs(np.asarray(move) - np.asarray(previous_move))))

    def end_terms(self, y: np.ndarray) -> tuple[dict[str, float], Strikes]:
        """Eq. 5-8 on the whole episode's audio; also returns the strikes heard."""
        power = power_spectrogram(y)
        rec = detect_strikes(y, self.sample_rate, self.config, power=power)
        ref = self.reference.strikes
        amp_err = 0.0
        time_err = 0.0
        for match in match_strikes(rec, ref):
            if match is None:  # a missing strike
                amp_err += 1.0
                time_err += 1.0
            else:
                amp_err += match[0]
                time_err += min(match[1] / self.config.timing_scale_s, 1.0)
        shape = dtw_cost(shape_features(y, self.sample_rate, self.config.n_mels, power=power),
                         self.reference.features)
        return ({"amplitude": 1.0 - amp_err, "timing": 1.0 - time_err, "shape": -shape,
                 "times": -float(min(abs(len(rec) - len(ref)), 20))}, rec)

    def weighted(self, terms: dict[str, float]) -> float:
        """Sum of the terms with Table III's weights."""
        return float(sum(self.weights[k] * v for k, v in terms.items()))
