"""How hard each finger must pull to sound a given loudness: an inverse model learnt from babbling.

The paper's generator G plays profile k for heard intensity class k at one fixed level. On the
realistic hardware (``hardware.py``) no two fingers are alike, so profile k of a weak or slow
finger sounds softer than profile k of a strong one, and may land in another loudness class.
The hand heard that itself while babbling: every babbled press (finger, profile, level in
``level_min``..``level_max``) left a percept whose peak level (dB, the ringing background
removed, re the babbling's reference level) the robot measured. :func:`fit_level_map` fits, from
those outcomes alone (never the simulation's key speeds),

    heard level (dB) = intercept[finger][profile] + slope * ln(level)

(one slope shared by all pairs, each finger-profile pair its own intercept: 15 presses per pair
fix an offset well, a slope poorly), and the loudness the hand means by each heard class: the
median heard level of the babbled presses of that profile, all fingers together.
:meth:`LevelMap.command` then turns a wanted heard level into the (profile, level) of that finger
whose predicted level is nearest, within the babbled levels (the four profiles' plateaus
``K_i level`` tile 0.32-1.0 without gaps at the default ``profiles_k``, so no extrapolation is
needed). It also keeps each finger-profile pair's own median latency. A babbled press that was
never heard (too soft to strike its key on this hand) sets, for its pair, the lowest level
:meth:`LevelMap.command` will use (``MISS_MARGIN`` above it); a pair that missed even at the top
of the babbled range is not used.

``play_dynamics`` (config) chooses what G asks for: ``"fixed"`` (the paper: profile k at
``play_level``), ``"class"`` (the heard class's loudness, on this finger), ``"heard"`` (the note's
own heard level, on this finger) or ``"velocity"`` (default: the same map fitted on the key
velocities the hand's key sensors measured while babbling, key_sensor.py, asked for the middle
velocity of the heard class's bin).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

MIN_PRESSES = 2
"""A finger-profile pair heard fewer times than this keeps the pooled intercept of its profile."""
MISS_MARGIN = 0.03
"""A finger-profile pair is used only this far (activation level) above its highest babbled
press that was not heard."""


@dataclass
class LevelMap:
    """Per finger and profile, the heard level (dB re the babbling reference) of a press at
    activation level ``l``: ``intercept[f][p] + slope * ln(l)``."""

    intercept: list[list[float]]
    slope: float
    class_db: list[float]
    """Heard level (dB re the babbling reference) the hand means by each intensity class."""
    level_min: float
    level_max: float
    latency_s: list[list[float]]
    """Median delay (s) from command start to the heard onset, per finger and profile."""
    lowest_level: list[list[float]] | None = None
    """Lowest activation level used per finger and profile (above its unheard presses; above
    ``level_max``: the pair is not used). ``None``: ``level_min`` everywhere."""

    def lowest(self, finger: int, profile: int) -> float:
        """Lowest level of ``finger``'s ``profile`` that was always heard while babbling."""
        return self.level_min if self.lowest_level is None else self.lowest_level[finger][profile]

    def predicted_db(self, finger: int, profile: int, level: float) -> float:
        """Heard level (dB) of ``finger`` running ``profile`` at ``level``."""
        return self.intercept[finger][profile] + self.slope * float(np.log(level))

    def command(self, finger: int, wanted_db: float) -> tuple[int, float]:
        """The (profile, level) of ``finger`` whose predicted heard level is nearest
        ``wanted_db``; among equally near ones the level nearest the middle of the babbled
        range (the best-known part of the fit)."""
        middle = 0.5 * (self.level_min + self.level_max)
        best: tuple[float, float, int, float] | None = None
        for profile in range(len(self.intercept[finger])):
            low = self.lowest(finger, profile)
            if low > self.level_max:
                continue
            level = low
            if self.slope > 0:
                level = float(np.exp((wanted_db - self.intercept[finger][profile]) / self.slope))
            level = float(np.clip(level, low, self.level_max))
            error = round(abs(self.predicted_db(finger, profile, level) - wanted_db), 6)
            key = (error, abs(level - middle), profile, level)
            if best is None or key < best:
                best = key
        if best is None:  # every pair of this finger missed: its loudest press
            return len(self.intercept[finger]) - 1, self.level_max
        return best[2], best[3]

    def to_json(self) -> dict[str, Any]:
        """The map as plain JSON values."""
        return {"intercept": self.intercept, "slope": self.slope, "class_db": self.class_db,
                "level_min": self.level_min, "level_max": self.level_max,
                "latency_s": self.latency_s, "lowest_level": self.lowest_level}


def fit_level_map(heard_db: np.ndarray, finger: np.ndarray, profile: np.ndarray,
                  level: np.ndarray, latency_s: np.ndarray, n_fingers: int, n_profiles: int,
                  level_min: float, level_max: float,
                  missed: np.ndarray | None = None) -> LevelMap:
    """Least-squares fit of :class:`LevelMap` on babbled presses: their heard peak levels
    ``heard_db`` (dB re the babbling reference), commanded ``finger``, ``profile`` and
    ``level``, and heard onset delays ``latency_s`` (s); ``missed``: (finger, profile, level)
    rows of the babbled presses that were never heard."""
    y = np.asarray(heard_db, float)
    x = np.log(np.asarray(level, float))
    groups = np.asarray(finger, int) * n_profiles + np.asarray(profile, int)
    # the shared slope: within-pair regression (each pair's means removed)
    xc, yc = x.copy(), y.copy()
    for g in np.unique(groups):
        sel = groups == g
        xc[sel] -= x[sel].mean()
        yc[sel] -= y[sel].mean()
    slope = float(xc @ yc / (xc @ xc)) if float(xc @ xc) > 0 else 0.0
    slope = max(slope, 0.0)  # a harder pull is never heard softer
    intercept, latency = [], []
    for f in range(n_fingers):
        row, lat = [], []
        for p in range(n_profiles):
            sel = (groups == f * n_profiles + p)
            if sel.sum() < MIN_PRESSES:
                sel = np.asarray(profile) == p
            row.append(float(np.mean(y[sel] - slope * x[sel])) if sel.any() else float(y.mean()))
            lat.append(float(np.median(np.asarray(latency_s)[sel])) if sel.any()
                       else float(np.median(latency_s)))
        intercept.append(row)
        latency.append(lat)
    class_db = [float(np.median(y[np.asarray(profile) == p])) if np.any(np.asarray(profile) == p)
                else float(np.median(y)) for p in range(n_profiles)]
    lowest = [[float(level_min)] * n_profiles for _ in range(n_fingers)]
    for f, p, lv in (np.zeros((0, 3)) if missed is None else np.asarray(missed, float)):
        lowest[int(f)][int(p)] = max(lowest[int(f)][int(p)], float(lv) + MISS_MARGIN)
    return LevelMap(intercept, slope, class_db, float(level_min), float(level_max), latency,
                    lowest)
