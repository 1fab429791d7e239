"""Progress bars for long stages: rich on stderr, only when stderr is a terminal and not quiet.

Learners receive a :class:`Progress` and use it as::

    with progress.task("babbling", total=240) as advance:
        for trial in range(240):
            ...
            advance(1)
"""

from __future__ import annotations

import contextlib
import sys
from typing import Callable, Iterator


class Progress:
    """Reports stage progress; silent unless ``enabled``."""

    def __init__(self, enabled: bool | None = None) -> None:
        self.enabled = sys.stderr.isatty() if enabled is None else enabled

    @contextlib.contextmanager
    def task(self, description: str, total: float | None = None) -> Iterator[Callable[[float], None]]:
        """A stage; yields ``advance(amount)``."""
        if not self.enabled:
            yield lambda amount=1.0: None
            return
        from rich.console import Console
        from rich.progress import BarColumn, Progress as RichProgress, TextColumn, TimeElapsedColumn

        with RichProgress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed:.0f}/{task.total:.0f}"),
                          TimeElapsedColumn(), console=Console(stderr=True), transient=True) as bar:
            task_id = bar.add_task(description, total=total)
            yield lambda amount=1.0: bar.advance(task_id, amount)


SILENT = Progress(enabled=False)
"""A progress reporter that shows nothing (tests, --quiet)."""
