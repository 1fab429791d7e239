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


def nearest_heard(records: Sequence[dict], level_db: float) -> int | None:
    """Index of the valid rehearsal record heard nearest ``level_db`` (the first on a tie);
    None if none was valid."""
    best: tuple[float, int] | None = None
    for i, r in enumerate(records):
        off = heard_off_db(r, level_db)
        if off is not None and (best is None or off < best[0]):
            best = (off, i)
    return None if best is None else best[1]
