"""Safe run directories: checked ``--out``, one run at a time, no mixing of two runs' data.

:func:`check_out_dir` refuses an ``--out`` that cannot be a run directory (an empty string, an
existing file, a path under a file, a place that cannot be written) before any work.
:class:`RunDirectory` guards a run directory for the duration of a run:

- ``run.lock`` holds the process id of the run writing into it, under an exclusive
  :func:`fcntl.flock` lock that the kernel releases when that process dies (even by SIGKILL). A
  second concurrent run into the same directory is refused. A lock file left behind by a dead
  process tells the next start that the last run was interrupted; its ``meta.json`` is then
  marked ``"interrupted"``.
- ``experience/manifest.json`` records the plugin, its version, the SHA-256 of the resolved
  config and the seed. A rerun into the directory with any of them different is refused (its
  experience would be reused under another config); ``force=True`` moves the old directory
  aside (``<name>.old-<timestamp>``) and starts afresh.
- The outputs of the previous run (metrics, audio, plots, model, report) are removed once the
  rerun's inputs are accepted (the runner calls :meth:`RunDirectory.remove_stale_outputs` just
  before exploring), so that a failed rerun never leaves them beside the new config, and a
  rerun refused for its inputs (a missing target, an unplayable score) leaves the last run as
  it was.
"""

from __future__ import annotations

import datetime as dt
import errno
import fcntl
import hashlib
import json
import logging
import os
import shutil
import socket
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from musician.errors import MusicianError, exception_line, file_problem, shorten, utf8_name
from musician.outputs import file_above

log = logging.getLogger(__name__)

LOCK_NAME = "run.lock"
MANIFEST = Path("experience") / "manifest.json"
STALE_OUTPUTS = ("metrics.json", "metric_specs.json", "notes.json", "heard.mid", "audio", "plots",
                 "model", "report.html", "report.md")
"""What a run writes that a rerun must not find left over from the previous one."""


class RunDirectoryError(MusicianError):
    """The run directory cannot be used: not writable, in use, or made by another run."""


def check_out_dir(out: str | Path | None, create: bool = True) -> Path | None:
    """``out`` as a Path if a run directory can be made there; RunDirectoryError otherwise.

    Creates the directory and its parents (with ``create=False`` only checks that the nearest
    existing parent is writable). ``None`` (the default run directory) passes."""
    if out is None:
        return None
    text = str(out)
    if not text.strip():
        raise RunDirectoryError("--out is an empty path", hint="name a new or empty directory")
    if not utf8_name(text):
        raise RunDirectoryError(f"--out {text!r} is not a UTF-8 name (its run files, log and page "
                                "name it)", hint="choose a name in UTF-8")
    path = Path(text)
    try:
        if path.is_symlink() and not path.exists():
            raise RunDirectoryError(f"--out {text!r} is a broken symbolic link (to "
                                    f"{os.readlink(path)!r})", hint="remove the link or name another directory")
        if path.exists() and not path.is_dir():
            raise RunDirectoryError(f"--out {text!r} is an existing file, not a directory",
                                    hint="name a new or empty directory")
        parent = file_above(path)
        if parent is not None:
            raise RunDirectoryError(f"--out {text!r} lies under {str(parent)!r}, which is a "
                                    "file", hint="name a directory whose parents are directories")
        host = run_directory_above(path)
        if host is not None:  # its files would mix with the run's, and move with its --force
            raise RunDirectoryError(f"--out {text!r} lies inside the run directory {str(host)!r}",
                                    hint="choose a directory outside it")
    except OSError as exc:  # a name too long for the file system, a folder that cannot be searched
        raise RunDirectoryError(f"cannot use --out {shorten(repr(text), 80)}: "
                                f"{exc.strerror or exception_line(exc)}",
                                hint="choose a shorter name or another directory") from None
    if not create:
        existing = next((p for p in (path, *path.parents) if p.exists()), Path("."))
        if not os.access(existing, os.W_OK | os.X_OK):
            raise RunDirectoryError(f"cannot create the run directory {text!r}: "
                                    f"{str(existing)!r} is not writable",
                                    hint="choose a directory you can write to")
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirectoryError(f"cannot create the run directory {text!r}: "
                                f"{exc.strerror or exception_line(exc)}",
                                hint="choose a directory you can write to") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise RunDirectoryError(f"the run directory {text!r} is not writable",
                                hint="choose a directory you can write to")
    return path


def config_hash(config: dict[str, Any]) -> str:
    """SHA-256 of a resolved config (as :func:`musician.config.to_dict` gives it)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class Manifest:
    """What the experience of a run directory was made with."""

    plugin: str
    version: str
    config_sha256: str
    seed: int
    learner: str = ""
    """The learner that gathered the experience (the plugin's default: its name)."""

    def differences(self, other: "Manifest") -> list[str]:
        """What differs from ``other`` (the directory's), one phrase each."""
        out = []
        if self.plugin != other.plugin:
            out.append(f"plugin {other.plugin!r} (now {self.plugin!r})")
        if self.version != other.version:
            out.append(f"version {other.version} (now {self.version})")
        if self.config_sha256 != other.config_sha256:
            out.append(f"another config (sha256 {other.config_sha256[:12]}, "
                       f"now {self.config_sha256[:12]})")
        if self.seed != other.seed:
            out.append(f"seed {other.seed} (now {self.seed})")
        if self.learner != other.learner:
            out.append(f"learner {other.learner!r} (now {self.learner!r})")
        return out


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _atomic_json(path: Path, data: Any) -> None:
    from musician.audio_io import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def run_directory_above(path: Path) -> Path | None:
    """The nearest existing folder above ``path`` that is a run directory, if any."""
    for parent in Path(os.path.abspath(path)).parents:
        if parent.is_dir() and is_run_directory(parent):
            return parent
    return None


def is_run_directory(path: Path) -> bool:
    """True if ``path`` was made by a musician run: it holds a run's lock file, its experience's
    manifest, or a ``meta.json`` naming the plugin that ran. A folder that merely holds a file
    called ``config.json`` (or ``meta.json``, or an ``experience/`` folder) of its own is not."""
    path = Path(path)
    if (path / LOCK_NAME).exists() or (path / MANIFEST).is_file():
        return True
    return isinstance(meta_value(path, "plugin"), str)


def read_json(path: Path) -> Any:
    """The JSON value in ``path``, or None when it is missing or cannot be read or parsed."""
    return read_json_saying_why(path)[0]


def read_json_saying_why(path: Path) -> tuple[Any, str | None]:
    """The JSON value in ``path`` and None, or None and why there is none (the end of a
    sentence: ``"is not valid JSON (line 1 column 31)"``, ``"does not exist"``)."""
    path = Path(path)
    problem = file_problem(path)
    if problem is not None:
        return None, problem
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        return None, f"is not UTF-8 text (byte {exc.start})"
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror or type(exc).__name__})"
    if not text.strip():
        return None, "is empty"
    try:
        return json.loads(text), None
    except json.JSONDecodeError as exc:
        return None, f"is not valid JSON (line {exc.lineno} column {exc.colno})"
    except ValueError as exc:  # a number too long to convert
        return None, f"is not valid JSON ({str(exc)[:80]})"


def read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``, or ``{}`` when it is missing, unreadable or not an object."""
    data = read_json(path)
    return data if isinstance(data, dict) else {}


def meta_value(run_dir: Path, key: str) -> Any:
    """What ``run_dir``'s ``meta.json`` records under ``key``; ``None`` if the file or the key is
    missing or cannot be read."""
    return read_json_object(Path(run_dir) / "meta.json").get(key)


def read_manifest(run_dir: Path, hint: str = "choose another --out") -> Manifest | None:
    """The manifest of ``run_dir``'s experience (``experience/manifest.json``), ``None`` if the
    directory holds no experience yet. RunDirectoryError (with ``hint``) if the manifest cannot
    be read, or if there is experience without one (made by an older musician?): such a
    directory cannot be checked."""
    path = Path(run_dir) / MANIFEST
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise RunDirectoryError(f"{str(path)!r} is not a regular file", hint=hint)
    if not path.exists():
        experience = Path(run_dir) / MANIFEST.parent
        if experience.is_dir() and any(experience.iterdir()):
            raise RunDirectoryError(f"{str(run_dir)!r} holds experience without a manifest "
                                    "(made by an older musician?): it cannot be checked",
                                    hint=hint)
        return None
    try:
        return Manifest(**json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, TypeError) as exc:
        raise RunDirectoryError(f"{str(path)!r} cannot be read: {exception_line(exc)}",
                                hint=hint) from None


class RunDirectory:
    """Exclusive, checked use of one run directory (see the module docstring).

    Use :meth:`open` before writing anything and :meth:`close` when the run ends."""

    def __init__(self, path: Path, force: bool = False) -> None:
        self.path = Path(path)
        self.force = force
        self.moved_aside: Path | None = None
        self.was_interrupted = False
        self._fd: int | None = None

    # -- locking -------------------------------------------------------------------------------

    def _acquire(self) -> bool:
        """Take the lock; returns True if a dead run's lock file was found (interrupted)."""
        lock = self.path / LOCK_NAME
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                holder = self._lock_holder(lock)
                raise RunDirectoryError(
                    f"another run{f' (pid {holder})' if holder else ''} is writing into "
                    f"{str(self.path)!r}", hint="wait for it to finish, or choose another --out")
            if os.path.exists(lock) and os.stat(lock).st_ino == os.fstat(fd).st_ino:
                break
            os.close(fd)  # the file was replaced while we waited: lock the new one
        previous = os.read(fd, 4096)
        interrupted = bool(previous.strip())
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "started": dt.datetime.now(dt.timezone.utc).isoformat()}
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, (json.dumps(info) + "\n").encode())
        os.fsync(fd)
        self._fd = fd
        return interrupted

    @staticmethod
    def _lock_holder(lock: Path) -> int | None:
        try:
            pid = int(json.loads(lock.read_text(encoding="utf-8"))["pid"])
        except (OSError, ValueError, KeyError, TypeError):
            return None
        return pid if _process_alive(pid) else None

    def _release(self) -> None:
        if self._fd is None:
            return
        lock = self.path / LOCK_NAME
        try:
            if lock.exists() and os.stat(lock).st_ino == os.fstat(self._fd).st_ino:
                lock.unlink()
        finally:
            os.close(self._fd)
            self._fd = None

    # -- the run's life ------------------------------------------------------------------------

    def open(self, manifest: Manifest, clean: bool = True) -> None:
        """Check, lock and prepare the directory for a run with ``manifest``. ``clean=False``
        leaves the previous run's outputs in place until :meth:`remove_stale_outputs` (a run
        whose inputs may still be refused must not lose the last run's results first)."""
        self.path.mkdir(parents=True, exist_ok=True)
        self._refuse_foreign()
        interrupted = self._acquire()
        try:
            self.was_interrupted = self._mark_interrupted(interrupted)
            if self.force and self._has_content():
                self._move_aside()
            else:
                self._check_manifest(manifest)
            if clean:
                self.remove_stale_outputs()
            (self.path / MANIFEST.parent).mkdir(parents=True, exist_ok=True)
            _atomic_json(self.path / MANIFEST, asdict(manifest))
        except BaseException:
            self._release()
            raise

    def holds_earlier_run(self) -> bool:
        """True if the directory holds the meta.json of an earlier run (after :meth:`open`;
        ``--force`` moved any aside)."""
        return (self.path / "meta.json").is_file()

    def close(self) -> None:
        """Release the lock (safe twice)."""
        self._release()

    def __enter__(self) -> "RunDirectory":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- steps ---------------------------------------------------------------------------------

    def _entries(self) -> list[str]:
        return sorted(p.name for p in self.path.iterdir())

    def _has_content(self) -> bool:
        return any(name != LOCK_NAME for name in self._entries())

    def _refuse_foreign(self) -> None:
        """A non-empty directory that is no run directory (the current directory, a home
        directory) is never written into, nor moved aside."""
        entries = self._entries()
        if entries and not is_run_directory(self.path):
            shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
            raise RunDirectoryError(f"{str(self.path)!r} holds files ({shown}) and is not a "
                                    "musician run directory",
                                    hint="choose a new or empty directory for --out")

    def _mark_interrupted(self, lock_left_behind: bool) -> bool:
        """Mark a dead run's meta.json ``"interrupted"``; True if there was one."""
        meta_path = self.path / "meta.json"
        meta = (read_json_object(meta_path)
                if meta_path.is_file() and not meta_path.is_symlink() else {})
        running = meta.get("status") == "running"
        if not (running or lock_left_behind):
            return False
        if running:
            meta["status"] = "interrupted"
            meta["interrupted_detected_at"] = dt.datetime.now(dt.timezone.utc).isoformat()
            _atomic_json(meta_path, meta)
        log.warning("the previous run into %s was interrupted (its process is gone); %s",
                    self.path, "starting afresh" if self.force else "resuming from its experience")
        return True

    def _check_manifest(self, manifest: Manifest) -> None:
        hint = ("use --force to start afresh (the old directory is moved aside), or choose "
                "another --out")
        old = read_manifest(self.path, hint=hint)
        if old is None:
            return
        differences = manifest.differences(old)
        if differences:
            raise RunDirectoryError(f"{str(self.path)!r} holds the experience of a run with "
                                    f"{', '.join(differences)}; it would be reused", hint=hint)

    def _move_aside(self) -> None:
        """Rename the directory to ``<name>.old-<timestamp>`` and lock a fresh one.
        RunDirectoryError (nothing moved) for the current directory or one above it, which the
        process is in, and for a rename the system refuses."""
        here, path = Path.cwd().resolve(), self.path.resolve()
        if path == here or path in here.parents:
            raise RunDirectoryError(f"--force cannot move {str(self.path)!r} aside: this command "
                                    "runs inside it", hint="run it from another directory")
        stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        aside = self.path.with_name(f"{self.path.name}.old-{stamp}")
        n = 1
        while aside.exists():
            aside = self.path.with_name(f"{self.path.name}.old-{stamp}-{n}")
            n += 1
        old_fd = self._fd
        try:
            os.rename(self.path, aside)
        except OSError as exc:  # a read-only parent, a mount point
            raise RunDirectoryError(f"--force cannot move {str(self.path)!r} aside: "
                                    f"{exc.strerror or exception_line(exc)}",
                                    hint="move it yourself, or choose another --out") from None
        self.path.mkdir()
        self._fd = None
        try:
            self._acquire()
        finally:
            if old_fd is not None:
                (aside / LOCK_NAME).unlink(missing_ok=True)
                os.close(old_fd)
        self.moved_aside = aside
        log.warning("--force: the previous run directory was moved to %s", aside)

    def remove_stale_outputs(self) -> None:
        """Remove the previous run's outputs (:data:`STALE_OUTPUTS`)."""
        for name in STALE_OUTPUTS:
            path = self.path / name
            if path.is_symlink() or path.is_file():
                path.unlink()
            elif path.is_dir():
                shutil.rmtree(path)


__all__ = ["RunDirectory", "RunDirectoryError", "Manifest", "check_out_dir", "config_hash",
           "is_run_directory", "read_manifest", "LOCK_NAME", "MANIFEST", "STALE_OUTPUTS"]
