"""``notes.json``: the notes heard in the target and in the performance, for the piano roll.

The runner writes it once per run; the report reads it. Times in seconds, pitches as MIDI
numbers, loudness in the plugin's dB (see :class:`musician.types.NoteEvent`)::

    {"target": [{"onset_s": 0.5, "pitch": 60, "velocity": 64.0, "duration_s": 0.0,
                 "intensity": 2, "loudness_db": 31.5}, ...],
     "performance": [...]}
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Iterable

NOTES_FILE = "notes.json"
"""Name of the notes file inside a run directory."""


def notes_record(target: Iterable[Any], performance: Iterable[Any]) -> dict[str, list[dict]]:
    """The JSON-ready record of two note sequences (anything that is not a dataclass is skipped)."""
    def rows(notes: Iterable[Any]) -> list[dict]:
        return [dataclasses.asdict(n) for n in notes if dataclasses.is_dataclass(n)]
    return {"target": rows(target), "performance": rows(performance)}


def read_notes(run_dir: Path) -> dict[str, list[dict]]:
    """``notes.json`` of a run directory; empty lists when it is missing or unreadable."""
    try:
        data = json.loads((Path(run_dir) / NOTES_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {"target": [], "performance": []}
    return {key: [n for n in data.get(key, []) if isinstance(n, dict)]
            for key in ("target", "performance")} if isinstance(data, dict) else \
        {"target": [], "performance": []}
