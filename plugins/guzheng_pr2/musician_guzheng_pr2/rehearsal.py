"""Rehearsing a melody's plucks before the take (issue 13: a heard melody at its heard dynamics).

The melody's levels are planned on the loudness GP D (performance.py), but the played loudness
ranks poorly against the planned one: on session 12's development takes the played deflection
less the predicted level had a standard deviation of about 3.5 dB (robust 2.7), of which only
1.4-1.7 dB differed between two noise draws of the same plan (the arm's jitter); the rest was
D's own error at the chosen pluck, the same on every draw, against planned levels spread over
about 15 dB. That error can be measured by playing the pluck: before the take the robot plucks
each note alone, hears it with its own ears (percepts.py, the loudness D is fitted on), adds the
outcome to copies of its models, and tries the surest pluck under the updated models again where
the note was heard off its level. The take then plays each note's tried pluck heard nearest its
level. The rehearsal's plucks are the robot's own, chosen and heard as the exploration's are;
no ground truth reaches the learner.

Loudness in dBA above the microphone's noise floor (the plugin's ears); times in s.
"""

from __future__ import annotations

from typing import Sequence

REHEARSAL_TOLERANCE_DB = 1.5
"""A rehearsed pluck heard within this of its level (dB) is kept without trying another: about
the arm's jitter, the part of the played-vs-planned error that differs between two plays of the
same pluck (1.4-1.7 dB robust sd on session 12's development takes), which no choice removes."""

REHEARSAL_SEED = 17
"""Mixed into the run seed with the rehearsal pluck's count to seed each rehearsal's world reset
(the exploration's plucks use the run seed and the pluck's index)."""


def heard_off_db(record: dict, level_db: float) -> float | None:
    """How far (dB) a rehearsal pluck's record was heard from ``level_db``; None if it was not
    valid (not heard as its string's note alone) or has no loudness."""
    if record.get("valid", 0) <= 0 or record.get("loudness") is None:
        return None
    return abs(float(record["loudness"]) - float(level_db))


def settled(record: dict, level_db: float, tolerance_db: float = REHEARSAL_TOLERANCE_DB) -> bool:
    """Whether a rehearsed pluck was heard within ``tolerance_db`` of its level."""
    off = heard_off_db(record, level_db)
    return off is not None and off <= tolerance_db


REPEAT_SEED = 29
"""Mixed into the run seed with the note's index and attempt to seed a soft note's repeated
rehearsal play (``melody_soft_repeat_place``)."""


def worse_play(first: dict, second: dict, level_db: float) -> dict:
    """Of two plays of one rehearsal pluck, the one heard further from ``level_db`` (dB): an
    invalid play (not heard as its string's note alone, :func:`heard_off_db` None) is the worse;
    the first on a tie. A pluck is as sure as its worse play."""
    a, b = heard_off_db(first, level_db), heard_off_db(second, level_db)
    if a is None:
        return first
    if b is None or b > a:
        return second
    return first


def nearest_heard(records: Sequence[dict], level_db: float) -> int | None:
    """Index of the valid rehearsal record heard nearest ``level_db`` (the first on a tie);
    None if none was valid."""
    best: tuple[float, int] | None = None
    for i, r in enumerate(records):
        off = heard_off_db(r, level_db)
        if off is not None and (best is None or off < best[0]):
            best = (off, i)
    return None if best is None else best[1]


# -- the dress rehearsal: the whole melody played once and heard in context --------------------

DRESS_SEED = 23
"""Mixed into the run seed with the round's number to seed each dress rehearsal's world reset."""

DRESS_SEARCH_S = 0.3
"""A note is looked for at its pitch within this of its planned onset (s) in the dress
rehearsal: an onset further off is another note (the melody's notes are 0.3 s or more apart)."""

DRESS_RAISE_DB = 3.0
"""How much louder (dB) a note not heard at its pitch in the dress rehearsal is played next: two
rehearsal tolerances, above the arm's jitter (1.4-1.7 dB between two plays of one pluck)."""


def heard_offsets(notes: Sequence[tuple[int, float]], onsets: Sequence[tuple[float, int]],
                  search_s: float = DRESS_SEARCH_S) -> list[float | None]:
    """Per planned note ``(midi, onset s)``, the time (s) its nearest heard onset of the same
    pitch (``(time s, midi)``, each used once, the notes taken in order) lies after its onset,
    within ``search_s``; None where none was heard there."""
    used: set[int] = set()
    out: list[float | None] = []
    for midi, onset in notes:
        best: tuple[float, int] | None = None
        for j, (t, m) in enumerate(onsets):
            if j in used or int(m) != int(midi):
                continue
            off = float(t) - float(onset)
            if abs(off) <= search_s and (best is None or abs(off) < abs(best[0])):
                best = (off, j)
        if best is None:
            out.append(None)
        else:
            used.add(best[1])
            out.append(best[0])
    return out


def dress_changes(offsets: Sequence[float | None], shift_min_s: float) -> list[tuple[float, bool]]:
    """What the next play changes per note, from its dress-rehearsal :func:`heard_offsets`:
    ``(seconds to start its pluck earlier, whether to raise it)``. A note not heard at its pitch
    within :data:`DRESS_SEARCH_S` of its onset is raised (:data:`DRESS_RAISE_DB`); one heard
    more than ``shift_min_s`` off its onset starts that much earlier (later for a negative
    offset) and is not raised (it sounded, mistimed)."""
    out: list[tuple[float, bool]] = []
    for off in offsets:
        if off is None:
            out.append((0.0, True))
        elif abs(off) > shift_min_s:
            out.append((float(off), False))
        else:
            out.append((0.0, False))
    return out
