"""Shared value types: audio, note events, scores, and what a simulated take produced.

Units: seconds (``_s``), metres (``_m``), newtons (``_n``), Hz (``_hz``), dB (``_db``).
Audio is float32 mono. MIDI pitches are integers (60 = C4).

Two kinds of information leave a simulation, and the types keep them apart:

* :class:`Take` is what the robot itself perceives: the microphone's :class:`Audio` and its own
  sensors. Learners work from takes.
* :class:`GroundTruth` is what only the simulation knows (which key really moved, how hard the
  mallet really hit, the largest contact force). It is for evaluators and safety checks; a learner
  that reads it is cheating.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from musician.errors import AudioInputError

DEFAULT_SAMPLE_RATE = 44100
"""The sample rate of every instrument audio model, in Hz."""


@dataclass(frozen=True, eq=False)
class Audio:
    """Mono audio: float32 samples in [-1, 1] (nominally) at ``sample_rate`` Hz."""

    samples: np.ndarray
    sample_rate: int = DEFAULT_SAMPLE_RATE

    def __post_init__(self) -> None:
        samples = np.asarray(self.samples)
        if samples.ndim != 1:
            raise AudioInputError(
                f"Audio must be mono (1-D samples), got shape {samples.shape}",
                hint="mix channels down first (musician.audio_io.read_audio does this)",
            )
        if int(self.sample_rate) <= 0:
            raise AudioInputError(f"sample rate must be positive, got {self.sample_rate}")
        object.__setattr__(self, "samples", np.ascontiguousarray(samples, dtype=np.float32))
        object.__setattr__(self, "sample_rate", int(self.sample_rate))

    @property
    def duration_s(self) -> float:
        """Length in seconds."""
        return len(self.samples) / self.sample_rate

    @classmethod
    def silence(cls, duration_s: float, sample_rate: int = DEFAULT_SAMPLE_RATE) -> "Audio":
        """``duration_s`` seconds of digital silence."""
        return cls(np.zeros(int(round(duration_s * sample_rate)), np.float32), sample_rate)

    def peak(self) -> float:
        """Largest absolute sample value (linear, full scale = 1)."""
        return float(np.max(np.abs(self.samples))) if len(self.samples) else 0.0

    def segment(self, start_s: float, end_s: float) -> "Audio":
        """The samples between two times in seconds (clipped to the audio)."""
        a = max(0, int(round(start_s * self.sample_rate)))
        b = min(len(self.samples), int(round(end_s * self.sample_rate)))
        return Audio(self.samples[a:max(a, b)], self.sample_rate)

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Audio)
            and self.sample_rate == other.sample_rate
            and np.array_equal(self.samples, other.samples)
        )

    def __repr__(self) -> str:
        return f"Audio({self.duration_s:.3f} s at {self.sample_rate} Hz)"


@dataclass(frozen=True)
class NoteEvent:
    """One note: the common language between hearing and playing.

    Attributes
    ----------
    onset_s:
        Start time in seconds from the beginning of the audio or score.
    pitch:
        MIDI note number, or ``None`` when a percept could not name the note.
    velocity:
        MIDI velocity 1-127 (loudness as a keyboard measures it).
    duration_s:
        Length in seconds (0 when unknown).
    intensity:
        A plugin's discrete intensity level (for example 0-3), when it has one.
    loudness_db:
        Loudness in dB (the plugin documents the reference, e.g. dBA above the noise floor).
    """

    onset_s: float
    pitch: int | None
    velocity: float = 64.0
    duration_s: float = 0.0
    intensity: int | None = None
    loudness_db: float | None = None


@dataclass(frozen=True)
class Score:
    """A melody: note events sorted by onset."""

    notes: tuple[NoteEvent, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "notes", tuple(sorted(self.notes, key=lambda n: n.onset_s)))

    def __iter__(self) -> Iterator[NoteEvent]:
        return iter(self.notes)

    def __len__(self) -> int:
        return len(self.notes)

    def __getitem__(self, index: int) -> NoteEvent:
        return self.notes[index]

    @property
    def onsets_s(self) -> np.ndarray:
        """Onset times in seconds."""
        return np.array([n.onset_s for n in self.notes], dtype=float)

    @property
    def pitches(self) -> list[int | None]:
        """MIDI pitches in onset order."""
        return [n.pitch for n in self.notes]

    @property
    def end_s(self) -> float:
        """Time in seconds at which the last note ends."""
        return max((n.onset_s + n.duration_s for n in self.notes), default=0.0)


@dataclass(frozen=True)
class Target:
    """What the robot is asked to reproduce.

    ``audio`` is the recording the robot hears once (``--target``); ``percepts`` are the note events
    the plugin's percept extractor heard in it, or, for a plugin whose target is symbolic, the notes
    it reads from a score. The evaluator alone receives the true score (``--score``).
    """

    audio: Audio | None
    percepts: tuple[NoteEvent, ...] = ()
    source: str = ""


@dataclass(frozen=True)
class Excitation:
    """One thing the simulation did to the instrument that makes sound.

    Produced by :meth:`musician.interfaces.Instrument.listen` while the simulation runs and turned
    into audio by :meth:`musician.interfaces.Instrument.sound`.

    Attributes
    ----------
    time_s:
        Simulation time in seconds at which it happened.
    element:
        Which sounding element (a key, a string, a bar), as the MIDI pitch it is tuned to.
    strength:
        How hard, in the unit the instrument documents (key velocity m/s, string deflection m,
        mallet impact velocity m/s).
    release_s:
        When the element stopped sounding freely (key released, string damped), or ``None``.
    params:
        Further physical quantities in SI units (contact duration s, pluck position, ...).
    """

    time_s: float
    element: int
    strength: float
    release_s: float | None = None
    params: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class SafetyLimits:
    """Limits a performance must never exceed; the conformance kit and evaluators check them."""

    max_contact_force_n: float
    """Largest allowed contact force on the instrument, in newtons."""


@dataclass(frozen=True)
class Contact:
    """One contact between two bodies, as a backend reports it."""

    body_a: str
    body_b: str
    position_m: tuple[float, float, float]
    normal_force_n: float


@dataclass(frozen=True)
class JointState:
    """Positions (rad or m) and velocities (rad/s or m/s) of named joints."""

    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray

    def position(self, name: str) -> float:
        """Position of one joint."""
        return float(self.positions[self.names.index(name)])

    def velocity(self, name: str) -> float:
        """Velocity of one joint."""
        return float(self.velocities[self.names.index(name)])


@dataclass(frozen=True)
class GroundTruth:
    """What only the simulation knows about one take; for evaluators, never for learners.

    Attributes
    ----------
    excitations:
        Every sounding event the instrument saw, in time order.
    max_contact_force_n:
        Largest contact force on the instrument during the take, in newtons.
    duration_s:
        Simulated time of the take, in seconds.
    extra:
        Plugin-specific truth (true string geometry, mallet impact velocities, ...).
    """

    excitations: tuple[Excitation, ...] = ()
    max_contact_force_n: float = 0.0
    duration_s: float = 0.0
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Take:
    """What the robot perceived during one simulated take: its microphone and its own sensors.

    ``sensors`` maps a sensor name to a 1-D array sampled at ``sensor_rate_hz``.
    """

    audio: Audio
    sensors: Mapping[str, np.ndarray] = field(default_factory=dict)
    sensor_rate_hz: float = 0.0
    command: Any = None


@dataclass(frozen=True)
class MetricSpec:
    """Documentation of one metric in ``metrics.json``."""

    unit: str
    """Unit of the value, e.g. ``"fraction"``, ``"ms"``, ``"dB"``, ``"count"``."""
    higher_is_better: bool | None
    """Direction: True if higher is better, False if lower is better, None if neither."""
    description: str
    perfect: float | None = None
    """The value of a target scored against itself (e.g. 1.0 for an accuracy, 0.0 for an
    error), or ``None`` when there is none; the conformance kit checks it."""


def as_score(notes: Iterable[NoteEvent] | Score) -> Score:
    """A :class:`Score` from any iterable of note events."""
    return notes if isinstance(notes, Score) else Score(tuple(notes))


def note_name(pitch: int) -> str:
    """Scientific pitch name of a MIDI number, e.g. 48 -> ``"C3"``, 66 -> ``"F#4"``."""
    names = ("C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B")
    return f"{names[pitch % 12]}{pitch // 12 - 1}"


def midi_to_hz(pitch: float) -> float:
    """Equal-tempered frequency in Hz of a (fractional) MIDI number, A4 = 440 Hz."""
    return 440.0 * 2.0 ** ((pitch - 69.0) / 12.0)


def hz_to_midi(frequency_hz: float) -> float:
    """Fractional MIDI number of a frequency in Hz."""
    return 69.0 + 12.0 * float(np.log2(frequency_hz / 440.0))


def flatten_metrics(metrics: Mapping[str, Any]) -> dict[str, float | int | str | bool | None]:
    """Plain JSON values of a metrics dict (numpy scalars become Python numbers)."""
    flat: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, np.generic):
            value = value.item()
        flat[str(key)] = value
    return flat


__all__: Sequence[str] = (
    "Audio",
    "NoteEvent",
    "Score",
    "Target",
    "Excitation",
    "SafetyLimits",
    "Contact",
    "JointState",
    "GroundTruth",
    "Take",
    "MetricSpec",
    "as_score",
    "note_name",
    "midi_to_hz",
    "hz_to_midi",
    "flatten_metrics",
)
