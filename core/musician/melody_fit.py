"""Fitting the target melody onto the instrument, and the common melody metrics of a run.

The runner calls these (``musician run --transpose auto|none|N --unplayable skip|error``):

* :func:`fit_melody` shifts the target's notes by the transposition the user asked for (``auto``:
  the shift that makes the most notes playable, the smallest shift on a tie; see
  :func:`musician.melody.choose_transposition`). Notes still unplayable after the shift are
  refused with one :class:`~musician.errors.AudioInputError` line (``error``, the default) or
  listed in a warning and left out (``skip``). What the instrument can play is what it declares
  through :meth:`Instrument.playable <musician.interfaces.Instrument.playable>` (default: one of
  its ``notes``; the guzheng accepts every octave of its pentatonic pitch classes).
* :func:`common_melody_metrics` scores the performance against the fitted melody, hearing the
  performance audio with the core's transcriber (:func:`musician.hearing.transcribe`), the same
  ears for every instrument. The keys and units are :data:`musician.melody.MELODY_METRIC_SPECS`.
* :func:`merge_metrics` puts them beside the plugin's own metrics. A plugin figure of the same
  name is never overwritten: it is kept as ``plugin_<name>`` (with its MetricSpec), and the
  common name holds the core's figure, which means the same on every instrument.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from musician.errors import AudioInputError, ConfigError, PluginError
from musician.interfaces import Instrument
from musician.melody import MELODY_METRIC_SPECS, Transposition, choose_transposition, match_notes
from musician.types import Audio, MetricSpec, NoteEvent, Score, note_name

log = logging.getLogger(__name__)

TRANSPOSE_HELP = ("auto (the shift that makes the most notes playable, the smallest on a tie), "
                  "none, or a number of semitones")
UNPLAYABLE_MODES = ("error", "skip")
PLUGIN_PREFIX = "plugin_"
"""A plugin metric whose name the core's common metrics use is kept under this prefix."""


@dataclass(frozen=True)
class FittedMelody:
    """A target melody after transposing it and leaving out what cannot be played."""

    notes: tuple[NoteEvent, ...]
    """The notes to play: pitches shifted, skipped notes left out (unpitched notes kept)."""
    transposition: Transposition
    skipped: tuple[NoteEvent, ...] = ()
    """The skipped notes, at their transposed pitch."""


def instrument_pitches(instrument: Instrument) -> frozenset[int]:
    """Every MIDI pitch 0-127 the instrument declares playable (``Instrument.playable``)."""
    return frozenset(p for p in range(128) if instrument.playable(p))


def check_modes(transpose: str | int, unplayable: str) -> None:
    """ConfigError for a ``--transpose`` or ``--unplayable`` value that means nothing."""
    if unplayable not in UNPLAYABLE_MODES:
        raise ConfigError(f"--unplayable must be skip or error, got {unplayable!r}")
    choose_transposition([60], [60], transpose)  # raises for a bad transpose value


def _names(notes: Iterable[NoteEvent]) -> str:
    """``"C4, C#4 (first at 0.70 s)"``: the distinct pitches, and when the first is."""
    notes = list(notes)
    names = ", ".join(note_name(p) for p in sorted({int(n.pitch) for n in notes}))
    return f"{names} (first at {min(n.onset_s for n in notes):.2f} s)"


def fit_melody(notes: Iterable[NoteEvent], instrument: Instrument, transpose: str | int = "auto",
               unplayable: str = "error", source: str = "", what: str = "score",
               shift_from: str | None = None, heard_by: str | None = None) -> FittedMelody:
    """The notes shifted onto the instrument; AudioInputError (exit 2) naming the notes still
    unplayable with ``unplayable="error"``, or when no note at all could be played.
    ``shift_from`` names what fixed a number ``transpose`` when the user did not (``"the
    score"``: a target moves with its score), for the hint. ``heard_by`` names a hearing learnt
    while exploring that heard ``notes`` (``"the learner's hearing"``): when none of them can be
    played, that hearing is what failed, a PluginError that says so."""
    check_modes(transpose, unplayable)
    notes = tuple(notes)
    pitched = [n for n in notes if n.pitch is not None]
    t = choose_transposition([int(n.pitch) for n in pitched], instrument_pitches(instrument),
                             transpose)
    shift = t.shift_semitones
    shifted = [n if n.pitch is None else dataclasses.replace(n, pitch=int(n.pitch) + shift)
               for n in notes]
    bad = [n for n in shifted if n.pitch is not None and not instrument.playable(int(n.pitch))]
    by = f" even transposed by {shift:+d} semitones" if shift else ""
    plays = ", ".join(note_name(p) for p in instrument.notes)
    if bad and (unplayable == "error" or len(bad) == len(pitched)):
        extent = ("none of its notes" if len(bad) == len(pitched)
                  else f"{len(bad)} of its {len(pitched)} notes")
        message = (f"the {what} {source!r} asks for notes the instrument cannot play{by} "
                   f"({extent}): {_names(bad)}; it plays {plays}")
        if len(bad) < len(pitched):
            raise AudioInputError(message, hint="pass --unplayable skip to play the others, or "
                                                "another --transpose")
        if heard_by is not None:
            raise PluginError(
                f"{heard_by} heard none of the notes of the {what} {source!r} on the instrument: "
                f"it heard {_names(bad)}, and the instrument plays {plays}",
                hint="that hearing is learnt while exploring: explore longer or with other "
                     "settings (`musician run --keys`); `musician transcribe TARGET` shows the "
                     "notes the core hears in the target")
        if shift_from is not None:
            hint = (f"the {what} is transposed as {shift_from} is ({shift:+d} semitones): give "
                    f"a {what} that matches {shift_from}")
        elif transpose == "auto":
            hint = (f"no shift that --transpose auto tries brings a note of it onto {plays}: "
                    f"give a {what} nearer that range")
        else:
            hint = "try --transpose auto, or another --transpose"
        raise AudioInputError(message, hint=hint)
    if shift:
        log.info("the %s is transposed by %+d semitones to fit the instrument", what, shift)
    if bad:
        log.warning("%d of the %d notes of the %s cannot be played%s and are skipped: %s",
                    len(bad), len(pitched), what, by, _names(bad))
    keep = tuple(n for n in shifted if n not in bad)
    return FittedMelody(keep, t, tuple(bad))


def common_melody_metrics(reference: Iterable[NoteEvent], performance: Audio,
                          fitted: FittedMelody | None) -> dict[str, float | int | None]:
    """The common melody metrics of a performance against the fitted melody ``reference``
    (already transposed): the performance audio is heard by the core's transcriber. Figures that
    cannot be computed (nothing heard, fewer than three matches) are None."""
    from musician.hearing import transcribe
    from musician.melody import melody_metrics

    reference = Score(tuple(n for n in reference if n.pitch is not None))
    try:
        played = transcribe(performance)
    except AudioInputError as exc:
        log.warning("the performance could not be transcribed: %s", exc.message)
        played = Score(())
    metrics: dict[str, Any] = melody_metrics(reference, played)
    if fitted is not None:
        metrics["melody_transposition_semitones"] = fitted.transposition.shift_semitones
        metrics["melody_notes_unplayable"] = len(fitted.skipped)
    matched = len(match_notes(reference, played))
    log.info("the core heard %d notes in the performance; %d of the %d melody notes matched",
             len(played), matched, len(reference))
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in metrics.items()}


def merge_metrics(plugin_metrics: Mapping[str, Any], plugin_specs: Mapping[str, MetricSpec],
                  common: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, MetricSpec]]:
    """The plugin's metrics with the common ones beside them, and all their specs; a plugin
    metric of a common name moves to ``plugin_<name>`` (logged), so no figure is lost."""
    metrics, specs = dict(plugin_metrics), dict(plugin_specs)
    for key, value in common.items():
        if key in metrics:
            metrics[PLUGIN_PREFIX + key] = metrics.pop(key)
            if key in specs:
                specs[PLUGIN_PREFIX + key] = specs.pop(key)
            log.info("the plugin's own %s is kept as %s%s; %s is the core's common figure",
                     key, PLUGIN_PREFIX, key, key)
        metrics[key] = value
        specs[key] = MELODY_METRIC_SPECS[key]
    return metrics, specs


__all__ = ["FittedMelody", "check_modes", "common_melody_metrics", "fit_melody",
           "instrument_pitches", "merge_metrics"]
