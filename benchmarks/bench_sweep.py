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
  one's ``start_time`` in meta.json): Ray's per-task cost once its worker is warm;
- where the CPU goes (Linux): per sweep, before the first cell, while the cells run and after the
  last one, the CPU seconds (user + system, from /proc) of the driver, of each of Ray's daemons
  and of the cells (Ray's workers). With 1 worker what the driver and the daemons use runs on the
  idle second core for free; with 2 it is taken from the cells. Then the cells' CPU seconds with
  1 and 2 workers (more with 2: the same work slowed by the other busy core) and the 1-worker
  cell times split over 2 workers in the sweep's order (what an uneven split alone costs).
  CPU seconds stay meaningful on a loaded machine; wall times and their ratio do not.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from musician.sweep import SweepSpec, parse_grid_sets, run_sweep, start_ray


# ---- CPU time by process (Linux /proc), to see what competes with the cells ------------------

CLOCK_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
DAEMON_NAMES = (("raylet", "raylet"), ("gcs_server", "gcs_server"), ("log_monitor", "log monitor"),
                ("dashboard.py", "dashboard head"), ("autoscaler", "autoscaler monitor"),
                ("ray::DashboardAgent", "dashboard agent"),
                ("ray::RuntimeEnvAgent", "runtime-env agent"))


def read_stat(path: str) -> tuple[float, float, int] | None:
    """(user s, system s, parent pid) from a ``/proc/<pid>/stat`` or ``.../task/<tid>/stat``."""
    try:
        with open(path, encoding="ascii", errors="replace") as handle:
            text = handle.read()
    except OSError:
        return None
    fields = text[text.rfind(")") + 2:].split()
    return int(fields[11]) / CLOCK_TICKS, int(fields[12]) / CLOCK_TICKS, int(fields[1])


def process_kind(pid: int, driver: int) -> str:
    """``driver``, ``cells`` (a Ray worker), a Ray daemon's name, or the program's name."""
    if pid == driver:
        return "driver"
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as handle:
            command = handle.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return "?"
    for key, kind in DAEMON_NAMES:
        if key in command:
            return kind
    if command.startswith("ray::"):  # ray::IDLE, ray::run_cell: the workers
        return "cells"
    return Path(command.split(" ", 1)[0]).name or "?"


def descendants(root: int) -> list[int]:
    """``root`` and every process below it (one pass over /proc)."""
    children: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            stat = read_stat(f"/proc/{name}/stat")
            if stat is not None:
                children.setdefault(stat[2], []).append(int(name))
    found, stack = [], [root]
    while stack:
        pid = stack.pop()
        found.append(pid)
        stack += children.get(pid, [])
    return found


class CpuSampler(threading.Thread):
    """Every ``interval_s``, the user and system CPU seconds of this process and of every process
    it started (Ray's daemons and workers), from /proc; the process tree is re-read every
    ``rescan_s``. Its own thread's CPU is kept apart so the driver's figure excludes it."""

    def __init__(self, interval_s: float = 0.25, rescan_s: float = 1.0) -> None:
        super().__init__(daemon=True, name="bench-cpu-sampler")
        self.interval_s, self.rescan_s = interval_s, rescan_s
        self.samples: list[tuple[float, dict[int, tuple[float, float]], float]] = []
        """(POSIX time, {pid: (user s, system s)}, this sampler's own CPU s)."""
        self.kinds: dict[int, str] = {}
        self.stopping = threading.Event()

    def run(self) -> None:
        me, pids, scanned = os.getpid(), [], 0.0
        while not self.stopping.is_set():
            now = time.time()
            rescan = now - scanned >= self.rescan_s
            if rescan:  # Ray's agents rename themselves a while after they start
                pids, scanned = descendants(me), now
            row = {}
            for pid in pids:
                stat = read_stat(f"/proc/{pid}/stat")
                if stat is not None:
                    row[pid] = stat[:2]
                    if rescan or pid not in self.kinds:
                        kind = process_kind(pid, me)
                        if kind != "?":
                            self.kinds[pid] = kind
            self.samples.append((now, row, time.thread_time()))
            self.stopping.wait(self.interval_s)

    def stop(self) -> None:
        """Stop sampling (after one last sample)."""
        self.stopping.set()
        self.join()

    def at(self, when: float) -> tuple[dict[int, tuple[float, float]], float]:
        """Each process's (user, system) CPU seconds at ``when`` (the sample before it, linear
        to the one after; 0 before a process was seen), and the sampler's own CPU."""
        before = [s for s in self.samples if s[0] <= when]
        after = [s for s in self.samples if s[0] > when]
        if not before:
            return {}, 0.0
        t0, row0, own0 = before[-1]
        if not after:
            return dict(row0), own0
        t1, row1, own1 = after[0]
        share = (when - t0) / (t1 - t0) if t1 > t0 else 0.0
        row = {}
        for pid in set(row0) | set(row1):
            a, b = row0.get(pid, (0.0, 0.0)), row1.get(pid, row0.get(pid, (0.0, 0.0)))
            row[pid] = (a[0] + share * (b[0] - a[0]), a[1] + share * (b[1] - a[1]))
        return row, own0 + share * (own1 - own0)

    def between(self, start: float, end: float) -> dict[str, Any]:
        """CPU seconds used between two POSIX times: ``by_kind`` {kind: s} (the driver's without
        this sampler), ``cells_user``/``cells_system``, ``cell_processes`` (workers that used
        more than 0.5 s), ``sampler`` (this sampler's own)."""
        row0, own0 = self.at(start)
        row1, own1 = self.at(end)
        by_kind: dict[str, float] = {}
        cells_user = cells_system = 0.0
        busy_workers = 0
        for pid, (user, system) in row1.items():
            u0, s0 = row0.get(pid, (0.0, 0.0))
            used = (user - u0) + (system - s0)
            kind = self.kinds.get(pid, "?")
            by_kind[kind] = by_kind.get(kind, 0.0) + used
            if kind == "cells":
                cells_user += user - u0
                cells_system += system - s0
                busy_workers += used > 0.5
        by_kind["driver"] = by_kind.get("driver", 0.0) - (own1 - own0)
        return {"by_kind": by_kind, "cells_user": cells_user, "cells_system": cells_system,
                "cell_processes": busy_workers, "sampler": own1 - own0}


def cpu_line(usage: dict[str, Any]) -> str:
    """One line: the driver's CPU seconds, the Ray daemons' (largest first) and the cells'."""
    by_kind = dict(usage["by_kind"])
    cells, driver = by_kind.pop("cells", 0.0), by_kind.pop("driver", 0.0)
    daemons = sorted(((v, k) for k, v in by_kind.items() if v >= 0.005), reverse=True)
    named = ", ".join(f"{k} {v:.2f}" for v, k in daemons)
    return (f"driver {driver:.2f} (this sampler's own {usage['sampler']:.2f} left out), Ray's "
            f"daemons {sum(v for v, _ in daemons):.2f} ({named or 'none'}), cells {cells:.1f} "
            f"(user {usage['cells_user']:.1f}, system {usage['cells_system']:.1f}; "
            f"{usage['cell_processes']} worker process(es))")


def greedy_split(durations: list[float], workers: int) -> float:
    """When the last cell would end if ``workers`` workers took the cells in order, each the
    next one as soon as it is free (how Ray hands out queued tasks), each cell lasting as given."""
    free = [0.0] * workers
    for duration in durations:
        free[free.index(min(free))] += duration
    return max(free)


# ---- the benchmark ------------------------------------------------------------------------------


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


def timed_sweep(spec: SweepSpec, out: Path, workers: int) -> dict[str, Any]:
    """Run the sweep; returns ``wall``, ``ray_start`` (s), ``walls`` (the runner's wall_time_s
    of each cell, in the sweep's order), ``cells_s`` (first start to last end) and ``during``
    (:meth:`CpuSampler.between` over the cells). Prints where the wall time went (before the
    first cell starts, the cells, after the last one ends) and the CPU seconds by process."""
    sampler = CpuSampler()
    sampler.start()
    begun = time.time()
    start = time.perf_counter()
    outcome = run_sweep(spec, out, workers=workers)
    wall = time.perf_counter() - start
    ended = time.time()
    sampler.stop()
    if outcome.count("finished") != len(outcome.cells):
        raise SystemExit(f"cells failed: {[(k, o.error) for k, o in outcome.outcomes.items()]}")
    walls = [json.loads((out / "cells" / c.cell_id / "meta.json").read_text())["wall_time_s"]
             for c in outcome.cells]
    times = cell_times(out, outcome.cells)
    first, last = times[0][0], max(end for _, end in times)
    print(f"  {workers} worker(s): {first - begun:.1f} s before the first cell starts, "
          f"{last - first:.1f} s of cells, {begun + wall - last:.1f} s after the last one ends "
          f"(its report, the result files, Ray's shut-down); cells {min(walls):.1f}-{max(walls):.1f} s")
    during = sampler.between(first, last)
    print(f"    CPU s before the first cell: {cpu_line(sampler.between(begun, first))}")
    print(f"    CPU s while cells ran:       {cpu_line(during)}")
    print(f"    CPU s after the last cell:   {cpu_line(sampler.between(last, ended))}")
    return {"wall": wall, "ray_start": outcome.ray_start_s or 0.0, "walls": walls,
            "cells_s": last - first, "during": during}


TARGET_SPEEDUP = 1.7
"""Issue 9's target for the 1 to 2 worker speed-up on the 2-core machine."""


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
        w1 = timed_sweep(spec, tmp_path / "w1", 1)
        w2 = timed_sweep(spec, tmp_path / "w2", 2)
        one, start_one, walls_one = w1["wall"], w1["ray_start"], w1["walls"]
        two, start_two = w2["wall"], w2["ray_start"]
        print(f"4 cells, 1 worker: {one:.1f} s (Ray start {start_one:.1f} s); 2 workers: {two:.1f} s "
              f"(Ray start {start_two:.1f} s); speed-up {one / two:.2f}x "
              f"(cells only, start-up excluded: {(one - start_one) / (two - start_two):.2f}x)")
        cpu_one = w1["during"]["by_kind"].get("cells", 0.0)
        cpu_two = w2["during"]["by_kind"].get("cells", 0.0)
        print(f"the cells' CPU seconds: {cpu_one:.1f} s with 1 worker, {cpu_two:.1f} s with 2 "
              f"({100 * (cpu_two / cpu_one - 1):+.0f} %; the same work, so more CPU with 2 is the "
              f"other busy core slowing each cell: caches, memory bandwidth, clock, which no "
              f"scheduling wins back; on a loaded machine both runs share their cores anyway)")
        split = greedy_split(walls_one, 2)
        fixed_one, fixed_two = one - w1["cells_s"], two - w2["cells_s"]
        needed = (one / TARGET_SPEEDUP) - fixed_two
        print(f"outside the cells: {fixed_one:.1f} s with 1 worker, {fixed_two:.1f} s with 2; "
              f"for {TARGET_SPEEDUP}x the 2-worker cells would have to take {needed:.1f} s "
              f"(a cells-only speed-up of {w1['cells_s'] / needed:.2f}x)" if needed > 0 else
              f"outside the cells: {fixed_one:.1f} s with 1 worker, {fixed_two:.1f} s with 2: "
              f"more than the 1-worker wall time / {TARGET_SPEEDUP}")
        print(f"the 1-worker cell times split over 2 workers in the sweep's order: "
              f"{split:.1f} s (half their sum {sum(walls_one) / 2:.1f} s); the 2-worker cells "
              f"took {w2['cells_s']:.1f} s, their 1-worker {w1['cells_s']:.1f} s "
              f"({w1['cells_s'] / w2['cells_s']:.2f}x)")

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
