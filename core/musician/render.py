"""``musician render``: a score through a plugin's audio model alone (no physics, no learning).

The plugin's instrument is built from its resolved config (``--set``/``--config`` apply), the
MIDI file is read into a :class:`~musician.types.Score`, and
:meth:`Instrument.render <musician.interfaces.Instrument.render>` turns it into audio (each note
as the instrument's nominal excitation), written as float32 mono WAV/FLAC at the instrument's
rate. Every random draw of the audio model comes from ``seed``.

Refused before anything is rendered: an output that is not ``.wav``/``.flac`` or is the score
itself (:func:`musician.outputs.check_output_file`), and a score whose end plus the tail lasts longer than the
plugin's longest target (``registrar.longest_target``, the bound ``musician run`` applies).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from musician import audio_io
from musician.contracts import checked_audio
from musician.errors import AudioInputError, PluginError, TargetError
from musician.outputs import check_output_file
from musician.registry import PluginRegistry
from musician.types import Audio, Score, note_name

RENDER_SUFFIXES = (".wav", ".flac")
"""The audio files ``musician render`` writes (:func:`~musician.audio_io.write_audio`)."""


def check_render_length(score: Score, tail_s: float, longest_s: float, source: str,
                        plugin: str) -> None:
    """AudioInputError if ``score`` with its tail lasts longer than ``plugin`` accepts."""
    total = score.end_s + tail_s
    if total > longest_s:
        raise AudioInputError(f"the score {source!r} ends at {score.end_s:.1f} s, {total:.1f} s "
                              f"with the {tail_s:g} s tail; plugin {plugin!r} renders at most "
                              f"{longest_s:g} s", hint="give a shorter score or a shorter --tail")


def render_score(registry: PluginRegistry, plugin: str, score_path: Path, out_path: Path,
                 layers: Sequence[Mapping[str, Any]] = (), seed: int = 0,
                 tail_s: float = 1.0) -> Audio:
    """Render ``score_path`` through ``plugin``'s instrument to ``out_path``; returns the audio.

    Raises :class:`~musician.errors.AudioInputError` for an unreadable score or one longer
    than the plugin's longest target (with the tail),
    :class:`~musician.errors.OutputError` for an ``out_path`` that cannot be written, is the
    score or is not ``.wav``/``.flac``,
    :class:`TargetError` for one with
    pitches the instrument does not have (naming them and the instrument's notes, as ``plan()``
    does for such a target), :class:`PluginError` for a plugin without an instrument or config.
    """
    from musician.runner import resolve_config

    check_output_file(Path(out_path), f"the output {str(out_path)!r}", RENDER_SUFFIXES,
                      (score_path,))
    info = registry.get(plugin)
    config = resolve_config(info, *layers)
    score = audio_io.read_score(score_path)
    check_render_length(score, tail_s, info.longest_target_s, str(score_path), plugin)
    if "instrument" not in info.components:
        raise PluginError(f"plugin {plugin!r} registers no instrument", hint="it cannot render")
    instrument = info.component("instrument")(config)
    try:
        notes = set(instrument.notes)
        foreign = sorted({n.pitch for n in score if n.pitch not in notes},
                         key=lambda p: -1 if p is None else p)
        if foreign:
            names = ", ".join("unpitched" if p is None else f"{note_name(p)} ({p})" for p in foreign)
            raise TargetError(
                f"score {str(score_path)!r} has notes the {plugin} instrument lacks: {names}",
                hint=f"its notes are {', '.join(instrument.note_names)}")
        audio = checked_audio(instrument.render(score, np.random.default_rng(seed), tail_s=tail_s),
                              instrument)
    finally:
        instrument.close()
    audio_io.write_audio(out_path, audio)
    return audio
