"""Scoring the learned strike against the reference (Sec. V, Fig. 5-8).

The performance is ``eval_episodes`` episodes of the trained policy, each ``episode_s`` (2 s) of
audio, concatenated; the reference is cut or padded to one episode. Every episode is heard with
the same strike detector as the rewards (:mod:`musician_xylophone_psyonic.percepts`) and compared
strike by strike, in order, with the reference.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from musician.interfaces import EvaluationInputs, Evaluator
from musician.types import MetricSpec

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.percepts import (Strikes, detect_strikes, dtw_cost, match_strikes,
                                                 power_spectrogram, shape_features)

METRICS: dict[str, MetricSpec] = {
    "amplitude_error": MetricSpec(
        "fraction", False, "Relative peak-amplitude error per reference strike, |d_rec - d_ref| / "
        "d_ref, matched in order, averaged over strikes and episodes; a missing strike counts 1.",
        perfect=0.0),
    "timing_error_ms": MetricSpec(
        "ms", False, "Mean absolute difference of matched strike onsets (reference vs learned), "
        "over all evaluation episodes; an episode without strikes counts the episode length.",
        perfect=0.0),
    "hit_count_accuracy": MetricSpec(
        "fraction", True, "Fraction of evaluation episodes with exactly the reference's number of "
        "strikes.", perfect=1.0),
    "dtw_shape_distance": MetricSpec(
        "dB/100 per frame", False, "DTW distance of the log mel filterbanks (Eq. 7), path-length "
        "normalised, mean over episodes.", perfect=0.0),
    "eval_episodes": MetricSpec("count", None, "Evaluation episodes scored."),
    "reference_strikes": MetricSpec("count", None, "Strikes heard in the reference."),
    "mean_strikes": MetricSpec("count", None, "Mean number of strikes per evaluation episode."),
    "peak_amplitude_mean": MetricSpec("full scale", None,
                                      "Mean peak amplitude of the first strike of each episode."),
    "peak_amplitude_reference": MetricSpec("full scale", None,
                                           "Peak amplitude of the reference's first strike."),
    "train_episodes": MetricSpec("count", None, "Training episodes of PPO."),
    "env_steps": MetricSpec("count", None, "Environment steps (30 Hz) of PPO training."),
    "selected_env_steps": MetricSpec("count", None, "Training steps after which the kept policy "
                                     "was taken (the checkpoint whose deterministic trial "
                                     "episodes earned the highest reward)."),
    "trial_episodes": MetricSpec("count", None, "Episodes the checkpoint trials played (not "
                                 "training episodes; the real robot would play them too)."),
    "max_contact_force_n": MetricSpec("N", False, "Largest mallet-bar force in the scored takes "
                                      "(simulation truth)."),
    "melody_loudness_error": MetricSpec(
        "fraction", False, "Twinkle, closed loop: mean over notes of the relative peak error of "
        "each note's first strike against the target strike's peak (1 for a note not struck)."),
    "melody_timing_error_ms": MetricSpec(
        "ms", False, "Twinkle: mean over struck notes of |strike time - target strike time| "
        "within each note's 2 s."),
    "melody_one_strike_fraction": MetricSpec(
        "fraction", True, "Twinkle: fraction of notes struck exactly once."),
    "melody_clipped_notes": MetricSpec("count", False, "Twinkle: notes whose audio reached full "
                                       "scale."),
    "melody_pitch_accuracy": MetricSpec(
        "fraction", True, "Twinkle: fraction of notes heard at their bar's pitch."),
}
# (no "perfect" value: the melody is the learner's own performance, not a score of the take)
MELODY_METRICS = ("melody_loudness_error", "melody_timing_error_ms", "melody_one_strike_fraction",
                  "melody_clipped_notes", "melody_pitch_accuracy")


class StrikeEvaluator(Evaluator):
    """amplitude_error, timing_error_ms, hit_count_accuracy, dtw_shape_distance and training
    figures; plots of the learning curve and of reference against learned waveform."""

    def __init__(self, config: XylophoneConfig, instrument: Any) -> None:
        self.config = config
        self.instrument = instrument

    @property
    def metric_specs(self) -> Mapping[str, MetricSpec]:
        """Every metric's unit, direction and meaning."""
        return METRICS

    def _episode(self, y: np.ndarray) -> np.ndarray:
        n = int(round(self.config.episode_s * self.config.sample_rate))
        y = np.asarray(y, np.float64)[:n]
        return np.pad(y, (0, n - len(y))) if len(y) < n else y

    def episodes(self, inputs: EvaluationInputs) -> list[np.ndarray]:
        """The performance cut into episodes of ``episode_s`` (at least one)."""
        y = np.asarray(inputs.performance.audio.samples, np.float64)
        n = int(round(self.config.episode_s * self.config.sample_rate))
        count = max(1, len(y) // n)
        return [self._episode(y[i * n:(i + 1) * n]) for i in range(count)]

    def reference_samples(self, inputs: EvaluationInputs) -> np.ndarray:
        """The target recording; for a score without one (a melody for the repertoire), the
        plugin's default reference of the control."""
        if inputs.target.audio is not None:
            return np.asarray(inputs.target.audio.samples, np.float64)
        from musician_xylophone_psyonic.env import DEFAULT_TARGETS, read_reference

        return read_reference(DEFAULT_TARGETS[self.config.control], self.config.sample_rate)

    def score_strikes(self, score: Any, heard: Strikes) -> Strikes:
        """The true score's strikes within one episode: its onsets (s), with the peak amplitudes
        heard in the reference (same index), else the note's velocity / 127."""
        notes = [n for n in score if n.onset_s < self.config.episode_s]
        amplitudes = [float(heard.amplitudes[i]) if i < len(heard) else n.velocity / 127.0
                      for i, n in enumerate(notes)]
        return Strikes(np.array([n.onset_s for n in notes], float), np.array(amplitudes, float))

    def evaluate(self, inputs: EvaluationInputs) -> dict[str, float | int | bool | None]:
        """The metrics over all evaluation episodes, against the strikes of the true score
        (``--score``) when one is given, else against those heard in the reference audio."""
        sr = self.config.sample_rate
        ref_y = self._episode(self.reference_samples(inputs))
        ref = detect_strikes(ref_y, sr, self.config)
        if inputs.score is not None:
            ref = self.score_strikes(inputs.score, ref)
        ref_features = shape_features(ref_y, sr, self.config.n_mels)
        amp_errors, time_errors, hits, dtws, counts, peaks = [], [], [], [], [], []
        for y in self.episodes(inputs):
            power = power_spectrogram(y)
            rec = detect_strikes(y, sr, self.config, power=power)
            counts.append(len(rec))
            hits.append(len(rec) == len(ref))
            for match in match_strikes(rec, ref):
                if match is None:  # a missing strike
                    amp_errors.append(1.0)
                else:
                    amp_errors.append(match[0])
                    time_errors.append(match[1])
            if len(rec) == 0 and len(ref):
                time_errors.append(self.config.episode_s)
            if len(rec):
                peaks.append(float(rec.amplitudes[0]))
            dtws.append(dtw_cost(shape_features(y, sr, self.config.n_mels, power=power), ref_features))
        report = inputs.learner_report or {}
        forces = [inputs.truth.max_contact_force_n] + [
            float(e.get("max_contact_force_n", 0.0)) for e in report.get("eval_episodes", [])]
        return {
            "amplitude_error": float(np.mean(amp_errors)) if amp_errors else 0.0,
            "timing_error_ms": 1000.0 * float(np.mean(time_errors)) if time_errors else 0.0,
            "hit_count_accuracy": float(np.mean(hits)),
            "dtw_shape_distance": float(np.mean(dtws)),
            "eval_episodes": len(dtws),
            "reference_strikes": len(ref),
            "mean_strikes": float(np.mean(counts)),
            "peak_amplitude_mean": float(np.mean(peaks)) if peaks else 0.0,
            "peak_amplitude_reference": float(ref.amplitudes[0]) if len(ref) else 0.0,
            "train_episodes": int(report.get("train_episodes", 0)),
            "env_steps": int(report.get("env_steps", 0)),
            "selected_env_steps": int(report.get("selected_env_steps", report.get("env_steps", 0))),
            "trial_episodes": int(report.get("trial_episodes", 0)),
            "max_contact_force_n": float(max(forces)),
            **{name: report[name] for name in MELODY_METRICS if name in report},
        }

    def plot(self, inputs: EvaluationInputs, metrics: Mapping[str, Any], plots_dir: Path) -> list[Path]:
        """``learning_curve.png`` (Fig. 5/7, each reward term) and ``waveform.png`` (Fig. 6/8)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        paths: list[Path] = []
        curve = list((inputs.learner_report or {}).get("learning_curve", []))
        if curve:
            weights = (inputs.learner_report or {}).get("reward_weights") or None
            checkpoints = (inputs.learner_report or {}).get("checkpoints") or None
            paths.append(plot_learning_curve(curve, Path(plots_dir) / "learning_curve.png",
                                             self.config, weights=weights,
                                             checkpoints=checkpoints))
        sr = self.config.sample_rate
        ref_y = self._episode(self.reference_samples(inputs))
        learned = self.episodes(inputs)[0]
        t = np.arange(len(ref_y)) / sr
        fig, ax = plt.subplots(figsize=(8, 3.2))
        ax.plot(t, ref_y, lw=0.5, color="tab:blue", alpha=0.8, label="reference (human)")
        ax.plot(t, learned, lw=0.5, color="tab:orange", alpha=0.7, label="learned (robot, sim)")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("amplitude")
        ax.set_title(f"Reference vs learned strike: amplitude error {metrics.get('amplitude_error', 0):.3f}, "
                     f"timing {metrics.get('timing_error_ms', 0):.0f} ms", fontsize=9)
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        path = Path(plots_dir) / "waveform.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
        return paths


def plot_learning_curve(curve: list[Mapping[str, float]], path: Path, config: XylophoneConfig,
                        title: str = "Learning curve",
                        weights: Mapping[str, float] | None = None,
                        checkpoints: list[Mapping[str, float]] | None = None) -> Path:
    """Episode reward and every weighted reward term, smoothed over 20 episodes; ``checkpoints``
    (``env_steps``, ``mean_reward`` of the deterministic trials) are drawn as points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from musician_xylophone_psyonic.rewards import TERMS

    weights = dict(weights) if weights else {
        "step": config.weight_step, "movement": config.weight_movement,
        "amplitude": config.weight_amplitude, "timing": config.weight_timing,
        "shape": config.weight_shape, "times": config.weight_times}
    episodes = np.arange(len(curve))

    def smooth(values: np.ndarray) -> np.ndarray:
        k = max(1, min(20, len(values)))
        return np.convolve(values, np.ones(k) / k, mode="valid")

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    reward = np.array([c["reward"] for c in curve])
    axes[0].plot(episodes, reward, color="0.8", lw=0.6)
    axes[0].plot(episodes[len(episodes) - len(smooth(reward)):], smooth(reward), color="k",
                 label="episode reward (smoothed)")
    if checkpoints:
        steps = np.array([c["env_steps"] for c in checkpoints]) / config.action_steps
        trial = np.array([c["mean_reward"] for c in checkpoints])
        axes[0].plot(steps, trial, "o", ms=3, color="tab:red",
                     label="deterministic policy (checkpoint trials)")
        best = int(np.argmax(trial))
        axes[0].plot(steps[best], trial[best], "*", ms=10, color="tab:red", label="kept policy")
    axes[0].set_ylabel("reward")
    axes[0].legend(fontsize=8)
    axes[0].set_title(title, fontsize=10)
    for term in TERMS:
        values = np.array([c.get(term, 0.0) for c in curve])
        w = weights[term]
        label = f"{term} x {w:g}"
        values = w * values
        sm = smooth(values)
        axes[1].plot(episodes[len(episodes) - len(sm):], sm, label=label)
    axes[1].set_xlabel("training episode")
    axes[1].set_ylabel("reward term (smoothed)")
    axes[1].legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
