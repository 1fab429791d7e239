"""The command line's last resort: an unexpected exception becomes one line, not a traceback.

A :class:`~musician.errors.MusicianError` is a user error (exit 2). Anything else escaping a
run is a bug, most likely in the plugin: :func:`plugin_bug` turns it into a
:class:`PluginBugError` (exit 1) whose one line names the plugin, the component and the method
that was running, the exception and where it was raised. ``musician --debug`` shows the
traceback instead. :class:`OneLineGroup` makes click's own usage errors one line as well.
"""

from __future__ import annotations

import dataclasses
import sys
import traceback
from pathlib import Path
from types import TracebackType
from typing import Any

import click

from musician.errors import MusicianError, exception_line
from musician.interfaces import (
    Actuator,
    Evaluator,
    Instrument,
    Learner,
    PerceptExtractor,
    PhysicsBackend,
)

COMPONENT_INTERFACES: tuple[tuple[str, type], ...] = (
    ("learner", Learner), ("instrument", Instrument), ("actuator", Actuator),
    ("percept extractor", PerceptExtractor), ("evaluator", Evaluator), ("backend", PhysicsBackend))
"""Component kinds in the order a frame's ``self`` is matched against them."""


class PluginBugError(MusicianError):
    """An exception that is not a user error escaped a plugin: a bug (exit code 1)."""

    exit_code = 1

    def one_line(self) -> str:
        """The error as the CLI prints it (no class-name prefix: the message says it)."""
        text = self.message + (f" (hint: {self.hint})" if self.hint else "")
        return " ".join(text.split())


def _component_of(obj: Any) -> str | None:
    for kind, interface in COMPONENT_INTERFACES:
        if isinstance(obj, interface):
            return kind
    if dataclasses.is_dataclass(obj) and not type(obj).__module__.startswith("musician."):
        return "config"
    return None


def failing_method(tb: TracebackType | None) -> tuple[str, str] | None:
    """``(component kind, "Class.method")`` of the outermost frame that runs a plugin component
    (the call the runner made), or None when no component was on the stack."""
    for frame, _ in traceback.walk_tb(tb):
        owner = frame.f_locals.get("self")
        kind = _component_of(owner) if owner is not None else None
        if kind is not None:
            return kind, f"{type(owner).__name__}.{frame.f_code.co_name}"
    return None


def raised_at(tb: TracebackType | None) -> str:
    """``file.py:line in function`` of the innermost frame (where the exception was raised)."""
    last = None
    for frame, line in traceback.walk_tb(tb):
        last = (frame, line)
    if last is None:
        return "?"
    frame, line = last
    path = Path(frame.f_code.co_filename)
    return f"{path.parent.name}/{path.name}:{line} in {frame.f_code.co_name}"


def plugin_bug(exc: BaseException, plugin: str | None,
               command: str | None = None) -> PluginBugError:
    """The one-line description of an unexpected exception during ``musician COMMAND`` of
    ``plugin``: in one of its components (a plugin's bug), or outside them (the plugin's own
    code elsewhere, or musician's)."""
    where = failing_method(exc.__traceback__)
    who = f"plugin {plugin!r}" if plugin else "musician"
    if where is not None:
        kind, method = where
        head = f"{who} failed in its {kind} ({method})"
    elif plugin:
        head = f"musician {command or 'run'} of plugin {plugin!r} failed outside its components"
    else:
        head = "musician failed"
    message = (f"{head}: {type(exc).__name__}: {exception_line(exc, 200)} "
               f"[raised at {raised_at(exc.__traceback__)}]")
    return PluginBugError(message, hint=f"this is a bug; `musician --debug {command or 'run'} ...` "
                                        "shows the traceback for its report")


def exit_if_stdout_failed(error: BaseException) -> None:
    """Exit when ``error`` was an output failing: quietly with 141 (a shell's code for SIGPIPE)
    when standard output's reader has gone (``| head``), with one line and 2 when a write was
    refused for lack of space (``> /dev/full``, a full disk). Anything else returns: a bug."""
    from musician import streams

    failure = streams.stdout_failure(error)
    if failure is None:
        return
    if failure == streams.CLOSED:
        streams.silence_stdout()
        sys.exit(141)
    click.echo(f"error: {failure} (hint: free space on the device written to)", err=True)
    sys.exit(2)


class OneLineGroup(click.Group):
    """A click group whose usage errors (bad option value, missing option) print one line
    ``error: ...`` and exit 2, like every other user error; so does its own output failing
    (``musician --help > /dev/full``: the help and ``--version`` are printed before any command
    runs), as every command's does (:func:`exit_if_stdout_failed`)."""

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            result = super().main(args, prog_name, complete_var, False, **extra)
        except click.ClickException as exc:
            if type(exc).__name__ == "NoArgsIsHelpError":  # bare `musician`: the help, as click
                click.echo(exc.format_message(), err=True)
                sys.exit(exc.exit_code)
            command = exc.ctx.command_path if getattr(exc, "ctx", None) is not None else "musician"
            click.echo(f"error: {' '.join(exc.format_message().split())} "
                       f"(hint: see `{command} --help`)", err=True)
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("aborted", err=True)
            sys.exit(1)
        except OSError as exc:  # --help or --version into a full or closed standard output
            exit_if_stdout_failed(exc)
            raise
        sys.exit(result if isinstance(result, int) else 0)


__all__ = ["PluginBugError", "plugin_bug", "failing_method", "raised_at", "OneLineGroup",
           "exit_if_stdout_failed"]
