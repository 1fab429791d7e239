"""What a learner checks before planning: that a target holds notes its instrument can sound.

:func:`require_playable` raises :class:`~musician.errors.TargetError` (a user error: one line,
exit code 2) for an empty target, an unpitched note or a pitch outside the instrument's notes, so
that ``plan()`` never fails with a KeyError deep inside a plugin.
"""

from __future__ import annotations

from typing import Iterable

from musician.errors import TargetError
from musician.types import NoteEvent, Target, note_name


def require_playable(target: Target, notes: Iterable[int], what: str = "the instrument") -> tuple[NoteEvent, ...]:
    """The target's notes, if every one has a pitch among ``notes`` (MIDI); TargetError naming
    the first that has not, or saying that the target is empty."""
    playable = sorted({int(n) for n in notes})
    names = " ".join(note_name(n) for n in playable)
    if not target.percepts:
        raise TargetError(f"the target {target.source or ''} holds no notes".replace("  ", " "),
                          hint="give a target recording or score with notes in it")
    for note in target.percepts:
        if note.pitch is None:
            raise TargetError(f"the target has a note of unknown pitch at {note.onset_s:.2f} s; "
                              f"{what} plays only {names}",
                              hint="give a target whose notes have pitches")
        if int(note.pitch) not in playable:
            raise TargetError(f"the target has MIDI {note.pitch} ({note_name(int(note.pitch))}) "
                              f"at {note.onset_s:.2f} s, which {what} cannot sound; it plays "
                              f"{names}", hint="give a melody on the instrument's notes")
    return tuple(target.percepts)
