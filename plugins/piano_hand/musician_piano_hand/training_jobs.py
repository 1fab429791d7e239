"""The CNN/MLP trainings of one fit (five cross-validation folds and the final pair) run side by
side in worker processes.

Each training is a pure function of its inputs (the percepts, the fold's indices, its augmentation
draws and its seed, all drawn in the fit's order before any training starts), and every process
trains single-threaded, so the weights, the fold accuracies and thus every metric are the same
whether the jobs run in one process or in several: only the wall time changes.

Workers are forked (Linux, macOS: nothing is re-imported). Inside a Ray worker (``musician
sweep`` / ``verify``) or where ``fork`` is missing the jobs run one after another in this process.
"""

from __future__ import annotations

import multiprocessing
import sys
from typing import Any, Callable, Sequence


def run_jobs(function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
             processes: int) -> list[Any]:
    """``[function(*job) for job in jobs]``, on up to ``processes`` forked worker processes
    (results in the jobs' order)."""
    if processes <= 1 or len(jobs) <= 1 or not _can_fork():
        return [function(*job) for job in jobs]
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("fork")
    pool = ProcessPoolExecutor(max_workers=min(processes, len(jobs)), mp_context=context)
    try:
        futures = [pool.submit(function, *job) for job in jobs]
        results = [f.result() for f in futures]
    except BaseException:
        # a failed training or Ctrl-C: drop the queued trainings instead of waiting for them
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return results


def _can_fork() -> bool:
    """``fork`` exists and this is not a Ray worker (forking its threads is unsafe)."""
    return "fork" in multiprocessing.get_all_start_methods() and "ray" not in sys.modules
