"""Fit the simulated robot's sound chain to the real robot's recordings, and plot the fit.

Input (``--data``, default ``../shared/data/xylophone_psyonic/robot``): ``ref/*.wav`` (three
strikes of the real hand) and ``training_*/episode_*.wav`` (32 episodes of two real PPO runs).
Each recording is measured by :func:`musician_xylophone_psyonic.robot_sound.measure_recording`
(noise floor, servo noise, strikes, fundamental decay); digital silence (two episodes) is left
out. The fit, separately from the human targets:

* ``noise_db`` / ``noise_spread_db``: median and standard deviation of the recordings' floors;
* ``servo_noise_db``: median of their servo-noise levels;
* ``strike_gain``: the hardest strike of a grid of open-loop strikes of the simulated hand
  (every thumb move x every wrist move, held 1-3 steps) peaks at the real robot's loudest
  strike;
* ``servo_latency_s``: the real robot's earliest strikes (10th percentile of the first strike
  of each recording) against the simulated hand's earliest possible strike (the fastest
  candidate started at the first step, with no latency);
* ``rest_damping_per_s``: the recordings' fundamental decays split into mallet resting and
  lifted (:func:`~musician_xylophone_psyonic.robot_sound.split_decays`): median resting minus
  median lifted.

``--refine`` rounds (2) then measure the simulation with the fit and rescale ``strike_gain``
and ``rest_damping_per_s`` by the ratio of the recordings' figure to the simulation's (the
uncertain hand reaches less far than the bare one; a pressed mallet chatters on the bar rather
than resting throughout).

Then the simulation with the fitted values is measured the same way (the grid, ``--trials``
seeds per candidate, and pressed strikes for the resting decay) and both are written to
``musician_xylophone_psyonic/data/robot_calibration.json`` and plotted to
``docs/robot_calibration.png`` (noise floors, servo noise, strike peaks, first-strike times,
decay rates: real against simulated).

Run: ``python plugins/xylophone_psyonic/scripts/calibrate_robot.py [--data DIR] [--trials 2]``
(``--subsample-onsets``: fit for the config's ``subsample_onsets=True``; write it elsewhere with
``--out`` / ``--plot``, the package's file is the default's fit).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PACKAGE = HERE.parent / "musician_xylophone_psyonic"
DEFAULT_DATA = HERE.parents[2] / ".." / "shared" / "data" / "xylophone_psyonic" / "robot"
HOLD = (2, 3)


def robot_recordings(data: Path) -> list[tuple[Path, np.ndarray, int]]:
    """``(path, first channel, sample rate)`` of every real robot recording under ``data``: the
    reference strikes (``ref/*.wav``), then the training episodes (``training_*/episode_*.wav``)."""
    import soundfile

    files = sorted(data.glob("ref/*.wav")) + sorted(data.glob("training_*/episode_*.wav"))
    if not files:
        raise SystemExit(f"error: no robot recordings under {data}")
    out = []
    for path in files:
        y, sr = soundfile.read(path, dtype="float64", always_2d=True)
        out.append((path, y[:, 0], sr))
    return out


def real_measurements(data: Path) -> list[dict]:
    """Every non-silent recording of ``data`` measured (with its name)."""
    from musician_xylophone_psyonic.robot_sound import is_silent, measure_recording

    out = []
    for path, y, sr in robot_recordings(data):
        if sr != 44100:
            raise SystemExit(f"error: {path} is sampled at {sr} Hz, not 44100")
        if is_silent(y):  # read directly: musician's reader refuses silent files
            continue
        entry = measure_recording(y, 44100)
        entry["recording"] = str(path.relative_to(data))
        out.append(entry)
    return out


def strike_grid() -> list[list[tuple[int, int]]]:
    """Open-loop strikes from the first step: thumb move 0/1 (-20/-10 deg) for 1-3 steps with
    every wrist move, then back up."""
    grid = []
    for thumb in (0, 1):
        for wrist in range(7):
            for hold in (1, 2, 3):
                down = [(thumb, wrist)] * hold
                up = [(5, 6 - wrist)] * hold
                grid.append(down + up)
    return grid


def pressed_strikes() -> list[list[tuple[int, int]]]:
    """Strikes that keep the mallet on the bar (down and stay): the resting decay."""
    return [[(0, 3)] * 3, [(0, 2)] * 3, [(0, 3)] * 4]


def simulate(config, sequences, trials: int, lead: int = 0) -> list[dict]:
    """Measure the simulated episodes of every open-loop ``sequence`` (``trials`` seeds each)."""
    from musician_xylophone_psyonic.env import XylophoneEnv
    from musician_xylophone_psyonic.robot_sound import measure_recording

    env = XylophoneEnv("thumb_wrist", config=config)
    out = []
    for k, sequence in enumerate(sequences):
        for trial in range(trials):
            env.reset(seed=1000 * k + trial)
            actions = [HOLD] * lead + list(sequence)
            done, step = False, 0
            while not done:
                _, _, done, _, _ = env.step(actions[step] if step < len(actions) else HOLD)
                step += 1
            entry = measure_recording(env.episode_audio(), env.sample_rate, config)
            entry["sequence"] = k
            out.append(entry)
    env.close()
    return out


def peaks(entries: list[dict]) -> list[float]:
    return [p for e in entries for p in e["strike_peaks"]]


def first_times(entries: list[dict]) -> list[float]:
    return [e["strike_times_s"][0] for e in entries if e["strike_times_s"]]


def summary(entries: list[dict], resting: list[dict] | None = None) -> dict:
    """The figures the fit compares (real or simulated)."""
    from musician_xylophone_psyonic.robot_sound import split_decays

    floors = [e["floor_db"] for e in entries]
    servo = [e["servo_db"] for e in entries]
    p = peaks(entries)
    if resting is None:
        lifted, rest = split_decays([e["decay_per_s"] for e in entries])
    else:
        lifted = [e["decay_per_s"] for e in entries if e["decay_per_s"]]
        rest = [e["decay_per_s"] for e in resting if e["decay_per_s"]]
    return {"recordings": len(entries), "floor_db_median": float(np.median(floors)),
            "floor_db_std": float(np.std(floors)),
            "floor_db_10_90": [float(v) for v in np.percentile(floors, [10, 90])],
            "servo_db_median": float(np.median(servo)),
            "peak_range": [float(min(p)), float(max(p))] if p else None,
            "peak_5_95": [float(v) for v in np.percentile(p, [5, 95])] if p else None,
            "first_strike_s_10th": float(np.percentile(first_times(entries), 10))
            if first_times(entries) else None,
            "decay_lifted_per_s_median": float(np.median(lifted)) if lifted else None,
            "decay_resting_per_s_median": float(np.median(rest)) if rest else None,
            "decays_lifted": [float(v) for v in lifted], "decays_resting": [float(v) for v in rest]}


def plot(real: list[dict], sim: list[dict], sim_rest: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from musician_xylophone_psyonic.robot_sound import split_decays

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    ax = axes[0]
    ax.hist([e["floor_db"] for e in real], bins=12, alpha=0.6, label="real floor")
    ax.hist([e["floor_db"] for e in sim], bins=12, alpha=0.6, label="sim floor")
    ax.hist([e["servo_db"] for e in real], bins=12, alpha=0.6, label="real servo")
    ax.hist([e["servo_db"] for e in sim], bins=12, alpha=0.6, label="sim servo")
    ax.set_xlabel("dB re full scale")
    ax.set_title("noise floor and servo noise")
    ax.legend(fontsize=7)
    ax = axes[1]
    ax.hist(peaks(real), bins=np.linspace(0, 1, 21), alpha=0.6, label="real strikes")
    ax.hist(peaks(sim), bins=np.linspace(0, 1, 21), alpha=0.6, label="sim grid")
    ax.set_xlabel("strike peak")
    ax.set_title("achievable peak range")
    ax.legend(fontsize=7)
    ax = axes[2]
    ax.hist(first_times(real), bins=np.linspace(0, 2, 41), alpha=0.6, label="real")
    ax.hist(first_times(sim), bins=np.linspace(0, 2, 41), alpha=0.6,
            label="sim (strike from step 0)")
    ax.set_xlabel("first strike (s)")
    ax.set_title("strike-to-sound latency")
    ax.legend(fontsize=7)
    lifted, rest = split_decays([e["decay_per_s"] for e in real])
    sim_lifted = [e["decay_per_s"] for e in sim if e["decay_per_s"]]
    sim_resting = [e["decay_per_s"] for e in sim_rest if e["decay_per_s"]]
    plot_decays(axes[3], (lifted, rest, sim_lifted, sim_resting), "decay, mallet lifted / resting")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_decays(ax, groups: tuple[list[float], ...], title: str) -> None:
    """Fundamental decays (1/s) on a log axis, one column of jittered points per group: real
    lifted, real resting, simulated lifted, simulated resting."""
    for k, values in enumerate(groups):
        jitter = np.random.default_rng(k).uniform(-0.15, 0.15, len(values))
        ax.scatter(np.full(len(values), k) + jitter, values, s=12)
    ax.set_yscale("log")
    ax.set_xticks(range(4), ["real\nlifted", "real\nresting", "sim\nlifted", "sim\nresting"])
    ax.set_ylabel("fundamental decay (1/s)")
    ax.set_title(title)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--refine", type=int, default=2,
                        help="rounds that rescale strike_gain and rest_damping_per_s to the "
                             "recordings after measuring the fitted simulation")
    parser.add_argument("--subsample-onsets", action="store_true",
                        help="fit with the config's subsample_onsets=True (impacts at their "
                             "continuous contact time; default: the config's default, False)")
    parser.add_argument("--contact-merge-s", type=float, default=None, metavar="S",
                        help="fit with the config's contact_merge_s=S (a contact that begins "
                             "within S of the last one's end continues it; default: the "
                             "config's default, 0)")
    parser.add_argument("--out", type=Path, default=PACKAGE / "data" / "robot_calibration.json")
    parser.add_argument("--plot", type=Path, default=HERE.parent / "docs" / "robot_calibration.png")
    args = parser.parse_args()

    from musician_xylophone_psyonic.config import XylophoneConfig

    real = real_measurements(args.data.resolve())
    measured = summary(real)
    # the simulated hand's own reach, with no robot sound chain on it yet
    base = dataclasses.replace(XylophoneConfig(), subsample_onsets=True) if args.subsample_onsets \
        else XylophoneConfig()
    if args.contact_merge_s is not None:
        if not 0.0 <= args.contact_merge_s <= 0.1:
            raise SystemExit(f"error: --contact-merge-s must lie in 0..0.1 s, got {args.contact_merge_s}")
        base = dataclasses.replace(base, contact_merge_s=args.contact_merge_s)
    bare = dataclasses.replace(base, strike_gain=1.0, servo_latency_s=0.0,
                               servo_latency_jitter_s=0.0)
    bare_sim = simulate(bare, strike_grid(), 1)
    fit = {"noise_db": round(measured["floor_db_median"], 1),
           "noise_spread_db": round(measured["floor_db_std"], 1),
           "servo_noise_db": round(measured["servo_db_median"], 1),
           "strike_gain": round(measured["peak_range"][1] / max(peaks(bare_sim)), 3),
           "servo_latency_s": round(max(0.0, measured["first_strike_s_10th"]
                                        - float(np.min(first_times(bare_sim)))), 3),
           "rest_damping_per_s": round(measured["decay_resting_per_s_median"]
                                       - measured["decay_lifted_per_s_median"], 1)}
    for _ in range(args.refine + 1):
        fitted = dataclasses.replace(base, **fit)
        sim = simulate(fitted, strike_grid(), args.trials)
        sim_rest = simulate(fitted, pressed_strikes(), args.trials, lead=3)
        simulated = summary(sim, resting=sim_rest)
        if _ == args.refine:
            break
        # the uncertain hand reaches less than the bare one, and a pressed mallet chatters
        # instead of resting throughout: scale both to the recordings' figures and measure again
        fit["strike_gain"] = round(fit["strike_gain"] * measured["peak_range"][1]
                                   / simulated["peak_range"][1], 3)
        extra_real = measured["decay_resting_per_s_median"] - measured["decay_lifted_per_s_median"]
        extra_sim = (simulated["decay_resting_per_s_median"]
                     - simulated["decay_lifted_per_s_median"])
        fit["rest_damping_per_s"] = round(fit["rest_damping_per_s"] * extra_real
                                          / max(extra_sim, 1e-3), 1)
    result = {"source": "../shared/data/xylophone_psyonic/robot (jiaweiz9/Learning-Tone), key B, "
                        "real Psyonic hand",
              "subsample_onsets": bool(base.subsample_onsets),
              "contact_merge_s": float(base.contact_merge_s),
              "fit": fit, "measured": measured, "simulated_with_fit": simulated,
              "bare_simulation": {"max_peak": float(max(peaks(bare_sim))),
                                  "earliest_strike_s": float(np.min(first_times(bare_sim)))},
              "recordings": real}
    args.out.write_text(json.dumps(result, indent=1), encoding="utf-8")
    plot(real, sim, sim_rest, args.plot)
    print(json.dumps({"fit": fit, "real": {k: v for k, v in measured.items()
                                           if not k.startswith("decays_")},
                      "sim": {k: v for k, v in simulated.items() if not k.startswith("decays_")}},
                     indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
