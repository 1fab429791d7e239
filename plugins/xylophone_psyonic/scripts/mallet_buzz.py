"""Does the simulated mallet buzz on the bar after a strike, where the real one does not?

A diagnosis for issue 16's decay comparison (plugin README, "The mallet buzzes on the bar"). Two
measures:

* **The simulation's own contacts.** ``--run-dir RUN`` (a finished xylophone run with its
  ``model/``) plays ``--episodes`` deterministic episodes of the run's learner on the run's
  reference and lists every impact the contact tracker synthesised (time s, speed m/s). A buzz is
  a train of soft impacts (slower than :data:`SOFT_IMPACT_M_S`) each
  :data:`BUZZ_SPACING_S` after the one before: the mallet lying on the bar leaves it for a
  physics step or two and lands again fast enough (``min_impact_speed_m_s``) to strike it.
* **What is heard** (:func:`envelope_ripple`): a bar struck again every ~28 ms ripples at
  ~35 Hz in the envelope of its fundamental. The ripple is computed on every real robot recording
  (``--data``: the reference strikes and the training episodes) and on the simulated episodes,
  and the two sets are compared by a two-sample Kolmogorov-Smirnov test.

``--set KEY=VALUE`` (repeatable, JSON values) plays the episodes with a changed configuration,
e.g. ``--set min_impact_speed_m_s=0.7``: the same policy and seeds with the soft contacts silent
(not quite the same motions: every impact also slips the mallet in the grasp). The ripple is a
rough measure: it also moves with how fast the bar decays inside its window, and it reads about
as far from the real recordings with ``--set contact_merge_s=0.005``, where no buzz is left.

Run: ``python plugins/xylophone_psyonic/scripts/mallet_buzz.py --run-dir RUN [--episodes 10]
[--seed 1000] [--set KEY=VALUE] [--data DIR]`` (seconds per episode).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from calibrate_robot import DEFAULT_DATA, robot_recordings
from melody_replay import cell_config

SOFT_IMPACT_M_S = 0.7
"""Impacts slower than this (m/s) count towards a buzz; the learnt strikes are 1-4 m/s."""
BUZZ_SPACING_S = (0.024, 0.032)
"""Spacing (s) of a buzz's impacts: the simulated mallet lands again every 26-30 ms."""
BUZZ_BAND_HZ = (25.0, 45.0)
"""Band of the envelope's spectrum where a ~28 ms buzz shows."""
REFERENCE_BAND_HZ = (60.0, 150.0)
"""Band of the envelope's spectrum the ripple is measured against (its median)."""


def envelope_ripple(y: np.ndarray, sr: int, f0_hz: float, start_s: float = 0.02,
                    length_s: float = 0.4) -> float | None:
    """Ripple of the fundamental's envelope after the loudest moment: ``y`` band-passed to
    +-10 % of ``f0_hz`` (4th-order Butterworth, zero phase), its Hilbert envelope from
    ``start_s`` after its maximum for ``length_s``, in dB-like log units detrended by a parabola
    and sampled at about 1 kHz; returns the peak of its spectrum in :data:`BUZZ_BAND_HZ` over the
    median in :data:`REFERENCE_BAND_HZ` (about 1-3 for a smooth decay in noise). ``None``: the
    recording ends too soon after its maximum, or is silent."""
    from scipy.signal import butter, hilbert, sosfiltfilt

    y = np.asarray(y, np.float64)
    sos = butter(4, [0.9 * f0_hz, 1.1 * f0_hz], btype="band", fs=sr, output="sos")
    envelope = np.abs(hilbert(sosfiltfilt(sos, y)))
    top = int(np.argmax(envelope))
    segment = envelope[top + int(start_s * sr): top + int((start_s + length_s) * sr)]
    if envelope[top] < 1e-3 or len(segment) < int(0.75 * length_s * sr):
        return None
    step = max(1, sr // 1000)
    rate_hz = sr / step  # about 1 kHz (1002.3 Hz at 44.1 kHz)
    log_env = np.log(np.maximum(segment[::step], 1e-9))
    t = np.arange(len(log_env)) / rate_hz
    log_env = log_env - np.polyval(np.polyfit(t, log_env, 2), t)
    spectrum = np.abs(np.fft.rfft(log_env * np.hanning(len(log_env))))
    freqs = np.fft.rfftfreq(len(log_env), 1.0 / rate_hz)
    buzz = (freqs >= BUZZ_BAND_HZ[0]) & (freqs <= BUZZ_BAND_HZ[1])
    reference = (freqs >= REFERENCE_BAND_HZ[0]) & (freqs <= REFERENCE_BAND_HZ[1])
    return float(spectrum[buzz].max() / np.median(spectrum[reference]))


def buzz_impacts(impacts: Sequence[tuple[float, Any, float]]) -> int:
    """How many of ``impacts`` ((time s, bar, speed m/s), in time order) are a buzz's: slower
    than :data:`SOFT_IMPACT_M_S` and :data:`BUZZ_SPACING_S` after the impact before."""
    return sum(1 for before, now in zip(impacts, impacts[1:])
               if now[2] < SOFT_IMPACT_M_S
               and BUZZ_SPACING_S[0] <= now[0] - before[0] <= BUZZ_SPACING_S[1])


def buzz_summary(episodes: Sequence[Sequence[tuple[float, Any, float]]]) -> dict[str, float]:
    """Over episodes' impacts (each episode's ``(time s, bar, speed m/s)`` in time order): the
    episodes with any, the impacts, those slower than :data:`SOFT_IMPACT_M_S` and their median
    speed (m/s), the buzz's (:func:`buzz_impacts`), and the episodes holding 3 or more of these."""
    struck = [list(e) for e in episodes if e]
    speeds = [v for e in struck for _, _, v in e]
    soft = [v for v in speeds if v < SOFT_IMPACT_M_S]
    buzz = [buzz_impacts(e) for e in struck]
    return {"episodes": len(struck), "impacts": len(speeds), "soft": len(soft),
            "soft_median_m_s": float(np.median(soft)) if soft else float("nan"),
            "buzz": int(sum(buzz)), "episodes_with_3_buzz": sum(1 for b in buzz if b >= 3)}


def play_run(run_dir: Path, episodes: int, seed: int,
             overrides: dict[str, str]) -> tuple[int, list[tuple[np.ndarray, list]]]:
    """``episodes`` deterministic episodes of the run's learner on its reference (episode
    ``k`` seeded ``seed + k``): the sample rate (Hz), and each episode's audio and the contact
    tracker's impacts."""
    from musician.audio_io import read_audio
    from musician.config import build_config, to_dict
    from musician.errors import MusicianError
    from musician.registry import PluginRegistry

    from musician_xylophone_psyonic.config import XylophoneConfig

    from musician_xylophone_psyonic.env import XylophoneEnv
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm

    try:
        config = build_config(XylophoneConfig, to_dict(cell_config(run_dir)), overrides,
                              plugin="xylophone_psyonic")  # --set values parsed and checked
        meta = json.loads((run_dir / "meta.json").read_text(encoding="utf-8"))
        info = PluginRegistry().get("xylophone_psyonic")
        name = meta.get("learner", info.default_learner)
        learner = info.learner_class(name)(config, Xylophone(config), PsyonicArm(config),
                                           StrikePercepts(config))
        learner.load(run_dir / "model")
        reference = np.asarray(read_audio(run_dir / "audio" / "target.wav",
                                          config.sample_rate).samples, np.float64)
    except (MusicianError, OSError, ValueError, TypeError) as exc:
        raise SystemExit(f"error: cannot replay {run_dir}: {exc}") from None
    env = XylophoneEnv(config=config, target=reference)
    out = []
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=seed + k)
            done = False
            while not done:
                obs, _, done, _, _ = env.step(learner.act(obs))
            out.append((env.episode_audio(), list(env.instrument.tracker.impacts)))
    finally:
        env.close()
    return config.sample_rate, out


def real_ripples(data: Path) -> list[float]:
    """:func:`envelope_ripple` of every real robot recording under ``data`` that has one."""
    from musician_xylophone_psyonic.robot_sound import bar_partials_hz

    values = []
    for _, y, sr in robot_recordings(data):
        value = envelope_ripple(y, sr, float(bar_partials_hz()[0]))
        if value is not None:
            values.append(value)
    return values


def spread(values: Sequence[float]) -> str:
    """Median (10-90 %) of ``values``."""
    lo, mid, hi = np.percentile(values, [10, 50, 90])
    return f"{mid:.1f} ({lo:.1f}-{hi:.1f})"


def main(argv: list[str]) -> int:
    from scipy.stats import ks_2samp

    from musician_xylophone_psyonic.robot_sound import bar_partials_hz

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run-dir", type=Path, required=True,
                        help="a finished xylophone_psyonic run with its model/")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1000, help="the first episode's seed")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA,
                        help="the real robot's recordings (ref/, training_*/)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        raise SystemExit("error: --episodes must be at least 1")
    real = real_ripples(args.data)
    from musician.config import parse_set_options
    from musician.errors import ConfigError

    try:
        overrides = parse_set_options(args.sets)
    except ConfigError as exc:
        raise SystemExit(f"error: {exc.message}") from None
    sr, played = play_run(args.run_dir, args.episodes, args.seed, overrides)
    f0 = float(bar_partials_hz()[0])
    simulated = []
    for k, (audio, impacts) in enumerate(played):
        ripple = envelope_ripple(audio, sr, f0)
        if ripple is not None:
            simulated.append(ripple)
        shown = ", ".join(f"{t:.3f} s {v:.2f}" for t, _, v in impacts[:12])
        soft = sum(1 for _, _, v in impacts[1:] if v < SOFT_IMPACT_M_S)
        print(f"episode {k}: {len(impacts)} impacts, {soft} later ones soft, "
              f"{buzz_impacts(impacts)} of a buzz, "
              f"ripple {'-' if ripple is None else f'{ripple:.1f}'}: {shown}")
    print(f"envelope ripple at {BUZZ_BAND_HZ[0]:.0f}-{BUZZ_BAND_HZ[1]:.0f} Hz, median (10-90 %): "
          f"real {spread(real)} (n {len(real)}), simulated "
          + (f"{spread(simulated)} (n {len(simulated)}), KS p {ks_2samp(real, simulated).pvalue:.3f}"
             if simulated else "- (no episode long enough after its loudest moment)"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
