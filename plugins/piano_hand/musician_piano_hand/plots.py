"""Figures of a run: spectrograms, E(t) with onsets (paper Fig. 5) and the comparison with the
paper's robot and pianists (Fig. 6A)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from musician import dsp
from musician.interfaces import EvaluationInputs
from musician.types import Audio

from musician_piano_hand.config import PianoHandConfig


def write_all(inputs: EvaluationInputs, metrics: Mapping[str, Any], plots_dir: Path,
              config: PianoHandConfig) -> list[Path]:
    """Write every figure into ``plots_dir``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    plots_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    audios = [("target", inputs.target.audio), ("performance", inputs.performance.audio)]
    audios = [(n, a) for n, a in audios if a is not None and len(a.samples)]
    if audios:
        paths.append(_spectrograms(audios, plots_dir / "spectrograms.png", config))
        paths.append(_energy(audios, inputs, plots_dir / "energy_onsets.png", config))
    paths.append(_comparison(metrics, plots_dir / "comparison_fig6.png"))
    return paths


def _spectrograms(audios: list[tuple[str, Audio]], path: Path, config: PianoHandConfig) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(audios), 1, figsize=(10, 3 * len(audios)), squeeze=False)
    for ax, (name, audio) in zip(axes[:, 0], audios):
        S, t, f = dsp.stft_power(audio.samples, audio.sample_rate, n_fft=4096, hop_length=1024)
        keep = f <= config.fmax_hz
        S_db = 10 * np.log10(S[keep] + 1e-10)
        ax.pcolormesh(t, f[keep], S_db, shading="auto", vmin=S_db.max() - 80, vmax=S_db.max())
        ax.set_title(f"{name}: power spectrogram S(t, f) (dB)")
        ax.set_ylabel("frequency (Hz)")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _energy(audios: list[tuple[str, Audio]], inputs: EvaluationInputs, path: Path,
            config: PianoHandConfig) -> Path:
    import matplotlib.pyplot as plt

    from musician_piano_hand.percepts import power_and_energy

    onsets = {"target": [n.onset_s for n in inputs.target.percepts],
              "performance": [n.onset_s for n in inputs.performance_percepts]}
    fig, axes = plt.subplots(len(audios), 1, figsize=(10, 2.6 * len(audios)), squeeze=False)
    for ax, (name, audio) in zip(axes[:, 0], audios):
        _, times, _, energy = power_and_energy(audio, config)
        e_db = 10 * np.log10(energy + 1e-20)
        ax.plot(times, e_db, lw=0.8, color="k", label="E(t)")
        for i, t in enumerate(onsets.get(name, [])):
            ax.axvspan(t, t + config.percept_s, color="r", alpha=0.2,
                       label="200 ms percept" if i == 0 else None)
        ax.set_ylim(e_db.max() - 60, e_db.max() + 3)
        ax.set_title(f"{name}: short-time energy E(t) and heard onsets (Fig. 5)")
        ax.set_ylabel("E (dB)")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _comparison(metrics: Mapping[str, Any], path: Path) -> Path:
    import matplotlib.pyplot as plt

    from musician_piano_hand.evaluator import PAPER_PIANISTS, PAPER_ROBOT

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    keys = ["note_accuracy", "intensity_accuracy"]
    x = np.arange(len(keys))
    width = 0.27
    for k, (label, source, colour) in enumerate([("paper: pianists (M1)", PAPER_PIANISTS, "g"),
                                                 ("paper: robot (M1-M3)", PAPER_ROBOT, "b")]):
        lo = np.array([source[m][0] for m in keys])
        hi = np.array([source[m][1] for m in keys])
        ax1.bar(x + (k - 1) * width, (lo + hi) / 2, width, yerr=(hi - lo) / 2, color=colour,
                alpha=0.6, label=label, capsize=3)
    ours = [float(metrics.get(m) or 0.0) for m in keys]
    ax1.bar(x + width, ours, width, color="orange", label="this run")
    ax1.set_xticks(x, ["note detection", "intensity"])
    ax1.set_ylim(0, 1.1)
    ax1.set_ylabel("fraction")
    ax1.legend(fontsize=7, loc="lower right")
    diff_ranges = [PAPER_PIANISTS["onset_time_diff_ms"], PAPER_ROBOT["onset_time_diff_ms"]]
    values = [np.mean(r) for r in diff_ranges] + [float(metrics.get("onset_time_diff_ms") or 0.0)]
    errors = [(r[1] - r[0]) / 2 for r in diff_ranges] + [float(metrics.get("onset_time_diff_ms_std") or 0.0)]
    ax2.bar([0, 1, 2], values, yerr=errors, color=["g", "b", "orange"], alpha=0.7, capsize=3)
    ax2.set_xticks([0, 1, 2], ["pianists", "paper robot", "this run"])
    ax2.set_ylabel("onset time difference (ms)")
    fig.suptitle("Quantitative results beside the paper's Fig. 6A")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
