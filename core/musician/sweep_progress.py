"""The sweep's progress display: a rich bar on a terminal (cells done/failed/total, ETA), one
log line per cell otherwise."""

from __future__ import annotations

import contextlib
import logging
import sys
from typing import Iterator

from musician.sweep import CellOutcome, Reporter

log = logging.getLogger("musician.sweep")


@contextlib.contextmanager
def sweep_progress(total: int, already: int, enabled: bool | None = None) -> Iterator[Reporter]:
    """Yields a reporter for :func:`musician.sweep.run_sweep`; ``already`` cells are finished."""
    enabled = sys.stderr.isatty() if enabled is None else enabled
    if not enabled:
        def report_line(cell_id: str, outcome: CellOutcome, done: int, failed: int, n: int) -> None:
            log.info("[%d done, %d failed / %d] %s %s%s", done, failed, n, cell_id, outcome.status,
                     f": {outcome.error}" if outcome.error else "")
        yield report_line
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    columns = (TextColumn("sweep"), BarColumn(),
               TextColumn("{task.fields[done]} done, {task.fields[failed]} failed / {task.total:.0f}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True)) as bar:
        task = bar.add_task("sweep", total=total, completed=already, done=already, failed=0)

        def report(cell_id: str, outcome: CellOutcome, done: int, failed: int, n: int) -> None:
            bar.update(task, completed=done + failed, done=done, failed=failed)
            if outcome.status == "failed":
                bar.console.print(f"failed: {cell_id}: {outcome.error}", markup=False)

        yield report
