"""The reward function of Sec. IV-C: smoothed step reward, movement penalty, end-of-episode terms.

Step terms (every 30 Hz step ``t``):

* Eq. 3, smoothed step reward: the step strikes when the peak amplitude of its audio exceeds the
  previous step's by more than ``strike_jump`` (0.1). A strike whose time lies within the window W
  (``window_s`` either side) of a reference strike earns ``5 * beta``, where beta falls linearly
  from 1 (same time) to 0.5 (edge of W); a strike outside W earns -1; a step without a strike
  earns ``-|mean|d_rec_t| - mean|d_ref_t||`` (mean absolute amplitude of the step's audio).
* Eq. 4, movement penalty: ``-|q(t) - q(t-1)|``, the movement of the commanded joint targets
  over the step (after the joint limits), thumb in degrees plus wrist in 10^-2 rad, as in the
  authors' code (``abs(current_thumb_joint - previous_thumb_joint) + abs(wrist ...) * 100``).

End-of-episode terms (on the whole 2 s):

* Eq. 5 amplitude ``1 - sum_i |d_rec_i - d_ref_i| / d_ref_i`` over the reference strikes, matched in
  order (a missing strike contributes 1);
* Eq. 6 timing ``1 - sum_i |t_rec_i - t_ref_i| / timing_scale_s`` with no cap, so that it
  never goes flat: a later strike always costs more; a missing strike counts as the largest
  error an episode allows (``episode_s``), so a mistimed strike never costs more than none
  (default ``timing_scale_s`` 0.5 s; the paper prints 2 s, the episode length);
* Eq. 7 shape, the authors' version: ``-min(DTW(M_rec, M_ref) / shape_scale, shape_cap)`` with
  ``M`` the log mel filterbank energies of ``python_speech_features.logfbank`` and DTW the
  accumulated Euclidean cost of the warping path (their ``fastdtw``; exact DTW here),
  ``shape_scale`` 1000 and ``shape_cap`` 20 as in their ``onset_shape_reward`` (negated: the
  paper's DTW is a distance);
* Eq. 8 hitting times ``-min(|n_rec - n_ref|, 20)``.

Weights are Table III's (``weight_*`` in the config).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.percepts import (Strikes, detect_strikes, dtw_accumulated,
                                                 log_filterbank, match_strikes, power_spectrogram)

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
        return cls(y, detect_strikes(y, sr, config), means, log_filterbank(y, sr))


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
    def movement(joints: np.ndarray, previous_joints: np.ndarray) -> float:
        """Eq. 4: ``-|q(t) - q(t-1)|``, the commanded joints' movement over the step (thumb in
        degrees, wrist in 10^-2 rad, summed), as the authors' code computes it."""
        return -float(np.sum(np.abs(np.asarray(joints) - np.asarray(previous_joints))))

    def timing(self, errors_s: list[float | None]) -> float:
        """Eq. 6 without a cap: ``1 - sum err_i / timing_scale_s``; a missing strike (None)
        counts as an error of ``episode_s``."""
        worst = self.config.episode_s
        return 1.0 - sum((worst if e is None else min(float(e), worst)) for e in errors_s) \
            / self.config.timing_scale_s

    def shape(self, features: np.ndarray) -> float:
        """Eq. 7, the authors' normalisation: ``-min(DTW / shape_scale, shape_cap)``."""
        total = dtw_accumulated(features, self.reference.features)
        return -min(total / self.config.shape_scale, self.config.shape_cap)

    def end_terms(self, y: np.ndarray) -> tuple[dict[str, float], Strikes]:
        """Eq. 5-8 on the whole episode's audio; also returns the strikes heard."""
        power = power_spectrogram(y)
        rec = detect_strikes(y, self.sample_rate, self.config, power=power)
        ref = self.reference.strikes
        amp_err = 0.0
        time_errors: list[float | None] = []
        for match in match_strikes(rec, ref):
            if match is None:  # a missing strike
                amp_err += 1.0
                time_errors.append(None)
            else:
                amp_err += match[0]
                time_errors.append(match[1])
        shape = self.shape(log_filterbank(y, self.sample_rate))
        return ({"amplitude": 1.0 - amp_err, "timing": self.timing(time_errors), "shape": shape,
                 "times": -float(min(abs(len(rec) - len(ref)), 20))}, rec)

    def weighted(self, terms: dict[str, float]) -> float:
        """Sum of the terms with Table III's weights."""
        return float(sum(self.weights[k] * v for k, v in terms.items()))
