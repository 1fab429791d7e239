"""Speed of ``musician sweep`` on Ray: parallel speed-up, the embedded cluster's start-up, and
the per-task overhead against a plain ``musician run`` of the same cell.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--plugin P] [--learner L] [--set KEY=V ...]``
(default: piano_hand, learner ``nearest``, ``babbling_s=16``: four cells, seeds 0-3).

Prints, all measured in this run:

- the embedded cluster's start-up (``ray.init(num_cpus=2)``) and shut-down times;
- the same 4-cell sweep with 1 and with 2 workers (fresh directories): wall times and their ratio;
- per-task overhead: the 1-worker sweep's wall time less the cluster's start-up, per cell, minus
  the wall time of a plain ``musician run`` subprocess of cell 0 (interpreter start and imports
  included, as a user would run it); and the same less the runner's own ``wall_time_s``;
- the gap between consecutive cells of the 1-worker sweep (one cell's ``end_time`` to the next
  one's ``start_time`` in meta.json): Ray's per-task cost once its worker is warm.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from musician.sweep import SweepSpec, parse_grid_sets, run_sweep, start_ray


def cell_times(out: Path, cells: list) -> list[tuple[float, float]]:
    """(start, end) of each cell as POSIX seconds, from its meta.json, in start order."""
    import datetime as dt

    times = []
    for c in cells:
        meta = json.loads((out / "cells" / c.cell_id / "meta.json").read_text())
        times.append((dt.datetime.fromisoformat(meta["start_time"]).timestamp(),
                      dt.datetime.fromisoformat(meta["end_time"]).timestamp()))
    return sorted(times)


def dispatch_gaps(out: Path, cells: list) -> list[float]:
    """Seconds between one cell's end and the next one's start (meta.json times) in a 1-worker
    sweep: what Ray and the task's set-up add per cell once the worker is warm."""
    times = cell_times(out, cells)
    return [b[0] - a[1] for a, b in zip(times, times[1:])]


def timed_sweep(spec: SweepSpec, out: Path, workers: int) -> tuple[float, float, list[float]]:
    """(wall s, ray start-up s, the runner's wall_time_s of each cell); prints where the wall
    time went: before the first cell starts, the cells, after the last cell ends."""
    begun = time.time()
    start = time.perf_counter()
    outcome = run_sweep(spec, out, workers=workers)
    wall = time.perf_counter() - start
    if outcome.count("finished") != len(outcome.cells):
        raise SystemExit(f"cells failed: {[(k, o.error) for k, o in outcome.outcomes.items()]}")
    walls = [json.loads((out / "cells" / c.cell_id / "meta.json").read_text())["wall_time_s"]
             for c in outcome.cells]
    times = cell_times(out, outcome.cells)
    first, last = times[0][0], max(end for _, end in times)
    print(f"  {workers} worker(s): {first - begun:.1f} s before the first cell starts, "
          f"{last - first:.1f} s of cells, {begun + wall - last:.1f} s after the last one ends "
          f"(its report, the result files, Ray's shut-down); cells {min(walls):.1f}-{max(walls):.1f} s")
    return wall, outcome.ray_start_s or 0.0, walls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plugin", default="piano_hand")
    parser.add_argument("--learner", default="nearest")
    parser.add_argument("--set", dest="sets", action="append", default=None)
    args = parser.parse_args()
    sets = parse_grid_sets(args.sets or ["babbling_s=16"])
    spec = SweepSpec(args.plugin, [args.learner], [0, 1, 2, 3], sets)

    t0 = time.perf_counter()
    cluster = start_ray(2)
    started = time.perf_counter() - t0
    t0 = time.perf_counter()
    cluster.shutdown()
    stopped = time.perf_counter() - t0
    print(f"embedded Ray (num_cpus=2): start-up {started:.2f} s, shut-down {stopped:.2f} s")

    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        tmp_path = Path(tmp)
        one, start_one, walls_one = timed_sweep(spec, tmp_path / "w1", 1)
        two, start_two, _ = timed_sweep(spec, tmp_path / "w2", 2)
        print(f"4 cells, 1 worker: {one:.1f} s (Ray start {start_one:.1f} s); 2 workers: {two:.1f} s "
              f"(Ray start {start_two:.1f} s); speed-up {one / two:.2f}x "
              f"(cells only, start-up excluded: {(one - start_one) / (two - start_two):.2f}x)")

        cell = spec.cells()[0]
        command = [sys.executable, "-m", "musician.cli", "run", "--plugin", args.plugin,
                   "--learner", args.learner, "--seed", str(cell.seed), "--quiet",
                   "--out", str(tmp_path / "plain")]
        for key, value in cell.sets:
            command += ["--set", f"{key}={value}"]
        t0 = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        plain = time.perf_counter() - t0
        plain_runner = json.loads((tmp_path / "plain" / "meta.json").read_text())["wall_time_s"]
        per_cell = (one - start_one) / len(walls_one)
        print(f"plain `musician run` of cell 0: {plain:.1f} s wall ({plain_runner:.1f} s inside "
              f"the runner); in the 1-worker sweep: {per_cell:.1f} s per cell "
              f"({sum(walls_one) / len(walls_one):.1f} s inside the runner)")
        print(f"per-task overhead against a plain run: {per_cell - plain:+.2f} s; Ray's own "
              f"per-task overhead beyond the runner: {per_cell - sum(walls_one) / len(walls_one):+.2f} s "
              f"(first cell's imports in the fresh worker included)")
        gaps = dispatch_gaps(tmp_path / "w1", spec.cells())
        print(f"warm worker, 1-worker sweep: gap between one cell's end and the next one's start "
              f"{sum(gaps) / len(gaps):.3f} s on average (max {max(gaps):.3f} s)")


if __name__ == "__main__":
    main()
