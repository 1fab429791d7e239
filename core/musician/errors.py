"""The one exception hierarchy of musician.

Every error a user can cause (a bad file, a bad config value, an unknown plugin) is a
:class:`MusicianError`. The CLI prints such an error as one line,
``error: <ErrorClass>: <cause> (hint: <hint>)`` (:meth:`MusicianError.one_line`), and exits with
code 2; ``--debug`` shows the traceback instead. Anything else is a bug.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path


class MusicianError(Exception):
    """Base class of every error the framework raises on purpose.

    Parameters
    ----------
    message:
        The cause, one line.
    hint:
        What the user can do about it, one line (optional).
    """

    exit_code = 2

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint

    def one_line(self) -> str:
        """The error as the CLI prints it."""
        text = f"{type(self).__name__}: {self.message}"
        if self.hint:
            text += f" (hint: {self.hint})"
        return " ".join(text.split())


class ConfigError(MusicianError):
    """A configuration value or key is invalid (unknown key, wrong type, out of range)."""


class PluginError(MusicianError):
    """A plugin is unknown, broken, registers something invalid, or clashes with another."""


class PluginContractError(PluginError):
    """A plugin's component returned what its interface does not allow (``Class.method returned
    ...``): a bug in the plugin, found where the core receives the value (exit code 1)."""

    exit_code = 1


class AudioInputError(MusicianError):
    """An audio or MIDI input is missing, corrupt, empty, silent or otherwise unusable."""


class OutputError(MusicianError):
    """An output file cannot be written: its folder cannot be made, is read-only, or the disk is
    full."""


class SimulationError(MusicianError):
    """The physics simulation failed: a model did not load, a state became NaN, a limit broke."""


NO_SPACE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
"""The error numbers of a write refused for lack of space (a full disk or device, a quota, a
file-size limit): the machine's state, not a bug."""


def out_of_space(error: BaseException) -> bool:
    """Whether ``error`` is a write refused for lack of space (:data:`NO_SPACE_ERRNOS`)."""
    return isinstance(error, OSError) and error.errno in NO_SPACE_ERRNOS


def utf8_name(text: str) -> bool:
    """True if the path ``text`` can be written as UTF-8 (a name read from a file system in
    another encoding holds surrogates that cannot: no log line, page or audio library takes it)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def file_problem(path: str | Path) -> str | None:
    """Why ``path`` cannot be read as a file, as the end of a sentence (``"is a directory, not a
    file"``, ``"is a broken symbolic link"``, ``"does not exist"``, ``"is not a regular file"``,
    ``"is not readable"``), or ``None`` if it is a readable file."""
    path = Path(path)
    if not utf8_name(str(path)):
        return "has a name that is not UTF-8 (rename it)"
    try:
        if path.is_file():
            return None if os.access(path, os.R_OK) else "is not readable (permission denied)"
        if path.is_dir():
            return "is a directory, not a file"
        if path.exists():  # a named pipe, a device, a process substitution's /dev/fd/N
            return "is not a regular file (a named pipe or a device); give a file on disk"
        if path.is_symlink():
            return "is a broken symbolic link"
    except OSError as exc:  # a name too long, a folder that cannot be searched
        return f"cannot be opened ({exception_line(exc, 80)})"
    return "does not exist"


def exception_line(error: BaseException, limit: int = 300) -> str:
    """A foreign exception's message (an engine's, a library's) as one line of at most ``limit``
    characters, or its type name if it has no message: for quoting in a :class:`MusicianError`."""
    text = " ".join(str(error).split())
    return text[:limit] if text else type(error).__name__


def with_article(noun: str) -> str:
    """``noun`` with its indefinite article, for messages: ``"an int"``, ``"a str"``, ``"an
    ndarray"`` (said "en-d-array": the names NumPy's types begin with, ``nd``, take "an")."""
    vowel_sound = noun[:1].lower() in "aeiou" or noun[:2].lower() == "nd"
    return f"{'an' if vowel_sound else 'a'} {noun}"


def shorten(text: str, limit: int = 40) -> str:
    """``text`` as an error line quotes it: itself when it has at most ``limit`` characters, else
    its first ``limit``, ``...`` and its length (``'xxxx... (5002 characters)``), so that a value
    of thousands of characters (pasted into ``--set``, say) keeps the line short."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


class TargetError(MusicianError):
    """A target the learner cannot plan: it holds no notes, or notes the instrument cannot sound
    (a pitch outside :attr:`Instrument.notes`, an unpitched note for a pitched instrument)."""


class TruthAccessError(MusicianError):
    """Code that learns or performs asked for the simulation's ground truth, which only
    evaluators receive (through :class:`~musician.interfaces.EvaluationInputs`)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, a batch scheduler) where musician stops as for Ctrl-C: a
    KeyboardInterrupt, so every clean-up for Ctrl-C runs, that the CLI ends with exit code 143
    (128 + SIGTERM) instead of Ctrl-C's 130. ``received`` says a SIGTERM came even where the
    exception reached the CLI as a plain KeyboardInterrupt (Ray's waits turn one into that)."""

    received = False
