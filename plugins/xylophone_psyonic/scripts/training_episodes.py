"""The simulated hand's episodes during PPO training, measured as the real robot's are.

The real robot's 32 training episodes (``../shared/data/xylophone_psyonic/robot/training_*/
episode_N.wav``) were recorded during two real PPO runs, one episode every 2000 training steps
(``N``), up to step 36000 in one run and 28000 in the other. ``calibrate_robot.py`` fits the sound
chain to them and compares the fit with a grid of open-loop strikes started from rest; the grid
cannot show what a policy that is still learning plays (soft grazes, strikes from a half-raised
mallet, the mallet left on the bar). This script records what the simulated hand plays in the
real recordings' situation: one training episode every ``--every`` steps of PPO runs of the
plugin's learner (``--learner``, default ``ppo_authors``, the authors' repository configuration
that the real runs used), each run with its own seed and stopped after its last recorded step
(``--last-steps``, default 36000 and 28000 as the two real runs). The training is the learner's
own, on one environment in this process (``n_envs`` 1, so that each episode's audio can be read
when it ends) and without checkpoint trials (they do not change the training).

Each episode, real or simulated, is measured by
:func:`musician_xylophone_psyonic.robot_sound.measure_recording` and the sets are summarised by
``calibrate_robot.summary`` (noise floor, servo noise, strike peaks, first strikes, decays with the
mallet lifted and resting, split as the real ones are), and each figure's real and simulated
values are compared by a two-sample Kolmogorov-Smirnov test. Written: ``--out`` (JSON: the three
summaries and every simulated episode's measures) and ``--plot`` (the real training episodes
against the simulated ones: floors, strike peaks beside calibrate_robot's open-loop grid,
simulated again, first strikes, decays).

Run: ``python plugins/xylophone_psyonic/scripts/training_episodes.py [--seeds 0 1]
[--last-steps 36000 28000] [--every 2000] [--set KEY=VALUE] [--out FILE.json] [--plot FILE.png]``
(about 2.5 min of one core for the default 64 000 training steps).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from calibrate_robot import (DEFAULT_DATA, first_times, peaks, plot_decays, real_measurements,
                             simulate, strike_grid, summary)
from mallet_buzz import buzz_summary


class EnoughEpisodes(Exception):
    """Raised by the recording environment once the run's last episode is recorded."""


def record_training(learner_name: str, seed: int, last_step: int, every: int,
                    target: str = "amp06_013.wav",
                    overrides: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """Train ``learner_name`` with ``seed`` on one environment and measure the first training
    episode that ends at or after each multiple of ``every`` steps, up to ``last_step``; each
    entry is :func:`measure_recording`'s dict with its ``step``, ``seed`` and ``impacts`` (the
    contact tracker's, ``[time s, speed m/s]``, as ``mallet_buzz.buzz_summary`` reads them). ``overrides``
    (config key -> value, as ``--set`` gives them) change the learner's configuration."""
    from musician.config import build_config
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.registry import PluginRegistry
    from musician.types import Audio, Target
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import read_reference
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm
    from musician_xylophone_psyonic.robot_sound import measure_recording

    info = PluginRegistry().get("xylophone_psyonic")
    config = build_config(XylophoneConfig, info.learner_config(learner_name), overrides or {},
                          {"n_envs": 1, "checkpoint_every_steps": 0, "twinkle": False},
                          plugin="xylophone_psyonic")
    xylophone, arm = Xylophone(config), PsyonicArm(config)
    world = World(MujocoBackend(), xylophone, arm, seed=seed, timestep_s=config.timestep_s)
    learner = info.learner_class(learner_name)(config, xylophone, arm, StrikePercepts(config))
    recorded: list[dict[str, Any]] = []
    make_env = learner.make_env

    def recording_env(world_: Any, target_audio: Audio) -> Any:
        env = make_env(world_, target_audio)
        step = env.step
        steps, due = [0], [every]

        def recording_step(action: Any):
            out = step(action)
            steps[0] += 1
            if out[2] and steps[0] >= due[0]:  # an episode ended past the next mark
                entry = measure_recording(env.episode_audio(), env.sample_rate, config)
                entry.update(step=due[0], seed=seed, impacts=[  # (time s, speed m/s) synthesised
                    [round(t, 5), round(v, 4)] for t, _, v in env.instrument.tracker.impacts])
                recorded.append(entry)
                due[0] = (steps[0] // every + 1) * every
                if due[0] > last_step:
                    raise EnoughEpisodes
            return out

        env.step = recording_step
        return env

    learner.make_env = recording_env
    audio = Audio(read_reference(target, 44100).astype(np.float32))
    with tempfile.TemporaryDirectory(prefix="xylophone-training-episodes-") as workdir:
        try:  # the learner's resume file goes to the temporary workdir
            learner.explore(world, Target(audio, ()),
                            RunContext(seed, np.random.default_rng(seed), SILENT, Path(workdir)))
        except EnoughEpisodes:
            pass
    world.close()
    return recorded


def compared(real: list[dict], simulated: list[dict]) -> dict[str, dict[str, float]]:
    """Per figure (noise floor, servo noise, strike peaks, first strikes, decays): both medians
    and the two-sample Kolmogorov-Smirnov test of the real against the simulated values
    (``scipy.stats.ks_2samp``; a small ``p`` says the two sets differ)."""
    from scipy.stats import ks_2samp

    def values(entries: list[dict], name: str) -> list[float]:
        if name == "strike_peaks":
            return peaks(entries)
        if name == "first_strike_s":
            return first_times(entries)
        return [float(e[name]) for e in entries if e[name] is not None]

    out = {}
    for name in ("floor_db", "servo_db", "strike_peaks", "first_strike_s", "decay_per_s"):
        a, b = values(real, name), values(simulated, name)
        test = ks_2samp(a, b)
        out[name] = {"real_median": float(np.median(a)), "sim_median": float(np.median(b)),
                     "real_n": len(a), "sim_n": len(b), "ks_statistic": float(test.statistic),
                     "ks_p": float(test.pvalue)}
    return out


def plot(real: list[dict], training: list[dict], grid_peaks: list[float], out: Path) -> None:
    """Floors, strike peaks, first strikes and decays: real episodes against simulated ones."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from musician_xylophone_psyonic.robot_sound import split_decays

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    ax = axes[0]
    bins = np.linspace(-75, -40, 22)
    ax.hist([e["floor_db"] for e in real], bins=bins, alpha=0.6, label="real floor")
    ax.hist([e["floor_db"] for e in training], bins=bins, alpha=0.6, label="sim floor")
    ax.set_xlabel("dB re full scale")
    ax.set_title("noise floor")
    ax.legend(fontsize=7)
    ax = axes[1]
    bins = np.linspace(0, 1, 21)
    ax.hist(peaks(real), bins=bins, alpha=0.6, density=True, label="real episodes")
    ax.hist(peaks(training), bins=bins, alpha=0.6, density=True, label="sim training episodes")
    ax.hist(grid_peaks, bins=bins, histtype="step", color="k", density=True,
            label="sim open-loop grid")
    ax.set_xlabel("strike peak")
    ax.set_title("strike peaks (density)")
    ax.legend(fontsize=7)
    ax = axes[2]
    bins = np.linspace(0, 2, 41)
    ax.hist(first_times(real), bins=bins, alpha=0.6, label="real")
    ax.hist(first_times(training), bins=bins, alpha=0.6, label="sim training")
    ax.set_xlabel("first strike (s)")
    ax.set_title("first strike of each episode")
    ax.legend(fontsize=7)
    plot_decays(axes[3], (*split_decays([e["decay_per_s"] for e in real]),
                          *split_decays([e["decay_per_s"] for e in training])),
                "decay after the last strike")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--learner", default="ppo_authors")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--last-steps", type=int, nargs="+", default=[36000, 28000],
                        help="each run's last recorded step, one per seed")
    parser.add_argument("--every", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=Path("training_episodes.json"))
    parser.add_argument("--plot", type=Path, default=Path("training_episodes.png"))
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help="a config field for the training runs and the grid (JSON value), "
                             "e.g. contact_merge_s=0.005; repeatable")
    args = parser.parse_args()
    if len(args.last_steps) != len(args.seeds) or args.every < 1:
        parser.error("give one --last-steps per seed, and --every >= 1")

    from musician.config import build_config, parse_set_options
    from musician.errors import MusicianError
    from musician_xylophone_psyonic.config import XylophoneConfig

    try:  # each value parsed and checked against its field, as musician run --set does
        overrides = parse_set_options(args.sets)
        grid_config = build_config(XylophoneConfig, overrides, plugin="xylophone_psyonic")
    except MusicianError as exc:
        parser.error(f"--set: {exc.message}")
    real = [e for e in real_measurements(args.data.resolve())
            if e["recording"].startswith("training_")]
    training = []
    for seed, last in zip(args.seeds, args.last_steps):
        training += record_training(args.learner, seed, last, args.every, overrides=overrides)
    grid = simulate(grid_config, strike_grid(), 2)  # calibrate_robot's grid
    result = {"learner": args.learner, "seeds": args.seeds, "last_steps": args.last_steps,
              "every": args.every, "overrides": overrides,
              "real_training_episodes": summary(real),
              "simulated_training_episodes": summary(training),
              "open_loop_grid": summary(grid),
              "real_against_training": compared(real, training),
              "real_against_grid": compared(real, grid),
              "episodes": training}
    args.out.write_text(json.dumps(result, indent=1), encoding="utf-8")
    plot(real, training, peaks(grid), args.plot)
    brief = {name: {k: v for k, v in result[name].items() if not k.startswith("decays_")}
             for name in ("real_training_episodes", "simulated_training_episodes")}
    print(json.dumps({**brief, "open_loop_grid": {k: result["open_loop_grid"][k]
                                                   for k in ("peak_range", "peak_5_95")}},
                     indent=1))
    print("impacts of the training episodes:", json.dumps(buzz_summary(
        [[(t, None, v) for t, v in e["impacts"]] for e in training])))
    for name in ("real_against_training", "real_against_grid"):
        print(name)
        for figure, row in result[name].items():
            print(f"  {figure:15s} median real {row['real_median']:8.3f} (n {row['real_n']:3d})  "
                  f"sim {row['sim_median']:8.3f} (n {row['sim_n']:3d})  KS {row['ks_statistic']:.2f}, "
                  f"p {row['ks_p']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
