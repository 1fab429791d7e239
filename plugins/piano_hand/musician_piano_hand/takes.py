"""Babbling takes kept on disk, so that an interrupted run resumes its babbling.

Each take is one ``.npz`` file in ``experience/babbling/`` (``take_0003.npz``): the recorded samples
(float32), the strikes the key sensors measured (``strikes``: time s, key index, MIDI velocity;
key_sensor.py) and a JSON description naming the take's index, sample rate and a digest of the config,
seed and commands it was recorded with. A file is written atomically (temporary file and ``os.replace``, never through a
symlink), so after SIGKILL a take is either complete or absent. A file whose digest does not match
the commands the run would play now (another seed or config) is not used: that take is recorded
again, with a warning.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import logging
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from musician.store import refuse_symlink, write_bytes_atomic

log = logging.getLogger(__name__)

FORMAT = "musician_piano_hand/babbling-take/2"


def take_digest(config: Any, seed: int, commands: Sequence[tuple[float, Any]]) -> str:
    """SHA-256 of what a take depends on: the resolved config (a dataclass), the run's seed and
    the take's ``(start_s, Press)`` commands (start, finger, profile, level)."""
    text = json.dumps({"config": dataclasses.asdict(config), "seed": int(seed),
                       "commands": [_command_key(t, c) for t, c in commands]},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _command_key(t: float, command: Any) -> list[Any]:
    """What a take's digest records of one command: a press's start, finger, profile and level
    (and on the rail its position and key); a rail move's repr."""
    if not hasattr(command, "finger"):
        return [round(float(t), 9), repr(command)]
    out = [round(float(t), 9), command.finger, command.profile, repr(float(command.level))]
    if getattr(command, "position", None) is not None:
        out += [repr(command.position), command.key]
    return out


class TakeArchive:
    """The babbling takes of one run under ``directory`` (created on the first save)."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)

    def path(self, index: int) -> Path:
        """File of take ``index``."""
        return self.directory / f"take_{index:04d}.npz"

    def load(self, index: int, digest: str, sample_rate: int) -> np.ndarray | None:
        """The samples of take ``index`` if it was recorded with the same commands, else ``None``."""
        path = self.path(index)
        refuse_symlink(path, "babbling take")
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                samples = np.asarray(data["samples"], np.float32)
        except (OSError, ValueError, KeyError) as exc:
            log.warning("%s cannot be read (%s); recording that take again", path, exc)
            return None
        if (meta.get("format") != FORMAT or meta.get("digest") != digest
                or int(meta.get("sample_rate", 0)) != int(sample_rate)):
            log.warning("%s was recorded with other commands, config or seed; "
                        "recording that take again", path)
            return None
        return samples

    def load_strikes(self, index: int) -> np.ndarray:
        """The sensed strikes (rows: time s, key index, MIDI velocity) kept with take
        ``index`` (call after :meth:`load` found it); (0, 3) if none were kept."""
        try:
            with np.load(self.path(index), allow_pickle=False) as data:
                return np.asarray(data["strikes"], float).reshape(-1, 3)
        except (OSError, ValueError, KeyError):
            return np.zeros((0, 3))

    def save(self, index: int, digest: str, samples: np.ndarray, sample_rate: int,
             strikes: np.ndarray | None = None) -> Path:
        """Keep take ``index`` (atomically), with its sensed ``strikes`` (rows: time s, key
        index, MIDI velocity)."""
        meta = {"format": FORMAT, "index": int(index), "digest": digest,
                "sample_rate": int(sample_rate)}
        buffer = io.BytesIO()
        kept = np.zeros((0, 3)) if strikes is None else np.asarray(strikes, float).reshape(-1, 3)
        np.savez(buffer, samples=np.asarray(samples, np.float32), strikes=kept,
                 meta=np.array(json.dumps(meta)))
        refuse_symlink(self.directory, "experience directory")
        self.directory.mkdir(parents=True, exist_ok=True)
        return write_bytes_atomic(self.path(index), buffer.getvalue())
