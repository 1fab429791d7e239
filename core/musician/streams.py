"""The command line's standard streams: names any terminal can show, and a closed or full
standard output told apart from a bug.

* :func:`prepare` makes standard output and error escape what their encoding cannot show (a
  file name in ``PYTHONIOENCODING=ascii``) and has matplotlib draw with its file backend, Agg,
  whatever ``MPLBACKEND`` says: musician writes its plots to files and never opens a window, and
  an ``MPLBACKEND`` matplotlib does not know would stop the import of matplotlib at the end of a
  run.
* :func:`stdout_failure` says whether an exception was an output failing rather than a bug:
  standard output's reader gone (``musician ... | head``), or a write refused for lack of space
  (``> /dev/full``, a full disk or quota), standard output's (:func:`stdout_full`) or another
  file's.
* :func:`silence_stdout` points standard output at ``/dev/null``, so that the interpreter's last
  flush of what is still buffered does not fail again at exit.
* :func:`require_stdout` refuses to start a command whose product is what it prints when
  standard output is closed (``musician plugins >&-``): Python then drops every print.
"""

from __future__ import annotations

import os
import select
import stat
import sys

from musician.errors import exception_line, out_of_space

CLOSED = "closed"
""":func:`stdout_failure`'s answer when the reader of standard output has gone."""


def prepare() -> None:
    """Escape unencodable characters on standard output and error (backslash escapes); draw
    plots with matplotlib's Agg backend."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)  # a test's captured stream may lack it
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # a detached or closed stream: leave it
                pass
    os.environ["MPLBACKEND"] = "Agg"


def stdout_failure(error: BaseException) -> str | None:
    """:data:`CLOSED` when ``error`` is standard output's reader having gone; for a write
    refused for lack of space, the line that says so (``cannot write to standard output: ...``
    when standard output is what is full, else ``cannot write: ...``); else ``None`` (a bug, or
    another pipe failing: not the output's doing)."""
    if not isinstance(error, OSError):
        return None
    if isinstance(error, BrokenPipeError) and reader_gone():
        return CLOSED
    if out_of_space(error):
        where = " to standard output" if stdout_full() else ""
        return f"cannot write{where}: {exception_line(error, 120)}"
    return None


def stdout_full() -> bool:
    """Whether standard output is ``/dev/full`` or a file on a file system with no space left."""
    try:
        fd = sys.stdout.fileno()
        status = os.fstat(fd)
        if stat.S_ISCHR(status.st_mode):
            return status.st_rdev == os.stat("/dev/full").st_rdev
        return stat.S_ISREG(status.st_mode) and os.fstatvfs(fd).f_bavail == 0
    except (OSError, ValueError, AttributeError):  # no real file behind stdout
        return False


def reader_gone() -> bool:
    """Whether standard output is a pipe whose reading end is closed."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(event & select.POLLERR for _, event in poller.poll(0))
    except (OSError, ValueError, AttributeError):  # no poll, or no real file behind stdout
        return False


def silence_stdout() -> None:
    """Send standard output to ``/dev/null`` from now on (its file descriptor too)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def require_stdout(what: str) -> None:
    """OutputError (exit 2) when standard output is closed (the shell's ``>&-``: Python sets
    ``sys.stdout`` to None and drops what is printed), for a command whose product is ``what``
    it prints (``"the plugins"``), as ``ls >&-`` says it cannot write."""
    if sys.stdout is None:
        from musician.errors import OutputError

        raise OutputError(f"standard output is closed: nowhere to print {what}",
                          hint="leave standard output open, or send it to a file")
