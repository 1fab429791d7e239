"""Inputs the checks make up: actions at the corners of an action space, targets a learner cannot
play, scores that differ from what was heard, and foreign or corrupt model directories."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Any, Callable

import numpy as np

from musician.types import NoteEvent, Score, Target

RANDOM_ACTIONS = 8
"""Seeded random actions tried besides the corners of the action space."""

MAX_CORNERS = 8
"""At most this many corners of a box action space (all of them up to 3 dimensions)."""


def probe_actions(space: Any, seed: int = 0, n_random: int = RANDOM_ACTIONS) -> list[tuple[str, Any]]:
    """``(label, action)`` pairs: the corners of ``space`` (the lows, the highs, alternations)
    and ``n_random`` seeded samples of it."""
    import gymnasium.spaces as spaces

    corners: list[tuple[str, Any]] = []
    if isinstance(space, spaces.Box):
        low, high = np.broadcast_to(space.low, space.shape), np.broadcast_to(space.high, space.shape)
        if np.all(np.isfinite(low)) and np.all(np.isfinite(high)):
            flat_low, flat_high = low.ravel(), high.ravel()
            d = flat_low.size
            if d <= 3:
                patterns = [[(k >> i) & 1 for i in range(d)] for k in range(2 ** d)]
            else:
                alternate = [i % 2 for i in range(d)]
                patterns = [[0] * d, [1] * d, alternate, [1 - a for a in alternate]]
            for bits in patterns[:MAX_CORNERS]:
                value = np.where(np.asarray(bits, bool), flat_high, flat_low).reshape(space.shape)
                corners.append((f"corner {np.array2string(value, precision=3)}",
                                value.astype(space.dtype)))
    elif isinstance(space, spaces.Discrete):
        corners = [(f"action {space.start}", np.int64(space.start)),
                   (f"action {space.start + space.n - 1}", np.int64(space.start + space.n - 1))]
    elif isinstance(space, spaces.MultiDiscrete):
        top = np.asarray(space.nvec) - 1
        corners = [("corner all 0", np.zeros_like(top)), (f"corner {top.tolist()}", top)]
    elif isinstance(space, spaces.MultiBinary):
        shape = space.shape
        corners = [("all 0", np.zeros(shape, np.int8)), ("all 1", np.ones(shape, np.int8))]
    space.seed(seed)
    randoms = [(f"random action {i} (seed {seed})", space.sample()) for i in range(n_random)]
    return corners + randoms


def foreign_pitch(notes: tuple[int, ...],
                  playable: Callable[[int], bool] | None = None) -> int | None:
    """A MIDI pitch the instrument cannot play: not among ``notes`` and, when ``playable`` is
    given (:meth:`Instrument.playable`), one it declares unplayable (an instrument may play a
    note by moving it an octave). Tried above the highest note, then below the lowest, then every
    MIDI pitch; None when the instrument plays them all."""
    for pitch in [max(notes) + 7, min(notes) - 7, *range(128)]:
        if 0 <= pitch <= 127 and pitch not in notes and (playable is None or not playable(pitch)):
            return pitch
    return None


def foreign_targets(notes: tuple[int, ...], pitched: bool,
                    playable: Callable[[int], bool] | None = None) -> list[tuple[str, Target]]:
    """``(what, target)`` pairs a learner of an instrument sounding ``notes`` cannot play: a
    pitch it declares unplayable (if there is one), an empty target, and (for a pitched
    instrument) an unpitched note."""
    out = [("an empty target (no notes)", Target(None, (), "conformance: empty"))]
    pitch = foreign_pitch(notes, playable)
    if pitch is not None:
        out.insert(0, (f"a target of pitch {pitch}, which is not one of the instrument's notes "
                       f"and which it declares unplayable",
                       Target(None, (NoteEvent(0.5, pitch, 90.0, 0.5),),
                              "conformance: foreign pitch")))
    if pitched:
        out.append(("an unpitched target (a note whose pitch is None)",
                    Target(None, (NoteEvent(0.5, None, 90.0, 0.5),), "conformance: unpitched")))
    return out


def differing_score(score: Score, shift_s: float = 0.3) -> Score:
    """``score`` changed as a wrong performance would be: the last note dropped (if there are
    several) and the first note ``shift_s`` seconds later."""
    notes = list(score.notes[:-1] if len(score) > 1 else score.notes)
    notes[0] = dataclasses.replace(notes[0], onset_s=notes[0].onset_s + shift_s)
    return Score(tuple(notes))


def spoilt_model_directories(saved: Path, workdir: Path) -> list[tuple[str, Path]]:
    """``(what, directory)`` pairs a learner's ``load()`` must refuse, made from a directory
    ``saved`` holding a model it saved: an empty directory, every file corrupt (random bytes),
    and every file a valid JSON document of another format."""
    out = []
    empty = workdir / "model_empty"
    empty.mkdir(parents=True, exist_ok=True)
    out.append(("an empty directory", empty))
    rng = np.random.default_rng(0)
    for what, content in (("every file replaced by random bytes", None),
                          ("every file replaced by a JSON document of another format",
                           b'{"format": "someone-else/9", "version": 9, "data": []}\n')):
        spoilt = workdir / f"model_{'corrupt' if content is None else 'foreign'}"
        if spoilt.exists():
            shutil.rmtree(spoilt)
        shutil.copytree(saved, spoilt)
        for path in sorted(p for p in spoilt.rglob("*") if p.is_file()):
            path.write_bytes(content if content is not None else rng.bytes(max(64, min(4096, path.stat().st_size))))
        out.append((what, spoilt))
    return out
