"""Benchmark of the xylophone_psyonic plugin.

Prints, measured in the same run:

1. raw ``mj_step`` of the environment's MuJoCo model (steps/s and the equivalent 30 Hz
   environment steps/s: 20 physics steps each);
2. environment steps/s without the audio reward (physics, servos, contact tracking only);
3. environment steps/s with the audio reward (step-wise synthesis, Eq. 3-8);
4. milliseconds per 2-s episode with every reward (Eq. 3-8), the target being <= 40 ms;
5. a short PPO training (``--short-steps``, 9000 by default) with one environment and with
   ``n_envs`` = 2 (environment 0 in the main process, environment 1 in a worker), and their ratio
   (both cores against one); and one PPO
   update with torch's distribution checks and without them (as the learner trains);
6. the wall time of a pipeline run (training, checkpoint trials, evaluation episodes, Twinkle)
   against the real robot's time for the same episodes (2 s of audio each plus ``reset_s`` of
   reset), the target for the default run being <= 150 s. ``--default-run`` runs the default
   ``musician run --plugin xylophone_psyonic`` here; ``--run-dir DIR`` reads a finished run
   directory (meta.json, metrics.json) instead; without either a short pipeline is run.

``--phases`` instead runs the default pipeline in this process and prints, per phase (rollouts,
PPO updates, checkpoint trials, resume checkpoints, evaluation episodes and Twinkle, evaluator,
the rest), its wall seconds, the main process's CPU seconds and the training workers' CPU
seconds (from ``/proc``), and an estimate of the wall time on an idle 2-core machine: the main
process's CPU plus, during the rollouts, the busier worker's CPU (the main process waits for
the workers, which step in parallel), and never less than all the processes' CPU shared by the
2 cores (with ``n_envs`` > 2 there are more processes than cores). Training environment 0 steps
in the main process while the worker steps the other (``parallel.main_first_vec_env``): its
CPU is shown on its own row (``... / env 0 in main``), and the enclosing phase's estimate is the rest of the main process's
CPU plus the longer of environment 0's and the busier worker's. The workers play the checkpoint
trials during the PPO updates (``trials.send_trial_to_workers``): that phase's estimate is the
longer of the update's and the busier worker's CPU, and the "checkpoint trials" row is what is
left, the main process waiting for them. On a shared, busy machine the wall clock is inflated by
the other processes; the CPU seconds are not (much). ``--phases --set KEY=VALUE`` (repeatable,
JSON values) times a candidate configuration the same way.

Run: ``python benchmarks/bench_xylophone_psyonic.py [--default-run | --run-dir runs/... | --phases [--set KEY=VALUE]]``
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def env_rate(audio_reward: bool, steps: int = 2250) -> float:
    """Environment steps per second with random actions."""
    from musician_xylophone_psyonic.env import XylophoneEnv

    env = XylophoneEnv("thumb_wrist", audio_reward=audio_reward)
    env.action_space.seed(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, done, _, _ = env.step(env.action_space.sample())
        if done:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def episode_ms(episodes: int = 20) -> tuple[float, float]:
    """Milliseconds per 2-s thumb-wrist episode with every reward, random actions: wall clock
    and this process's CPU time (the latter is what a shared, busy machine does not inflate)."""
    from musician_xylophone_psyonic.env import XylophoneEnv

    env = XylophoneEnv("thumb_wrist")
    env.action_space.seed(0)
    env.reset(seed=0)
    start, cpu = time.perf_counter(), time.process_time()
    for k in range(episodes):
        env.reset(seed=k)
        done = False
        while not done:
            _, _, done, _, _ = env.step(env.action_space.sample())
    wall_ms = (time.perf_counter() - start) / episodes * 1000.0
    cpu_ms = (time.process_time() - cpu) / episodes * 1000.0
    env.close()
    return wall_ms, cpu_ms


def training_wall_s(n_envs: int, steps: int) -> float:
    """Wall seconds of ``steps`` PPO training steps (Table III, default checkpoints) on the
    default reference with ``n_envs`` environments."""
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.types import Audio, Target
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import read_reference
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.learner import PPOLearner
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm
    import tempfile

    config = XylophoneConfig(train_steps=steps, n_envs=n_envs)
    xylophone, arm = Xylophone(config), PsyonicArm(config)
    world = World(MujocoBackend(), xylophone, arm, seed=0, timestep_s=config.timestep_s)
    learner = PPOLearner(config, xylophone, arm, StrikePercepts(config))
    target = Audio(read_reference("amp06_013.wav", 44100).astype(np.float32))
    with tempfile.TemporaryDirectory() as workdir:
        ctx = RunContext(0, np.random.default_rng(0), SILENT, Path(workdir))
        start = time.perf_counter()
        learner.explore(world, Target(target, ()), ctx)
        return time.perf_counter() - start


def update_seconds(repeats: int = 4) -> tuple[float, float]:
    """Median wall seconds of one PPO update (Table III: 20 epochs x 10 minibatches of 100 on
    1000 steps) with torch's distribution argument checks and without them (what the learner
    trains with, :mod:`~musician_xylophone_psyonic.fast_torch`), alternating in this process on
    the same rollout, one thread."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import XylophoneEnv

    torch.set_num_threads(1)
    config = XylophoneConfig()
    env = XylophoneEnv("thumb_wrist")
    arch = list(config.net_arch)
    model = PPO("MlpPolicy", env, n_steps=config.n_steps, batch_size=config.batch_size,
                n_epochs=config.n_epochs, learning_rate=config.learning_rate,
                policy_kwargs={"net_arch": {"pi": arch, "vf": arch}, "activation_fn": torch.nn.Tanh},
                seed=0, device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=config.n_steps)  # one rollout (and one update) to train on
    times: dict[bool, list[float]] = {True: [], False: []}
    try:
        for k in range(2 * repeats):
            checks = k % 2 == 0
            torch.distributions.Distribution.set_default_validate_args(checks)
            start = time.perf_counter()
            model.train()
            times[checks].append(time.perf_counter() - start)
    finally:
        torch.distributions.Distribution.set_default_validate_args(__debug__)
        env.close()
    return float(np.median(times[True])), float(np.median(times[False]))


def default_run(out: Path) -> Path:
    """Run the default ``musician run --plugin xylophone_psyonic`` into ``out``."""
    import subprocess
    import sys

    subprocess.run([sys.executable, "-m", "musician.cli", "run", "--plugin", "xylophone_psyonic",
                    "--out", str(out), "--quiet"], check=True)
    return out


def raw_rate(steps: int = 60000) -> tuple[float, int]:
    """Raw ``mj_step`` per second of the same model; also the physics steps per env step."""
    import mujoco

    from musician_xylophone_psyonic.env import XylophoneEnv

    env = XylophoneEnv("thumb_wrist")
    env.reset(seed=0)
    model, data = env.backend.native
    start = time.perf_counter()
    mujoco.mj_step(model, data, steps)
    rate = steps / (time.perf_counter() - start)
    per_env = env.config.steps_per_control
    env.close()
    return rate, per_env


def pipeline_figures(run_dir: Path | None) -> dict:
    """Wall time and episode counts of a run (read, or a short run made here)."""
    if run_dir is not None:
        meta = json.loads((run_dir / "meta.json").read_text())
        metrics = json.loads((run_dir / "metrics.json").read_text())
        config = json.loads((run_dir / "config.json").read_text())
        wall = float(meta.get("wall_time_s") or meta.get("wall_s") or meta.get("elapsed_s"))
        return {"wall_s": wall, "train_episodes": metrics["train_episodes"],
                "eval_episodes": metrics["eval_episodes"],
                "trial_episodes": metrics.get("trial_episodes", 0),
                "twinkle_s": config["twinkle_notes"] * config["note_interval_s"] if config["twinkle"] else 0.0,
                "reset_s": config["reset_s"], "episode_s": config["episode_s"], "source": str(run_dir)}
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.types import Audio, Target
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import read_reference
    from musician_xylophone_psyonic.instrument import Xylophone
    from musician_xylophone_psyonic.learner import PPOLearner
    from musician_xylophone_psyonic.percepts import StrikePercepts
    from musician_xylophone_psyonic.robot import PsyonicArm

    config = XylophoneConfig(train_steps=4500, eval_episodes=20, twinkle_notes=14)
    start = time.perf_counter()
    xylophone, arm = Xylophone(config), PsyonicArm(config)
    world = World(MujocoBackend(), xylophone, arm, seed=0, timestep_s=config.timestep_s)
    learner = PPOLearner(config, xylophone, arm, StrikePercepts(config))
    target = Audio(read_reference("amp06_013.wav", 44100).astype(np.float32))
    with tempfile.TemporaryDirectory(prefix="bench_xylophone_") as workdir:  # its checkpoint, not in the cwd
        ctx = RunContext(0, np.random.default_rng(0), SILENT, Path(workdir))
        learner.explore(world, Target(target, ()), ctx)
        learner.fit(None, ctx)
        learner.perform(world, learner.plan(Target(target, ())), ctx)
        wall = time.perf_counter() - start
    return {"wall_s": wall, "train_episodes": learner.report()["train_episodes"],
            "eval_episodes": config.eval_episodes,
            "trial_episodes": learner.report()["trial_episodes"],
            "twinkle_s": config.twinkle_notes * config.note_interval_s,
            "reset_s": config.reset_s, "episode_s": config.episode_s,
            "source": "short pipeline (4500 training steps) run here"}


_LAST_CPU_S: dict[int, float] = {}
OVERLAP = " / env 0 in main"
"""Suffix of the phases that are environment 0's work in the main process (parallel.py)."""


def _process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (``/proc/PID/stat``); once it has ended, the
    last figure read."""
    import os

    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except FileNotFoundError:
        return _LAST_CPU_S.get(pid, 0.0)
    _LAST_CPU_S[pid] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return _LAST_CPU_S[pid]


class PhaseClock:
    """Wall, main-process CPU and worker CPU seconds of the pipeline's phases."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self.worker_cpu: dict[str, list[float]] = {}
        self.workers: list[int] = []

    def wrap(self, owner: Any, name: str, phase: str, overlapping: bool = False) -> None:
        """Time every call of ``owner.name`` as ``phase``; a timed call inside it (a checkpoint
        trial inside a rollout, say) counts for its own phase only. ``overlapping``: the call is
        environment 0's work in the main process, which runs while the workers step; it counts
        as ``"<enclosing phase> / env 0 in main"``, and the enclosing phase's idle estimate
        takes the longer of it and the busier worker (they run at once)."""
        import functools

        original = getattr(owner, name)
        clock = self
        stack: list[list[float]] = self.__dict__.setdefault("_stack", [])
        names: list[str] = self.__dict__.setdefault("_names", [])

        def now() -> list[float]:
            if overlapping:  # the workers' CPU meanwhile stays with the enclosing phase
                return [time.perf_counter(), time.process_time()] + [0.0] * len(clock.workers)
            return [time.perf_counter(), time.process_time()] + [_process_cpu_s(p) for p in clock.workers]

        @functools.wraps(original)
        def timed(*args, **kwargs):
            if phase == "rollouts" and not clock.workers and hasattr(args[1], "processes"):
                clock.workers = [p.pid for p in args[1].processes]
            start = now()
            stack.append([0.0] * len(start))  # time spent in nested timed calls
            own_phase = f"{names[-1] if names else 'rest'}{OVERLAP}" if overlapping else phase
            names.append(own_phase)
            try:
                return original(*args, **kwargs)
            finally:
                end = now()
                names.pop()
                inner = stack.pop()
                spent = [b - a for a, b in zip(start, end)]
                own = [x - y for x, y in zip(spent, inner)]
                if stack:
                    stack[-1] = [x + y for x, y in zip(stack[-1], spent)]
                clock.wall[own_phase] = clock.wall.get(own_phase, 0.0) + own[0]
                clock.cpu[own_phase] = clock.cpu.get(own_phase, 0.0) + own[1]
                totals = clock.worker_cpu.setdefault(own_phase, [0.0] * len(own[2:]))
                for i, x in enumerate(own[2:]):
                    totals[i] += x

        setattr(owner, name, timed)


IDLE_CORES = 2
"""Cores of the idle machine the estimate is for (the target's 2-core machine)."""


def phase_figures(out: Path, overrides: dict | None = None) -> None:
    """Run the default pipeline (with ``overrides``, config field -> value, e.g. a learner
    candidate's) in this process with every phase timed; print the table."""
    from stable_baselines3 import PPO

    from musician.registry import PluginRegistry
    from musician.runner import run
    from musician_xylophone_psyonic.evaluator import StrikeEvaluator
    from musician_xylophone_psyonic.learner import CheckpointSelector, PPOLearner
    from musician_xylophone_psyonic.resume import TrainingCheckpoint

    clock = PhaseClock()
    clock.wrap(PPO, "collect_rollouts", "rollouts")
    clock.wrap(PPO, "train", "PPO updates")
    from musician_xylophone_psyonic.fast_ppo import FastPPO

    clock.wrap(FastPPO, "train", "PPO updates")  # the learner's PPO (its own train)
    clock.wrap(CheckpointSelector, "trial_reward", "checkpoint trials")
    clock.wrap(CheckpointSelector, "collect_pending", "checkpoint trials")  # waiting for them
    clock.wrap(TrainingCheckpoint, "save", "resume checkpoints")
    clock.wrap(PPOLearner, "perform", "evaluation + Twinkle")
    clock.wrap(StrikeEvaluator, "evaluate", "evaluator")
    from musician_xylophone_psyonic.trials import WorkerEnv

    clock.wrap(WorkerEnv, "play_trials", "", overlapping=True)  # environment 0's share
    from musician_xylophone_psyonic import parallel

    start_workers = parallel.training_envs

    def training_envs(*args, **kwargs):  # the workers' start-up (imports, scenes) counts here
        w, c = time.perf_counter(), time.process_time()
        env = start_workers(*args, **kwargs)
        if hasattr(env, "local_step"):  # environment 0 steps in the main process
            clock.wrap(env, "local_step", "", overlapping=True)
        clock.workers = [p.pid for p in env.processes]
        clock.wall["worker start"] = time.perf_counter() - w
        clock.cpu["worker start"] = time.process_time() - c
        clock.worker_cpu["worker start"] = [_process_cpu_s(p) for p in clock.workers]
        return env

    parallel.training_envs = training_envs
    registry = PluginRegistry()
    w0, c0 = time.perf_counter(), time.process_time()
    run(registry, "xylophone_psyonic", [dict(overrides or {})], 0, out)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    clock.wall["rest"] = wall - sum(clock.wall.values())
    clock.cpu["rest"] = cpu - sum(clock.cpu.values())
    print(f"{'phase':22s} {'wall s':>8s} {'main CPU s':>11s} {'workers CPU s':>16s} {'idle est. s':>12s}")
    idle_total = 0.0
    for phase in clock.wall:
        workers = clock.worker_cpu.get(phase, [])
        shown = " + ".join(f"{x:.1f}" for x in workers) if workers else "-"
        if phase.endswith(OVERLAP):  # counted in its enclosing phase's estimate
            print(f"{phase:22s} {clock.wall[phase]:8.1f} {clock.cpu[phase]:11.1f} {shown:>16s} {'(above)':>12s}")
            continue
        local = clock.cpu.get(phase + OVERLAP, 0.0)
        idle = clock.cpu[phase] + max(max(workers) if workers else 0.0, local)
        if phase == "PPO updates":  # the workers play the deferred trials meanwhile
            idle = max(clock.cpu[phase], max(workers) if workers else 0.0)
        # more processes than the machine's cores (n_envs > 2): they share the cores
        idle = max(idle, (clock.cpu[phase] + local + sum(workers)) / IDLE_CORES)
        idle_total += idle
        print(f"{phase:22s} {clock.wall[phase]:8.1f} {clock.cpu[phase]:11.1f} {shown:>16s} {idle:12.1f}")
    worker_total = sum(sum(v) for v in clock.worker_cpu.values())
    print(f"{'total':22s} {wall:8.1f} {cpu:11.1f} {worker_total:16.1f} {idle_total:12.1f}")
    print(f"default run: {wall:.1f} s wall, {cpu + worker_total:.1f} s CPU; estimated on an idle "
          f"2-core machine {idle_total:.1f} s (target <= 150 s)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-dir", type=Path, default=None)
    parser.add_argument("--default-run", action="store_true",
                        help="run the default pipeline here and time it")
    parser.add_argument("--short-steps", type=int, default=9000)
    parser.add_argument("--phases", action="store_true",
                        help="only: the default run in this process, timed phase by phase")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="with --phases: a config override (JSON value), repeatable")
    args = parser.parse_args()
    if args.overrides and not args.phases:
        parser.error("--set applies only with --phases")
    if args.phases:
        import tempfile

        overrides = {}
        for item in args.overrides:
            key, sep, value = item.partition("=")
            try:
                overrides[key] = json.loads(value)
            except json.JSONDecodeError:
                parser.error(f"--set {item!r}: expected KEY=VALUE with a JSON value")
            if not sep or not key:
                parser.error(f"--set {item!r}: expected KEY=VALUE")
        phase_figures(Path(tempfile.mkdtemp(prefix="bench_xylophone_")) / "run", overrides)
        return 0
    raw, per_env = raw_rate()
    without = env_rate(False)
    with_audio = env_rate(True)
    print(f"raw mj_step:                {raw:12.0f} steps/s  = {raw / per_env:8.0f} env steps/s "
          f"({per_env} physics steps per 30 Hz step)")
    print(f"env, no audio reward:       {without:12.0f} env steps/s  ({without / (raw / per_env):.2f} x raw)")
    print(f"env, with audio reward:     {with_audio:12.0f} env steps/s  ({with_audio / (raw / per_env):.2f} x raw, "
          f"{with_audio / without:.2f} x no-audio)")
    real_time_factor = with_audio / 30.0 * (2.0 / 1.5)
    print(f"env real-time factor:       {real_time_factor:12.1f} x (a 2-s episode of 45 steps)")
    ms, cpu_ms = episode_ms()
    print(f"2-s episode, every reward:  {ms:12.1f} ms wall, {cpu_ms:.1f} ms CPU (target <= 40 ms: "
          f"{'met' if ms <= 40 else 'NOT met'} on the wall clock)")
    one = training_wall_s(1, args.short_steps)
    two = training_wall_s(2, args.short_steps)
    print(f"PPO {args.short_steps} steps:        {one:8.1f} s with 1 env, {two:.1f} s with 2 envs "
          f"(env 0 in the main process, env 1 in a worker; {one / two:.2f} x)")
    checked, unchecked = update_seconds()
    print(f"one PPO update (20 x 10 x 100): {checked:.2f} s with torch's distribution checks, "
          f"{unchecked:.2f} s without (the learner's; {checked / unchecked:.2f} x)")
    run_dir = args.run_dir
    if args.default_run:
        import tempfile

        run_dir = default_run(Path(tempfile.mkdtemp(prefix="bench_xylophone_")) / "run")
    fig = pipeline_figures(run_dir)
    episodes = fig["train_episodes"] + fig["eval_episodes"] + fig["trial_episodes"]
    robot_s = episodes * (fig["episode_s"] + fig["reset_s"]) + fig["twinkle_s"]
    print(f"pipeline ({fig['source']}): {fig['wall_s']:.1f} s wall for {fig['train_episodes']} "
          f"training + {fig['trial_episodes']} checkpoint-trial + {fig['eval_episodes']} "
          "evaluation episodes + Twinkle")
    print(f"real robot, same episodes:  {robot_s:.1f} s ({fig['episode_s']:.0f} s + "
          f"{fig['reset_s']:.0f} s reset each, plus {fig['twinkle_s']:.0f} s of Twinkle)")
    print(f"simulation speed-up:        {robot_s / fig['wall_s']:.1f} x the real robot")
    if run_dir is not None:
        print(f"default run wall time:      {fig['wall_s']:.1f} s (target <= 150 s: "
              f"{'met' if fig['wall_s'] <= 150 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
