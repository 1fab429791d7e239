"""``musician render``: a score through a plugin's audio model alone (no physics, no learning).

The plugin's instrument is built from its resolved config (``--set``/``--config`` apply), the
MIDI file is read into a :class:`~musician.types.Score`, and
:meth:`Instrument.render <musician.interfaces.Instrument.render>` turns it into audio (each note
as the instrument's nominal excitation), written as float32 mono WAV/FLAC at the instrument's
rate. Every random draw of the audio model comes from ``seed``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from musician import audio_io
from musician.errors import PluginError, TargetError
from musician.registry import PluginRegistry
from musician.types import Audio, note_name


def render_score(registry: PluginRegistry, plugin: str, score_path: Path, out_path: Path,
                 layers: Sequence[Mapping[str, Any]] = (), seed: int = 0,
                 tail_s: float = 1.0) -> Audio:
    """Render ``score_path`` through ``plugin``'s instrument to ``out_path``; returns the audio.

    Raises :class:`~musician.errors.AudioInputError` for an unreadable score,
    :class:`~musician.errors.OutputError` for an ``out_path`` that cannot be written,
    :class:`TargetError` for one with
    pitches the instrument does not have (naming them and the instrument's notes, as ``plan()``
    does for such a target), :class:`PluginError` for a plugin without an instrument or config.
    """
    from musician.runner import resolve_config

    info = registry.get(plugin)
    config = resolve_config(info, *layers)
    score = audio_io.read_score(score_path)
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
        audio = instrument.render(score, np.random.default_rng(seed), tail_s=tail_s)
    finally:
        instrument.close()
    audio_io.write_audio(out_path, audio)
    return audio
