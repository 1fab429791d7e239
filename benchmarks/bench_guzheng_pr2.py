"""Benchmark of guzheng_pr2: plucks per second of the whole loop, default run wall time against
the paper's, and the GP step cost (incremental against a from-scratch refit).

    .venv/bin/python benchmarks/bench_guzheng_pr2.py [--run-dir DIR] [--plucks N]

* Whole loop: ``N`` AVPE plucks on F#4 (simulation, audio synthesis, CQT analysis, validation,
  GP update and next-pluck selection), timed end to end.
* Default run: the wall time in ``DIR/meta.json`` of a finished default run (``musician run
  --plugin guzheng_pr2 --out DIR``); without ``--run-dir`` the default run is started here.
  Compared with the paper's 2 hours for 1300 plucks (V-C). The run's logged plucks are also
  given the robot time they would take, transits included (kinematic in the simulation, timed
  here with a trapezoidal profile at the configured limits).
* GP step cost at n = 500, 1000, 2000 observations: adding one observation and scoring 400
  Monte Carlo candidates, incrementally (one row appended to the inverse Cholesky factor, one
  blocked candidate product) against a from-scratch Cholesky solve measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PAPER_S_PER_PLUCK = 2 * 3600 / 1300
"""The paper's whole-instrument run: 1300 plucks in two hours."""


def loop_rate(n_plucks: int) -> float:
    """Plucks per second of the exploration loop (AVPE on F#4)."""
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.types import Target
    from musician.world import World
    from musician_backends.pybullet_backend import PybulletBackend

    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.instrument import GuzhengInstrument
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.percepts import GuzhengPercepts
    from musician_guzheng_pr2.robot import KukaPlectrum

    config = GuzhengConfig(strings=("fis4",), focus_strings=("fis4",), geometry_valid_plucks=10,
                           avpe_plucks=0, focus_plucks=0, baseline_plucks=0, test_plucks=0, target_levels=0)
    instrument, actuator = GuzhengInstrument(config), KukaPlectrum(config)
    learner = GuzhengLearner(config, instrument, actuator, GuzhengPercepts(config))
    world = World(PybulletBackend(), instrument, actuator, seed=0, timestep_s=config.timestep_s)
    with tempfile.TemporaryDirectory() as tmp:
        context = RunContext(0, np.random.default_rng(0), SILENT, Path(tmp))
        learner.explore(world, Target(None), context)  # warm up: noise floor, geometry
        config.focus_plucks = n_plucks
        from musician_guzheng_pr2.learner import PluckDatabase

        db = PluckDatabase(Path(tmp) / "plucks.jsonl")
        start = time.perf_counter()
        learner._avpe(world, db, lambda amount=1: None)
        elapsed = time.perf_counter() - start
        done = sum(1 for r in db.records if r["phase"] == "focus")
    world.close()
    learner.close()
    return done / elapsed


def gp_costs(sizes: tuple[int, ...] = (500, 1000, 2000),
             candidates: int = 400) -> list[tuple[int, float, float, float, float]]:
    """(n, incremental step s, direct step s, incremental update alone s, direct factorisation
    alone s): a step adds the ``n``-th observation and scores ``candidates`` Monte Carlo
    candidates (mean and std; the learner's 4-D input and length scales). The direct baseline is
    the from-scratch Cholesky solve (:func:`gp.direct_posterior`), measured in the same run."""
    from copy import deepcopy

    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.gp import LoudnessGP, direct_posterior, rbf_kernel
    from musician_guzheng_pr2.learner import length_scales

    rng = np.random.default_rng(0)
    scales = length_scales(GuzhengConfig())
    repeats = 3
    out = []
    for n in sizes:
        X = rng.uniform(0, 1, (n + repeats, 4))
        y = np.sin(5 * X[:, 0]) + X[:, 1] + 0.05 * rng.standard_normal(n + repeats)
        Xc = rng.uniform(0, 1, (candidates, 4))
        gp = LoudnessGP(scales, 1.0, 0.05)
        for x, v in zip(X[:n - 1], y[:n - 1]):
            gp.add(x, v)
        step, add_only, direct, factor_only = [], [], [], []
        for r in range(repeats):  # the same step, n - 1 -> n observations, on a fresh copy
            g = deepcopy(gp)
            start = time.perf_counter()
            g.add(X[n - 1], y[n - 1])
            mid = time.perf_counter()
            g.predict(Xc)
            step.append(time.perf_counter() - start)
            add_only.append(mid - start)
            start = time.perf_counter()
            yn = (y[:n] - y[:n].mean()) / y[:n].std()
            direct_posterior(X[:n], yn, Xc, scales, 1.0, 0.05)
            direct.append(time.perf_counter() - start)
            start = time.perf_counter()
            np.linalg.cholesky(rbf_kernel(X[:n], X[:n], scales, 1.0) + 0.05 * np.eye(n))
            factor_only.append(time.perf_counter() - start)
        out.append((n, float(np.median(step)), float(np.median(direct)), float(np.median(add_only)),
                    float(np.median(factor_only))))
    return out


def default_run(run_dir: Path | None) -> tuple[float, int, Path]:
    """(wall time s, plucks, run directory) of the default run."""
    if run_dir is None:
        run_dir = Path(tempfile.mkdtemp(prefix="guzheng_default_"))
        exe = Path(sys.executable).parent / "musician"
        subprocess.run([str(exe), "run", "--plugin", "guzheng_pr2", "--out", str(run_dir), "--quiet"], check=True)
    meta = json.loads((run_dir / "meta.json").read_text())
    metrics = json.loads((run_dir / "metrics.json").read_text())
    wall = float(meta.get("wall_time_s") or meta.get("wall_s") or 0.0)
    return wall, int(metrics["plucks"]), run_dir


def transit_s(distance_m: float, v_max: float, a_max: float) -> float:
    """Duration (s) of a rest-to-rest straight transit with a trapezoidal speed profile."""
    if distance_m <= v_max * v_max / a_max:
        return 2.0 * float(np.sqrt(distance_m / a_max))
    return distance_m / v_max + v_max / a_max


def simulated_time(run_dir: Path) -> tuple[float, float, int]:
    """(pluck time s, transit time s, plucks) the robot would spend on a run's logged plucks:
    each pluck's time-parametrised path plus its recorded tail, and between consecutive plucks a
    transit from one primitive's start to the next at ``max_velocity_m_s`` /
    ``max_acceleration_m_s2`` (the simulation places the arm kinematically; this gives the
    transits their duration)."""
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.learner import TAIL_S
    from musician_guzheng_pr2.robot import KukaPlectrum, PluckCommand, pluck_waypoints

    config = GuzhengConfig()
    robot = KukaPlectrum(config)
    pluck, transit, count, previous = 0.0, 0.0, 0, None
    for line in (run_dir / "experience" / "plucks.jsonl").read_text().splitlines():
        r = json.loads(line)
        if "string" not in r:
            continue
        cmd = PluckCommand(int(r["string"]), int(r["direction"]), float(r["eta"]), float(r["delta_y"]),
                           float(r["delta_z"]), float(r["rho"]))
        head, u, n, w, length = robot.string_frame(cmd.string)
        y0, z0 = pluck_waypoints(cmd)[0]
        start = head + cmd.eta * length * u + cmd.direction * y0 * n + z0 * w
        if previous is not None:
            transit += transit_s(float(np.linalg.norm(start - previous)), config.max_velocity_m_s,
                                 config.max_acceleration_m_s2)
        pluck += robot.command_duration_s(cmd.array()) + TAIL_S
        previous, count = start, count + 1
    return pluck, transit, count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-dir", type=Path, default=None, help="a finished default run")
    parser.add_argument("--plucks", type=int, default=40, help="plucks of the loop benchmark")
    args = parser.parse_args()

    rate = loop_rate(args.plucks)
    print(f"whole loop (simulation + audio + analysis + GP update): {rate:.2f} plucks/s "
          f"= {1.0 / rate * 1000:.0f} ms per pluck; the paper's PR2: {1.0 / PAPER_S_PER_PLUCK:.3f} plucks/s "
          f"({PAPER_S_PER_PLUCK:.1f} s per pluck) -> {rate * PAPER_S_PER_PLUCK:.0f}x faster; 1300 plucks at "
          f"this rate: {1300 / rate:.0f} s (target <= 72 s)")
    for n, inc, ref, add, refit in gp_costs():
        print(f"GP step at n={n} (update + score 400 candidates): incremental {inc * 1000:.1f} ms "
              f"(target at n=2000: <= 20 ms), direct Cholesky solve {ref * 1000:.1f} ms -> {ref / inc:.1f}x; "
              f"update alone: {add * 1000:.1f} ms, full factorisation {refit * 1000:.1f} ms -> {refit / add:.1f}x")
    wall, plucks, run_dir = default_run(args.run_dir)
    paper = plucks * PAPER_S_PER_PLUCK
    print(f"default run ({run_dir}): {plucks} plucks in {wall:.0f} s wall; the paper: 1300 plucks in 7200 s; "
          f"{plucks} plucks at the paper's rate would take {paper:.0f} s -> {paper / max(wall, 1e-9):.0f}x faster")
    pluck_s, transit_total_s, logged = simulated_time(run_dir)
    robot_s = pluck_s + transit_total_s
    print(f"simulated robot time of the run's {logged} logged plucks: {pluck_s:.0f} s plucking + "
          f"{transit_total_s:.0f} s of (kinematic) transits = {robot_s:.0f} s, {robot_s / max(logged, 1):.2f} s per "
          f"pluck; {robot_s / max(wall, 1e-9):.1f}x the wall time; 1300 plucks in <= 72 s wall needs "
          f"{1300 / 72:.1f} plucks/s, this run: {plucks / max(wall, 1e-9):.1f} plucks/s")


if __name__ == "__main__":
    main()
