"""Inputs checked before any work: the target's length and format, and the score's notes.

:func:`check_audio_file` reads only the header (``soundfile.info``): a target longer than the
plugin accepts is refused without decoding it, and a truncated file (its header promises more
than it holds) gives one warning line. :func:`check_playable` refuses a score (before any
exploration) or the notes heard in a target (right after hearing) that hold notes the
instrument cannot play, naming them; a score with no playable note at all is refused too.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Iterable

from musician.audio_io import check_sample_rate
from musician.errors import AudioInputError, exception_line, file_problem
from musician.interfaces import Instrument
from musician.types import NoteEvent, note_name

log = logging.getLogger(__name__)

TRUNCATED = re.compile(r"\(should be \d+\)")
"""How libsndfile's header report (``soundfile.info(...).extra_info``) marks a chunk that holds
less than its header promises, e.g. ``data : 359414 (should be 99956)``; its other remarks (an
8-bit mono file's odd-length data chunk "should be an even number of bytes") are not truncation."""


def check_audio_file(path: str | Path, longest_s: float, plugin: str = "") -> float:
    """The duration (s) of audio file ``path``, read from its header; AudioInputError if it
    cannot be read or lasts longer than ``longest_s``."""
    import soundfile as sf

    path = Path(path)
    problem = file_problem(path)
    if problem:
        raise AudioInputError(f"audio file {str(path)!r} {problem}", hint="give a WAV or FLAC file")
    try:
        info = sf.info(str(path))
    except Exception as exc:  # soundfile raises LibsndfileError, RuntimeError, TypeError...
        raise AudioInputError(f"audio file {str(path)!r} cannot be read: {exception_line(exc)}",
                              hint="is it a valid WAV or FLAC file?") from None
    duration = float(info.frames) / float(info.samplerate) if info.samplerate else 0.0
    if duration > longest_s:
        who = f"plugin {plugin!r}" if plugin else "this plugin"
        raise AudioInputError(f"audio file {str(path)!r} lasts {duration:.1f} s; {who} accepts "
                              f"targets of at most {longest_s:g} s",
                              hint="cut the target shorter")
    check_sample_rate(path, info.samplerate)
    if TRUNCATED.search(info.extra_info or ""):
        log.warning("audio file %s is truncated (its header promises more than the file holds); "
                    "using the %.2f s that are there", path, duration)
    return duration


def _names(pitches: Iterable[int]) -> str:
    return ", ".join(note_name(p) for p in sorted(set(pitches)))


def check_playable(notes: Iterable[NoteEvent], instrument: Instrument, source: str,
                   what: str = "score") -> None:
    """AudioInputError naming the notes of ``notes`` the instrument cannot play (pitchless
    notes are not judged); also if no note at all is playable."""
    notes = list(notes)
    pitched = [int(n.pitch) for n in notes if n.pitch is not None]
    unplayable = [p for p in pitched if not instrument.playable(p)]
    if unplayable:
        playable = [p for p in pitched if p not in unplayable]
        extent = ("none of its notes" if not playable
                  else f"{len(unplayable)} of its {len(pitched)} notes")
        raise AudioInputError(
            f"the {what} {source!r} asks for notes the instrument cannot play ({extent}): "
            f"{_names(unplayable)}; it plays {_names(instrument.notes)}",
            hint=f"give a {what} on the instrument's notes")
    if what == "score" and not pitched:
        raise AudioInputError(f"the score {source!r} holds no playable note",
                              hint="give a score with pitched notes")


def check_score_length(end_s: float, longest_s: float, source: str, plugin: str = "") -> None:
    """AudioInputError if a score lasts longer than the plugin accepts."""
    if end_s > longest_s:
        who = f"plugin {plugin!r}" if plugin else "this plugin"
        raise AudioInputError(f"the score {source!r} lasts {end_s:.1f} s; {who} accepts targets "
                              f"of at most {longest_s:g} s", hint="give a shorter score")


__all__ = ["check_audio_file", "check_playable", "check_score_length"]
