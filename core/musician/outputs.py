"""Checks of a file a command is about to write, made before any work.

``musician transcribe``, ``render`` and ``report`` write files the user names: such a path must
not be one of the command's inputs (writing would destroy it) and must carry a suffix the
command writes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from musician.errors import OutputError, exception_line, utf8_name


def same_file(a: Path, b: Path) -> bool:
    """True if paths ``a`` and ``b`` name one file (through symbolic links, ``..`` or hard
    links); False when either cannot be resolved."""
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):  # a symbolic-link loop, a name too long
        return False


def file_above(path: Path) -> Path | None:
    """The nearest existing folder above ``path`` if it is not a folder (a file: nothing can be
    written under it), else None. OSError where the file system cannot say (a name too long, a
    folder that cannot be searched)."""
    for parent in path.parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def check_output_file(path: Path, what: str, suffixes: Sequence[str] = (),
                      inputs: Sequence[Path | None] = ()) -> Path:
    """``path`` if a command may write its output there; OutputError if it is one of
    ``inputs`` (writing would destroy that input) or its suffix is not one of ``suffixes``
    (any suffix when empty), if its name is not UTF-8 (no library here can open it), if it is
    a folder, or if a folder above it is a file. ``what`` names the path in the message, e.g.
    ``"-o 'x.mp3'"``."""
    if not utf8_name(str(path)):
        raise OutputError(f"{what} is not a UTF-8 name", hint="choose a name in UTF-8")
    try:
        if path.is_dir():
            raise OutputError(f"{what} is a folder", hint="name a file to write")
        above = file_above(path)
    except OSError as exc:  # a name too long for the file system, a folder that cannot be searched
        raise OutputError(f"cannot write {what}: {exc.strerror or exception_line(exc)}",
                          hint="choose a shorter name or another folder") from None
    if above is not None:
        raise OutputError(f"{what} lies under {str(above)!r}, which is a file, not a folder",
                          hint="choose another output path")
    for source in inputs:
        if source is not None and same_file(path, Path(source)):
            raise OutputError(f"{what} is the input file {str(source)!r}; writing it would "
                              f"overwrite that input", hint="choose another output path")
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputError(f"{what} must end in {' or '.join(suffixes)}"
                          f"{f', not {path.suffix}' if path.suffix else ''}",
                          hint=f"name a {' or '.join(suffixes)} file")
    return path


__all__ = ["check_output_file", "file_above", "same_file"]
