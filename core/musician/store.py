"""Append-only record stores and atomic files for a run's resumable experience.

A :class:`RecordStore` is a JSON-lines file, one record (a JSON object) per line, as learners keep
their experience in ``experience/`` (a pluck database, a list of episodes). It survives what
happens to long runs:

* **A killed writer.** Every record is one ``write`` of a whole line; a line torn by SIGKILL is
  the last one and has no newline.
* **A damaged file.** :meth:`RecordStore.load` checks every line; a bad one (not UTF-8, not JSON,
  not an object, refused by the store's ``check``) is skipped and reported with its line number,
  and the lines after it are kept. With ``repair=True`` the file is then rewritten atomically with
  the good records only, and the skipped lines are kept in ``<name>.skipped`` beside it.
* **A symlink.** No write follows a symlink: a store whose file (or directory) is a symlink is
  refused with :class:`StoreError` before anything is written, so the file it points to is never
  touched. Appends open the file with ``O_NOFOLLOW`` as well.

:func:`write_bytes_atomic` writes any other resumable file (a checkpoint, a take) so that it
appears complete under its final name or not at all, and refuses a symlinked path the same way.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from musician.audio_io import atomic_write
from musician.errors import MusicianError

log = logging.getLogger(__name__)

RecordCheck = Callable[[dict], "str | None"]
"""A store's own check of one record: ``None`` if it is good, else why not (one line)."""


class StoreError(MusicianError):
    """A run's experience store cannot be used safely (a symlink, an unreadable file)."""


@dataclass(frozen=True)
class StoreProblem:
    """One bad line of a store."""

    line: int
    """1-based line number in the file as it was read."""
    reason: str
    """Why it was skipped (one line)."""
    text: str
    """The line itself (undecodable bytes replaced)."""


def refuse_symlink(path: Path, what: str = "file") -> None:
    """Raise :class:`StoreError` if ``path`` or its directory is a symbolic link."""
    path = Path(path)
    for candidate in (path, path.parent):
        if candidate.is_symlink():
            raise StoreError(f"{what} {str(candidate)!r} is a symbolic link; musician does not "
                             "write through links (the file it points to was not touched)",
                             hint="remove the link or choose another --out")


def write_bytes_atomic(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace`` (never through a
    symlink: a symlinked ``path`` raises :class:`StoreError`)."""
    path = Path(path)
    refuse_symlink(path)
    return atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


class RecordStore:
    """An append-only JSON-lines file of records.

    Parameters
    ----------
    path:
        The file (created, with its directory, on the first :meth:`append`).
    check:
        Optional check of each loaded record (e.g. required keys); a record it refuses is a
        bad line like one that is not JSON.
    """

    def __init__(self, path: str | Path, check: RecordCheck | None = None) -> None:
        self.path = Path(path)
        self.check = check

    @property
    def skipped_path(self) -> Path:
        """Where :meth:`load` with ``repair=True`` keeps the lines it skipped."""
        return self.path.with_name(self.path.name + ".skipped")

    def load(self, repair: bool = True) -> tuple[list[dict], list[StoreProblem]]:
        """Every good record in file order, and the problems of the bad lines.

        Each bad line is logged as a warning with its line number; the records after it are
        kept. A last line torn by a killed writer is a bad line like any other (a complete
        record that only lacks its newline is kept). With ``repair`` and any problem or a
        missing final newline, the file is rewritten atomically with the good records and the
        bad lines are appended to :attr:`skipped_path`. A missing file is an empty store.
        """
        refuse_symlink(self.path, "experience file")
        if not self.path.exists():
            return [], []
        if not self.path.is_file():
            raise StoreError(f"experience file {str(self.path)!r} is not a regular file")
        try:
            data = self.path.read_bytes()
        except OSError as exc:
            raise StoreError(f"experience file {str(self.path)!r} cannot be read: "
                             f"{exc.strerror or exc}") from None
        records: list[dict] = []
        problems: list[StoreProblem] = []
        good_before: list[int] = []
        lines = data.split(b"\n")
        torn = lines[-1] != b""
        if not torn:
            lines = lines[:-1]
        for number, raw in enumerate(lines, start=1):
            if not raw.strip():
                continue
            reason = None
            record: Any = None
            try:
                record = json.loads(raw.decode("utf-8"))
            except UnicodeDecodeError:
                reason = "not UTF-8 text"
            except json.JSONDecodeError as exc:
                reason = f"not JSON ({exc.msg} at column {exc.colno})"
            if reason is None and not isinstance(record, dict):
                reason = f"a JSON {type(record).__name__}, not an object"
            if reason is None and self.check is not None:
                reason = self.check(record)
            if reason is None:
                records.append(record)
            else:
                problems.append(StoreProblem(number, reason, raw.decode("utf-8", "replace")))
                good_before.append(len(records))
        for p, before in zip(problems, good_before):
            log.warning("%s line %d: skipped a bad record (%s); %d record(s) after it kept",
                        self.path, p.line, p.reason, len(records) - before)
        if repair and (problems or torn):
            if problems:
                skipped = "".join(p.text + "\n" for p in problems)
                previous = (self.skipped_path.read_text(encoding="utf-8", errors="replace")
                            if self.skipped_path.is_file() and not self.skipped_path.is_symlink()
                            else "")
                write_bytes_atomic(self.skipped_path, (previous + skipped).encode("utf-8"))
                log.warning("%s: %d bad line(s) kept in %s", self.path, len(problems),
                            self.skipped_path.name)
            self.rewrite(records)
        return records, problems

    def append(self, record: Mapping[str, Any]) -> None:
        """Add one record as one line, written with one ``write`` (never through a symlink)."""
        line = (json.dumps(dict(record)) + "\n").encode("utf-8")
        refuse_symlink(self.path, "experience file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        try:
            fd = os.open(self.path, flags, 0o644)
        except OSError as exc:
            raise StoreError(f"experience file {str(self.path)!r} cannot be opened for writing: "
                             f"{exc.strerror or exc}",
                             hint="is it a symbolic link or in a read-only directory?") from None
        try:
            os.write(fd, line)
        finally:
            os.close(fd)

    def rewrite(self, records: list[Mapping[str, Any]]) -> None:
        """Replace the whole file with ``records``, atomically (temporary file + ``os.replace``)."""
        text = "".join(json.dumps(dict(r)) + "\n" for r in records)
        write_bytes_atomic(self.path, text.encode("utf-8"))

