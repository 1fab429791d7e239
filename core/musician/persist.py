"""Versioned JSON save and load for learned models: a format tag, a version, plain data.

A model file is one JSON object::

    {"format": "<tag>", "version": <int>, "data": {...}}

:func:`load_model` refuses, with :class:`~musician.errors.PluginError`, a missing file, a file
that is not JSON, a file of another format (a foreign model), a version it was not told to
accept, and data without the keys the caller requires. Nothing is ever unpickled: the file holds
JSON numbers, strings, lists and objects only (numpy arrays and scalars are written as lists and
numbers).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Collection, Mapping

import numpy as np

from musician.audio_io import atomic_write_text
from musician.errors import PluginError


def _plain(value: Any) -> Any:
    """``json.dumps`` fallback: numpy arrays and scalars as lists and numbers."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON data")


def save_model(path: str | Path, format_tag: str, data: Mapping[str, Any], version: int = 1) -> Path:
    """Write ``data`` under ``format_tag`` and ``version`` to ``path`` atomically; returns the path.

    Raises :class:`PluginError` if ``data`` holds something that is not JSON data (an object
    that would need pickling).
    """
    try:
        text = json.dumps({"format": format_tag, "version": int(version), "data": dict(data)},
                          indent=2, default=_plain)
    except (TypeError, ValueError) as error:
        raise PluginError(f"model {format_tag!r} cannot be saved as JSON: {error}",
                          hint="save numbers, strings, lists and dicts (numpy arrays are fine)") from None
    return atomic_write_text(path, text + "\n")


def load_model(path: str | Path, format_tag: str, versions: Collection[int] = (1,),
               required: Collection[str] = ()) -> dict[str, Any]:
    """The ``data`` object of a file written by :func:`save_model` with the same ``format_tag``.

    Parameters
    ----------
    path:
        The model file.
    format_tag:
        The tag the file must carry, e.g. ``"musician-drum-pad/loudness-map"``.
    versions:
        Versions this reader understands.
    required:
        Keys ``data`` must contain.

    Raises :class:`PluginError` (one line naming the file and the cause) for a missing, corrupt,
    foreign, wrong-version or incomplete file.
    """
    path = Path(path)
    hint = f"load a model directory written by the plugin that writes {format_tag!r}"
    if not path.is_file():
        raise PluginError(f"no model file {str(path)!r}", hint=hint)
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise PluginError(f"model file {str(path)!r} is not valid JSON ({type(error).__name__})",
                          hint=hint) from None
    if not isinstance(document, dict) or document.get("format") != format_tag:
        found = document.get("format") if isinstance(document, dict) else None
        raise PluginError(f"model file {str(path)!r} is not a {format_tag!r} model "
                          f"(format: {found!r})", hint=hint)
    version = document.get("version")
    if version not in set(versions):
        raise PluginError(f"model file {str(path)!r} has version {version!r} of {format_tag!r}; "
                          f"this reader understands {sorted(versions)}", hint=hint)
    data = document.get("data")
    if not isinstance(data, dict):
        raise PluginError(f"model file {str(path)!r} has no data object", hint=hint)
    missing = sorted(k for k in required if k not in data)
    if missing:
        raise PluginError(f"model file {str(path)!r} lacks {', '.join(missing)}", hint=hint)
    return data
