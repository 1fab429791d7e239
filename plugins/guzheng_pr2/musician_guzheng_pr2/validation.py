"""Tactile pluck detection (IV-B) and audio-tactile pluck validation (IV-C) of one take."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musician.types import Take

from musician_guzheng_pr2.percepts import Onset

LEAD_TOLERANCE_S = 0.012
"""An onset may precede its tactile pluck by one CQT hop (frame quantisation)."""
BLOCKED = "blocked arrival"
"""The reason of a pluck whose guarded transit stopped on a string before its start pose."""


@dataclass(frozen=True)
class PluckOutcome:
    """What the robot concluded about one pluck attempt."""

    valid: int
    """+1 or -1 (IV-C)."""
    note: int | None
    """Note of the single tactile-grounded onset, if there is exactly one."""
    loudness_db: float | None
    """Its loudness (dBA above the noise floor)."""
    tactile_time_s: float | None
    """Sensor-clock time of the single tactile pluck, if there is exactly one."""
    tactile_index: float | None
    """Fractional sensor sample index of that pluck."""
    n_onsets: int
    n_tactile: int
    reason: str


def tactile_plucks(pressure: np.ndarray, threshold: float, min_gap: int = 4) -> list[int]:
    """Sample indices where the pressure derivative falls below ``-threshold`` (a release); a
    run of falling samples is one release, and releases closer than ``min_gap`` samples merge."""
    d = np.diff(np.asarray(pressure, float))
    events: list[int] = []
    last = -10**9
    for k in np.flatnonzero(d < -threshold):
        if k - last > min_gap:
            events.append(int(k + 1))
        last = k
    return events


def validate(take: Take, onsets: list[Onset], intended_note: int, threshold: float,
             window_s: float) -> PluckOutcome:
    """Score a pluck: +1 only for one tactile pluck with exactly one grounded onset, of the
    intended note, and no other onset; -1 otherwise (none, several, unmatched, wrong note, or
    a blocked arrival: the pluck was not played)."""
    pressure = take.sensors.get("pressure", np.zeros(0))
    clock = take.sensors.get("clock_s", np.zeros(0))
    blocked = take.sensors.get("blocked", np.zeros(0))
    if len(blocked) and float(np.max(blocked)) > 0.5:
        # the guarded transit met a string above the start pose and the pluck was not played: the
        # string is nearer than the robot's model says, not out of reach
        return PluckOutcome(-1, None, None, None, None, len(onsets), 0, BLOCKED)
    events = tactile_plucks(pressure, threshold)
    if not events:
        return PluckOutcome(-1, None, None, None, None, len(onsets), 0, "no tactile pluck")
    times = [float(clock[k]) - 0.5 / take.sensor_rate_hz for k in events]
    grounded = [o for o in onsets if any(t - LEAD_TOLERANCE_S <= o.time_s <= t + window_s for t in times)]
    if len(events) > 1:
        return PluckOutcome(-1, None, None, None, None, len(onsets), len(events), "several tactile plucks")
    t, k = times[0], events[0] - 0.5
    if not grounded:
        return PluckOutcome(-1, None, None, t, k, len(onsets), 1, "no onset")
    if len(grounded) > 1:
        return PluckOutcome(-1, None, None, t, k, len(onsets), 1, "several onsets")
    onset = grounded[0]
    if len(onsets) > 1:
        return PluckOutcome(-1, onset.midi, onset.loudness_db, t, k, len(onsets), 1, "unmatched onset")
    if onset.midi != intended_note:
        return PluckOutcome(-1, onset.midi, onset.loudness_db, t, k, 1, 1, "wrong note")
    return PluckOutcome(1, onset.midi, onset.loudness_db, t, k, 1, 1, "valid")
