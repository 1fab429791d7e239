"""``notes.json``: the notes heard in the target and in the performance, for the piano roll.

The runner writes it once per run; the report reads it. Times in seconds, pitches as MIDI
numbers, loudness in the plugin's dB (see :class:`musician.types.NoteEvent`)::

    {"target": [{"onset_s": 0.5, "pitch": 60, "velocity": 64.0, "duration_s": 0.0,
                 "intensity": 2, "loudness_db": 31.5}, ...],
     "performance": [...]}
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterable, Mapping

NOTES_FILE = "notes.json"
"""Name of the notes file inside a run directory."""


def notes_record(target: Iterable[Any], performance: Iterable[Any]) -> dict[str, list[dict]]:
    """The JSON-ready record of two note sequences (anything that is not a dataclass is skipped)."""
    def rows(notes: Iterable[Any]) -> list[dict]:
        return [dataclasses.asdict(n) for n in notes if dataclasses.is_dataclass(n)]
    return {"target": rows(target), "performance": rows(performance)}


def note_lists(data: Mapping[str, Any]) -> dict[str, list[dict]]:
    """The ``target`` and ``performance`` notes of a ``notes.json`` object (read by the report
    with :func:`~musician.report.run_report.read_run_json`, which warns once of a damaged file);
    an entry that is not a list of objects is empty."""
    lists = {}
    for key in ("target", "performance"):
        rows = data.get(key)
        lists[key] = [n for n in rows if isinstance(n, dict)] if isinstance(rows, list) else []
    return lists
