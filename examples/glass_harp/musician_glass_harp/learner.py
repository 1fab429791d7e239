"""Learning by ear: find where each glass is along the rail, then how hard to strike it.

1. Scan: strike at ``scan_positions`` rail positions spread over the whole rail at a middle
   strength; hear the pitch of each strike. A glass's place is the middle of the run of positions
   at which its note, and only its note, was heard.
2. Babble: at each glass's place, ``babble_strikes`` strengths in a seeded random order; hear the
   loudness of each and the delay from command to heard onset.
3. Fit: per glass, a monotone piecewise-linear map loudness (dBA) -> strength, and the delay.

The plan strikes each target note's glass at the strength of its loudness (a score note's MIDI
velocity is mapped onto the learned loudness range), started early by the learned delay.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from musician import AudioInputError, Learner, PluginError, SimulationError, Target
from musician.persist import load_model, save_model
from musician.targets import require_playable

FORMAT = "musician-glass-harp/glass-maps"
"""Format tag of the saved model file (version 1)."""
MODEL_FILE = "glass_maps.json"
STRIKE_AT_S = 0.05
"""When a scanning or babbling strike starts in its take, s."""
SCAN_STRENGTH = 0.5


class GlassMaps(Learner):
    """Per glass: its rail slot, and strength, loudness (dBA) and delay (s) of its babbling."""

    def __init__(self, config, instrument, actuator, extractor) -> None:
        self.config, self.hearing = config, extractor
        self.glasses: dict[int, dict[str, Any]] = {}

    def _strike(self, world, slot: float, strength: float):
        take = world.perform([(STRIKE_AT_S, [slot, strength])], duration_s=0.7, reset=True)
        try:
            heard = self.hearing.extract(take.audio)
        except AudioInputError:
            return None  # a miss: nothing heard
        return heard[0] if heard else None

    def explore(self, world, target: Target, context) -> dict[str, Any]:
        c = self.config
        slots = np.linspace(0.0, 1.0, c.scan_positions)
        scan = []
        with context.progress.task("scanning the rail", total=len(slots)) as advance:
            for slot in slots:
                note = self._strike(world, float(slot), SCAN_STRENGTH)
                scan.append({"slot": float(slot), "pitch": None if note is None else note.pitch})
                advance(1)
        places = self._places(scan)
        babble = []
        with context.progress.task("babbling", total=len(places) * c.babble_strikes) as advance:
            for pitch, slot in places.items():
                for s in context.rng.permutation(np.linspace(0.0, 1.0, c.babble_strikes)):
                    note = self._strike(world, slot, float(s))
                    if note is not None and note.pitch == pitch:
                        babble.append({"pitch": pitch, "slot": slot, "strength": float(s),
                                       "loudness_db": note.loudness_db,
                                       "latency_s": note.onset_s - STRIKE_AT_S})
                    advance(1)
        return {"scan": scan, "babble": babble}

    def _places(self, scan: list[dict[str, Any]]) -> dict[int, float]:
        """The middle slot of the longest run of scan positions that heard each glass's note."""
        places = {}
        for pitch in self.config.glass_notes:
            runs, run = [], []
            for row in scan:
                if row["pitch"] == pitch:
                    run.append(row["slot"])
                elif run:
                    runs.append(run)
                    run = []
            if run:
                runs.append(run)
            if runs:
                best = max(runs, key=len)
                places[pitch] = float(np.median(best))
        return places

    def fit(self, experience: dict[str, Any], context) -> None:
        self.glasses = {}
        for pitch in self.config.glass_notes:
            rows = sorted((r for r in experience["babble"] if r["pitch"] == pitch),
                          key=lambda r: r["strength"])
            if len(rows) < 2:
                continue
            loud = np.maximum.accumulate([r["loudness_db"] for r in rows])
            self.glasses[pitch] = {
                "slot": rows[0]["slot"], "strength": [r["strength"] for r in rows],
                "loudness_db": (loud + 1e-3 * np.arange(len(loud))).tolist(),
                "latency_s": [r["latency_s"] for r in rows]}
        if not self.glasses:
            raise SimulationError("no glass was heard while scanning the rail",
                                  hint="raise scan_positions or the hammer's torque")

    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """One ``(start_s, [slot, strength])`` per target note.

        Raises :class:`musician.errors.TargetError` for a target no glass plays (no notes,
        another pitch, or none): :func:`musician.targets.require_playable`.
        """
        if not self.glasses:
            raise PluginError("the glass harp learner has not been fitted or loaded")
        plan = []
        for note in require_playable(target, self.glasses, "the glasses it found"):
            glass = self.glasses[note.pitch]
            loudness_db = np.asarray(glass["loudness_db"])
            loudness = note.loudness_db
            if loudness is None:
                loudness = loudness_db[0] + np.ptp(loudness_db) * float(np.clip(note.velocity / 127, 0, 1))
            s = float(np.interp(loudness, loudness_db, glass["strength"]))
            latency = float(np.interp(s, glass["strength"], glass["latency_s"]))
            plan.append((max(0.0, note.onset_s - latency), [glass["slot"], s]))
        return plan

    def save(self, directory: Path) -> None:
        save_model(Path(directory) / MODEL_FILE, FORMAT,
                   {"glasses": {str(p): g for p, g in self.glasses.items()}})

    def load(self, directory: Path) -> None:
        """Read :meth:`save`'s file; PluginError for a missing, foreign or corrupt one."""
        path = Path(directory) / MODEL_FILE
        data = load_model(path, FORMAT, required=("glasses",))
        try:
            glasses = {int(p): {"slot": float(g["slot"]),
                                **{k: [float(x) for x in g[k]]
                                   for k in ("strength", "loudness_db", "latency_s")}}
                       for p, g in data["glasses"].items()}
            ok = all(len({len(g[k]) for k in ("strength", "loudness_db", "latency_s")}) == 1
                     and len(g["strength"]) >= 2 for g in glasses.values())
        except (AttributeError, KeyError, TypeError, ValueError):
            ok = False
        if not ok or not glasses:
            raise PluginError(f"{str(path)!r} is not a consistent glass harp model",
                              hint="load a model directory written by this plugin")
        self.glasses = glasses

    def report(self) -> dict[str, Any]:
        return {"glasses_found": len(self.glasses),
                "slots": {str(p): g["slot"] for p, g in self.glasses.items()}}
