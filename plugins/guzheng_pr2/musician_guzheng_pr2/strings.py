"""String geometry of the Guzheng: the measured strings, their tuning, and bridge displacement.

Coordinates are metres in the robot's base frame (x across the strings, y along them from the
head towards the bridges, z up), as in ``data/strings_example.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from musician.types import midi_to_hz

from musician_guzheng_pr2.config import ALL_KEYS

DATA = Path(__file__).parent / "data"
D2_MIDI = 38
"""MIDI number of D2, the lowest string."""
ARM_BASE_M = (0.2, -0.23, 0.1)
"""Where the arm stands in the robot's base frame (shared with robot.py)."""


def shoulder_sag_m(point_m: np.ndarray, sag_m: float) -> np.ndarray:
    """The arm's unsensed, direction-independent error at ``point_m``: the spring-compensated
    shoulder sags more the further the arm reaches (mostly vertical)."""
    reach = float(np.hypot(point_m[0] - ARM_BASE_M[0], point_m[1] - ARM_BASE_M[1]))
    return sag_m * np.array([-0.3, 0.2, -(0.6 + 0.8 * (reach - 0.4) / 0.3)])


def key_to_midi(key: str) -> int:
    """``"fis4"`` -> 66: the MIDI number of a string key."""
    names = {"c": 0, "d": 2, "e": 4, "f": 5, "g": 7, "a": 9, "b": 11}
    base = names[key[0]] + (1 if "is" in key else 0)
    return 12 * (int(key[-1]) + 1) + base


@dataclass(frozen=True)
class StringGeometry:
    """One string: the measured playable segment from ``head_m`` to ``bridge_m``."""

    key: str
    midi: int
    head_m: np.ndarray
    bridge_m: np.ndarray

    @property
    def length_m(self) -> float:
        """Length of the playable segment."""
        return float(np.linalg.norm(self.bridge_m - self.head_m))

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from head to bridge."""
        d = self.bridge_m - self.head_m
        return d / np.linalg.norm(d)

    @property
    def lateral(self) -> np.ndarray:
        """Horizontal unit vector across the string: the inward pluck direction."""
        n = np.cross([0.0, 0.0, 1.0], self.direction)
        return n / np.linalg.norm(n)

    @property
    def frequency_hz(self) -> float:
        """Tuned fundamental frequency."""
        return midi_to_hz(self.midi)

    def point(self, eta: float) -> np.ndarray:
        """The point at normalised position ``eta`` (0 = head end, 1 = bridge end)."""
        return self.head_m + float(eta) * (self.bridge_m - self.head_m)


@lru_cache(maxsize=1)
def measured_strings() -> tuple[StringGeometry, ...]:
    """The 21 strings as the real PR2 fitted them (data/strings_example.yaml), low to high."""
    import yaml

    entries = yaml.safe_load((DATA / "strings_example.yaml").read_text(encoding="utf-8"))
    by_key = {e["key"]: e for e in entries}
    return tuple(StringGeometry(k, key_to_midi(k), np.asarray(by_key[k]["head"], float),
                                np.asarray(by_key[k]["bridge"], float)) for k in ALL_KEYS)


def displaced_strings(seed: int, displacement_m: float, sag_m: float = 0.0) -> tuple[StringGeometry, ...]:
    """The strings in the world. The measured geometry is where the real PR2 *believed* the strings
    were, in its own (sensed) frame; the world string lies where the arm really goes when its
    sensors say so (plus the shoulder sag, :func:`shoulder_sag_m`). Each movable bridge is then
    shifted at random (seeded): along the string with ``displacement_m`` standard deviation,
    sideways by a third and vertically by a quarter of it."""
    rng = np.random.default_rng([int(seed), 1])
    out = []
    for s in measured_strings():
        shift = rng.standard_normal(3) * displacement_m * np.array([1.0, 1.0 / 3.0, 0.25])
        up = np.cross(s.direction, s.lateral)
        bridge = s.bridge_m + shift[0] * s.direction + shift[1] * s.lateral + shift[2] * up
        head = s.head_m + shoulder_sag_m(s.head_m, sag_m)
        out.append(StringGeometry(s.key, s.midi, head, bridge + shoulder_sag_m(s.bridge_m, sag_m)))
    return tuple(out)
