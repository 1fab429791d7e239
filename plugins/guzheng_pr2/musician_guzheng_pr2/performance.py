"""Playing a melody (V-C): which pluck plays each note, and at what loudness.

The paper plays a note of loudness ``psi`` with ``argmin (D - psi)^2`` over candidates valid with
probability above ``alpha_play``, ``D`` the loudness GP's mean. Two changes for melodies heard from
a recording (issue 13), both measured on the guzheng's performances heard by the core:

* **The surest pluck.** A candidate is chosen by the *expected* squared error under the GP's
  posterior, ``(mean - psi)^2 + std^2``: of two plucks predicted at the level, the one the GP knows
  (explored nearby) wins over one it extrapolates to. The mean alone picked, on verify runs of the
  default melody, plucks whose predicted 47 dB came out at a deflection of 0.25 mm, near the
  noise floor, which the core's transcriber then missed.
* **One loudness scale for the whole melody.** Each note's place in the melody's dynamic range
  (dynamics.py) maps onto the loudness range the melody's strings *share* (the overlap of their
  explored 5th-95th percentiles, as in V-C), when the overlap spans at least
  :data:`MIN_SHARED_RANGE_DB`; otherwise onto each string's own range, as before. With per-string
  ranges the same place is a different level on each string, and the played loudness no longer
  ranks like the heard one across strings.

Loudness in dBA above the microphone's noise floor (the plugin's ears, percepts.py).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

PLAY_PERCENTILES = (5.0, 95.0)
"""The explored loudness range of a string: these percentiles of the loudness GP's mean over the
safe candidates predicted valid (V-C: 5th-95th)."""
MIN_SHARED_RANGE_DB = 6.0
"""The melody's strings share a loudness scale when their ranges overlap by at least this
(assumption: below it the overlap would flatten the melody's dynamics)."""

Feasible = Sequence[tuple[int, np.ndarray, np.ndarray, np.ndarray]]
"""Per pluck direction: ``(direction, actions, predicted loudness mean dB, its std dB)``."""


def explored_range(feasible: Feasible) -> tuple[float, float] | None:
    """The :data:`PLAY_PERCENTILES` of the predicted loudness over a string's candidates (dB);
    None when no candidate is feasible."""
    values = np.concatenate([np.asarray(m, float) for _, _, m, _ in feasible]) if feasible else np.zeros(0)
    if len(values) == 0:
        return None
    low, high = np.percentile(values, PLAY_PERCENTILES)
    return float(low), float(high)


def shared_range(ranges: Sequence[tuple[float, float]]) -> tuple[float, float] | None:
    """The overlap of the strings' loudness ranges (dB), or None if it spans less than
    :data:`MIN_SHARED_RANGE_DB`."""
    if not ranges:
        return None
    low = max(r[0] for r in ranges)
    high = min(r[1] for r in ranges)
    return (low, high) if high - low >= MIN_SHARED_RANGE_DB else None


def surest_pluck(feasible: Feasible, level_db: float) -> tuple[int, np.ndarray] | None:
    """The direction and action whose loudness is expected nearest ``level_db``: the least
    ``(mean - level)^2 + std^2`` over the feasible candidates; None if there is none."""
    best = None
    for direction, actions, mean, std in feasible:
        if len(mean) == 0:
            continue
        cost = (np.asarray(mean, float) - level_db) ** 2 + np.asarray(std, float) ** 2
        k = int(np.argmin(cost))
        if best is None or cost[k] < best[0]:
            best = (float(cost[k]), int(direction), np.asarray(actions[k], float))
    return None if best is None else (best[1], best[2])
