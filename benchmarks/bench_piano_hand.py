"""Wall time of the piano hand's default run against the real robot's time, and the simulation's
real-time factor next to raw ``mj_step`` of the same model.

Run: ``.venv/bin/python benchmarks/bench_piano_hand.py [--babbling-s S] [--target FILE --score FILE]
[--baseline] [--fit-processes N]``

Prints, all measured in this run:

- the default pipeline (``musician run --plugin piano_hand``: 2 min of babbling, training, hearing
  M1 and replaying it) by stage, in wall seconds and in CPU seconds (this process and its worker
  processes, user + system: what a shared machine's load does not stretch; and the part of it in
  this process, which on an idle machine runs one stage after another), its total wall time
  and the ratio of the real robot's time for the
  same experience (babbling_s + the performance's length; the paper's hand babbles in real time)
  to that wall time (> 1: faster than the real robot);
- the simulation's real-time factor (simulated s per wall s; and, since a shared machine's
  load swings the wall-time ratio by +-0.15, the same ratio per second of this process's CPU
  time, which waiting for a core does not count) for: raw ``mujoco.mj_step`` in a
  Python loop on the merged keyboard + hand model; ``backend.step(1)``; and the World loop
  (controls, ``listen`` and contact-force tracking every step, no audio) on a babbling plan.
  It is measured first, with the synthesizer's voice, so that the default pipeline pays what
  the sampled voice loads (``scipy.signal``, the samples) as ``musician run`` does (before
  session 17 this part loaded them, out of the pipeline's time);
- last, both figures of issue 14 item 5 against their targets, with the load average.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from musician.interfaces import RunContext
from musician.progress import SILENT
from musician.registry import PluginRegistry
from musician.types import Target
from musician.world import World

from musician_backends import MujocoBackend
from musician_piano_hand.actuator import HandActuator
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.instrument import PianoKeyboard
from musician_piano_hand.learner import babbling_plan
from musician_piano_hand.plugin import DATA


def pipeline(babbling_s: float, target: Path, score: Path, label: str = "default pipeline",
             **overrides: object) -> float:
    """Time each stage of the default pipeline (as the runner does it); returns its wall time
    (s). ``overrides``: config values other than the defaults."""
    from musician.audio_io import read_audio, read_score
    from musician.runner import build_components

    registry = PluginRegistry()
    info = registry.get("piano_hand")
    config = PianoHandConfig(babbling_s=babbling_s, **overrides)
    parts = build_components(registry, info, config)
    times: dict[str, float] = {}
    cpu: dict[str, float] = {}
    own: dict[str, float] = {}
    start, start_cpu, start_own = time.perf_counter(), cpu_seconds(), own_cpu_seconds()
    streams = np.random.SeedSequence(0).spawn(3)
    with tempfile.TemporaryDirectory() as tmp:
        ctx = [RunContext(0, np.random.default_rng(s), SILENT, Path(tmp)) for s in streams]
        t, c, o = time.perf_counter(), cpu_seconds(), own_cpu_seconds()
        audio, score_notes = read_audio(target), read_score(score)
        from musician.truth import TruthLog

        truth = TruthLog()
        world = World(parts.backend, parts.instrument, parts.actuator, 0, config.timestep_s,
                      truth=truth)
        experience = parts.learner.explore(world, Target(audio), ctx[0])
        times["babbling (simulation + audio)"] = time.perf_counter() - t
        cpu["babbling (simulation + audio)"] = cpu_seconds() - c
        own["babbling (simulation + audio)"] = own_cpu_seconds() - o
        t, c, o = time.perf_counter(), cpu_seconds(), own_cpu_seconds()
        parts.learner.fit(experience, ctx[1])
        times["hearing own babbling + CNN/MLP + 5-fold CV"] = time.perf_counter() - t
        cpu["hearing own babbling + CNN/MLP + 5-fold CV"] = cpu_seconds() - c
        own["hearing own babbling + CNN/MLP + 5-fold CV"] = own_cpu_seconds() - o
        t, c, o = time.perf_counter(), cpu_seconds(), own_cpu_seconds()
        percepts = parts.learner.extractor().extract(audio)
        plan = parts.learner.plan(Target(audio, tuple(percepts)))
        times["hearing the target + G"] = time.perf_counter() - t
        cpu["hearing the target + G"] = cpu_seconds() - c
        own["hearing the target + G"] = own_cpu_seconds() - o
        t, c, o = time.perf_counter(), cpu_seconds(), own_cpu_seconds()
        take = parts.learner.perform(world, plan, ctx[2])
        times["performance (simulation + audio)"] = time.perf_counter() - t
        cpu["performance (simulation + audio)"] = cpu_seconds() - c
        own["performance (simulation + audio)"] = own_cpu_seconds() - o
        t, c, o = time.perf_counter(), cpu_seconds(), own_cpu_seconds()
        from musician.interfaces import EvaluationInputs

        inputs = EvaluationInputs(Target(audio, tuple(percepts)), take, truth.last,
                                  score_notes, learner_report=parts.learner.report())
        metrics = parts.evaluator.evaluate(inputs)
        times["evaluation"] = time.perf_counter() - t
        cpu["evaluation"] = cpu_seconds() - c
        own["evaluation"] = own_cpu_seconds() - o
    total, total_cpu = time.perf_counter() - start, cpu_seconds() - start_cpu
    total_own = own_cpu_seconds() - start_own
    parts.close()
    robot_s = babbling_s + take.audio.duration_s
    print(f"{label} ({babbling_s:.0f} s babbling, target {target.name}):")
    for name, value in times.items():
        print(f"  {name:45s} {value:7.2f} s   (CPU {cpu[name]:6.2f} s, {own[name]:5.2f} s in "
              f"this process)")
    print(f"  {'total wall time':45s} {total:7.2f} s   (CPU {total_cpu:6.2f} s, "
          f"{total_own:.2f} s of it in this process)")
    print(f"  real robot time for the same experience       {robot_s:7.2f} s "
          f"(babbling + {take.audio.duration_s:.1f} s performance)")
    print(f"  ratio real robot time / wall time             {robot_s / total:7.2f}x")
    print(f"  (note_accuracy {metrics['note_accuracy']:.3f}, "
          f"intensity_accuracy {metrics['intensity_accuracy']:.3f})")
    return total


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and its finished worker processes."""
    return own_cpu_seconds() + worker_cpu_seconds()


def own_cpu_seconds() -> float:
    """User + system CPU seconds of this process alone (on an idle 2-core machine its stages run
    one after another, so this is most of the wall time; the workers' share runs beside it)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime


def worker_cpu_seconds() -> float:
    """User + system CPU seconds of this process's finished worker processes."""
    workers = resource.getrusage(resource.RUSAGE_CHILDREN)
    return workers.ru_utime + workers.ru_stime


def realtime_factors(sim_s: float, rounds: int = 5) -> tuple[float, float]:
    """Simulated seconds per wall second: raw mj_step, backend.step(1), the World loop; the best
    of ``rounds`` interleaved rounds (a busy machine slows all three alike). Returns the World
    loop's ratio to raw mj_step in wall time and per CPU second."""
    import mujoco

    # the synthesizer's voice: the loop makes no sound, and the sampled voice's filter and
    # samples, loaded here, would be loaded before the default pipeline is timed after it
    config = PianoHandConfig(babbling_s=max(2.0, sim_s), voice="synth")
    keyboard, hand = PianoKeyboard(config), HandActuator(config)
    backend = MujocoBackend()
    world = World(backend, keyboard, hand, seed=0, timestep_s=config.timestep_s)
    model, data = backend.native
    n = int(sim_s / config.timestep_s)
    plan = babbling_plan(config, np.random.default_rng(0))
    sound = keyboard.sound

    def raw() -> None:
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = 0.5
        for _ in range(n):
            mujoco.mj_step(model, data)

    def stepped() -> None:
        backend.reset(0)
        backend.set_controls({f"motor{i}": 0.5 for i in range(4)})
        for _ in range(n):
            backend.step(1)

    def world_loop() -> None:
        keyboard.sound = lambda e, d, r: sound([], 0.01, r)  # physics and listening only
        try:
            world.perform(plan, duration_s=sim_s, reset=True)
        finally:
            keyboard.sound = sound

    runs = [("raw mujoco.mj_step loop", raw), ("backend.step(1) loop", stepped),
            ("World loop (controls, listen, forces)", world_loop)]
    best = {name: 0.0 for name, _ in runs}
    best_cpu = {name: 0.0 for name, _ in runs}
    for _ in range(rounds):
        for name, run in runs:
            t, cpu = time.perf_counter(), time.process_time()
            run()
            best[name] = max(best[name], sim_s / (time.perf_counter() - t))
            best_cpu[name] = max(best_cpu[name], sim_s / max(time.process_time() - cpu, 1e-9))
    world.close()
    base = best[runs[0][0]]
    print(f"simulation real-time factor ({sim_s:.0f} s simulated, dt {config.timestep_s * 1000:.0f} ms, "
          f"best of {rounds}):")
    base_cpu = best_cpu[runs[0][0]]
    for name, _ in runs:
        rtf = best[name]
        print(f"  {name:40s} {rtf:8.1f}x real time   ({rtf / base:5.2f} of raw; "
              f"per CPU second {best_cpu[name] / base_cpu:5.2f} of raw)")
    world_name = runs[2][0]
    return best[world_name] / base, best_cpu[world_name] / base_cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--babbling-s", type=float, default=120.0)
    parser.add_argument("--target", type=Path, default=DATA / "heldout" / "dev.flac")
    parser.add_argument("--score", type=Path, default=DATA / "heldout" / "dev.mid")
    parser.add_argument("--rtf-seconds", type=float, default=10.0)
    parser.add_argument("--baseline", action="store_true",
                        help="also time the training as before issue 14's speed item (batch 16, "
                             "one process) in the same run, and print the ratio")
    parser.add_argument("--fit-processes", type=int, default=None, metavar="N",
                        help="also time the default pipeline with fit_processes=N (the CV folds "
                             "and final networks trained in N forked processes; identical "
                             "results) in the same run, and print the ratio")
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    world_wall, world_cpu = realtime_factors(args.rtf_seconds)
    if args.baseline or args.fit_processes is not None:  # imports paid before either is timed
        import contextlib
        import io

        with contextlib.redirect_stdout(io.StringIO()):
            pipeline(8.0, args.target, args.score, cv_folds=2)
        # The warm-up filled the sampled voice's cache: clear it, so that the timed default
        # pipeline loads the samples as `musician run` does (scipy.signal's import, 0.5-0.7 CPU
        # s, cannot be undone: with these flags the default figure leaves it out).
        from musician_piano_hand.sampled_voice import load_samples

        load_samples.cache_clear()
    total = pipeline(args.babbling_s, args.target, args.score)
    verdict = ("n/a, not the default 120 s" if args.babbling_s != 120.0
               else "met" if total <= 10.0 else "not met")
    summary = (f"issue 14 item 5 in this run (load average {load_start:.1f} at the start, "
               f"{os.getloadavg()[0]:.1f} after the default pipeline; 2 cores expected):\n"
               f"  default pipeline ({args.babbling_s:.0f} s babbling) {total:.2f} s wall "
               f"(target <= 10 s with 120 s: "
               f"{verdict})\n"
               f"  World loop {world_wall:.2f} of raw mj_step in wall time, {world_cpu:.2f} per CPU "
               f"second (target >= 0.67: {'met' if world_wall >= 0.67 else 'not met'} in wall time)")
    if args.fit_processes is not None:
        n = args.fit_processes
        other = pipeline(args.babbling_s, args.target, args.score,
                         f"same pipeline, the trainings in {n} process(es) (fit_processes {n})",
                         fit_processes=n)
        print(f"wall time with fit_processes={n} / default in this run: {other / total:.2f}")
    if args.baseline:
        before = pipeline(args.babbling_s, args.target, args.score,
                          "same pipeline, training as before (batch_size 16, fit_processes 1)",
                          batch_size=16, fit_processes=1)
        print(f"speed-up of the default pipeline over the old training in this run: "
              f"{before / total:.2f}x")
    print(summary)


if __name__ == "__main__":
    main()
