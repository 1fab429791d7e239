"""The report's own figures: spectrograms, the piano roll and per-seed metric plots (PNG).

Figures are drawn on a bare :class:`matplotlib.figure.Figure` (no pyplot state, any backend) at
a modest resolution, so that a report of a default run is written in well under two seconds.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

SPECTROGRAM_COLUMNS = 1200
"""At most this many time frames per spectrogram (longer audio gets a longer hop)."""
SPECTROGRAM_FMAX_HZ = 8000.0
"""Top of the mel spectrogram, in Hz."""
UNKNOWN_DURATION_S = 0.25
"""Drawn length, in seconds, of a piano-roll note whose duration is unknown (0)."""
DPI = 80
"""Resolution of every report figure, in dots per inch."""


def _save(fig, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": 3})
    return path


def spectrogram_png(wav: Path, png: Path) -> tuple[Path, float]:
    """Draw the mel spectrogram (dB, up to 8 kHz) of an audio file; returns ``(png, duration_s)``."""
    import librosa
    import soundfile as sf
    from matplotlib.figure import Figure

    from musician.dsp import stft_power

    samples, rate = sf.read(str(wav), dtype="float32")
    y = samples if samples.ndim == 1 else samples.mean(axis=1)
    duration_s = len(y) / rate
    hop = max(512, int(math.ceil(len(y) / SPECTROGRAM_COLUMNS)))
    fig = Figure(figsize=(7.5, 2.2))
    fig.subplots_adjust(left=0.09, right=0.99, bottom=0.2, top=0.97)
    ax = fig.add_subplot()
    if len(y) >= 2048:
        fmax = min(SPECTROGRAM_FMAX_HZ, rate / 2)
        power, _, _ = stft_power(y, rate, n_fft=2048, hop_length=hop)
        mel = librosa.filters.mel(sr=rate, n_fft=2048, n_mels=80, fmax=fmax) @ power
        db = librosa.power_to_db(mel, ref=max(float(mel.max()), 1e-12), top_db=80.0)
        ax.imshow(db, origin="lower", aspect="auto", cmap="magma", interpolation="nearest",
                  extent=(0.0, duration_s, 0, db.shape[0]))
        freqs = librosa.mel_frequencies(n_mels=db.shape[0], fmax=fmax)
        ticks = [f for f in (500, 1000, 2000, 4000, 8000) if f <= fmax]
        ax.set_yticks(np.interp(ticks, freqs, np.arange(len(freqs))))
        ax.set_yticklabels([f"{f / 1000:g}k" if f >= 1000 else str(f) for f in ticks])
    else:
        ax.text(0.5, 0.5, "too short for a spectrogram", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("Hz (mel)")
    return _save(fig, png), duration_s


def piano_roll_png(lanes: Mapping[str, Sequence[Mapping]], png: Path) -> Path:
    """Draw note lanes (e.g. score, heard, played) on one time axis, one row per lane.

    Each note is a mapping with ``onset_s``, ``pitch`` (MIDI, ``None`` is drawn at the lane's
    bottom in grey) and optionally ``duration_s`` (a note of unknown length is drawn
    ``UNKNOWN_DURATION_S`` long).
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    from musician.types import note_name

    pitches = [n["pitch"] for notes in lanes.values() for n in notes if n.get("pitch") is not None]
    low, high = (min(pitches) - 1, max(pitches) + 1) if pitches else (59, 61)
    end = max([float(n["onset_s"]) + _length(n)
               for notes in lanes.values() for n in notes] or [1.0])
    height = 0.6 + 1.1 * len(lanes)
    fig = Figure(figsize=(7.5, height))
    fig.subplots_adjust(left=0.12, right=0.99, bottom=0.45 / height, top=1 - 0.1 / height, hspace=0.12)
    axes = fig.subplots(len(lanes), 1, sharex=True, squeeze=False)[:, 0]
    colours = ("#555555", "#1f77b4", "#d62728", "#2ca02c")
    for i, (ax, (name, notes)) in enumerate(zip(axes, lanes.items())):
        boxes, faces = [], []
        for note in notes:
            pitch = note.get("pitch")
            x0, x1 = float(note["onset_s"]), float(note["onset_s"]) + _length(note)
            y0 = (pitch if pitch is not None else low) - 0.4
            boxes.append([(x0, y0), (x1, y0), (x1, y0 + 0.8), (x0, y0 + 0.8)])
            faces.append(colours[i % 4] if pitch is not None else "#bbbbbb")
        ax.add_collection(PolyCollection(boxes, facecolors=faces, linewidths=0))
        ax.set_ylim(low - 0.6, high + 0.6)
        step = max(1, (high - low) // 4)
        ticks = list(range(low, high + 1, step))
        ax.set_yticks(ticks)
        ax.set_yticklabels([note_name(int(t)) for t in ticks])
        ax.set_ylabel(f"{name}\n({len(notes)})")
        ax.grid(axis="x", alpha=0.3)
    axes[-1].set_xlim(0.0, end * 1.02)
    axes[-1].set_xlabel("time (s)")
    return _save(fig, png)


def _length(note: Mapping) -> float:
    duration = float(note.get("duration_s") or 0.0)
    return duration if duration > 0 else UNKNOWN_DURATION_S


def seed_points_png(metric: str, groups: Mapping[str, Sequence[float]], png: Path) -> Path:
    """Plot one metric: a point per seed for each group side by side, with the group's mean."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(4.0, 1.2 * len(groups) + 1.5), 2.8), layout="constrained")
    ax = fig.add_subplot()
    for x, (name, values) in enumerate(groups.items()):
        values = [v for v in values if v is not None and math.isfinite(v)]
        jitter = np.linspace(-0.12, 0.12, len(values)) if len(values) > 1 else np.zeros(len(values))
        ax.plot(x + jitter, values, "o", color="#1f77b4", alpha=0.8)
        if values:
            ax.plot([x - 0.25, x + 0.25], [np.mean(values)] * 2, color="#d62728", lw=2)
    ax.set_xticks(range(len(groups)))
    ax.set_xticklabels([_short(g) for g in groups], rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric}: a point per seed, red line the mean", fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, png)


def _short(name: str, limit: int = 40) -> str:
    return name if len(name) <= limit else name[: limit - 1] + "…"
