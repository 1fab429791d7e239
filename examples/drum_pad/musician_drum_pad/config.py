"""The plugin's configuration: every field has a default, settable with ``--set key=value``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from musician import ConfigError
from musician.domains import Range


@dataclass
class DrumPadConfig:
    """Parameters of the pad, the finger, the learner and the evaluator."""

    timestep_s: Annotated[float, Range(gt=0, le=0.002)] = 0.001
    """Physics step (the runner reads this field)."""
    pad_note: Annotated[int, Range(ge=0, le=127)] = 50
    """MIDI note of the membrane's fundamental (50 = D3, 146.8 Hz)."""
    pad_mass_kg: Annotated[float, Range(gt=0, le=10)] = 0.05
    pad_stiffness_n_m: Annotated[float, Range(gt=0, le=1e6)] = 3000.0
    """Spring that holds the pad up."""
    pad_damping_n_s_m: Annotated[float, Range(ge=0, le=1e4)] = 4.0
    max_contact_force_n: Annotated[float, Range(gt=0, le=1e5)] = 40.0
    """Safety limit on the pad."""
    finger_kp_n_m_rad: Annotated[float, Range(gt=0, le=1000)] = 1.0
    """Position gain of the finger's servo."""
    finger_kv_n_m_s_rad: Annotated[float, Range(ge=0, le=100)] = 0.02
    babble_strikes: Annotated[int, Range(ge=2, le=1000)] = 8
    """How many strike strengths the learner tries."""
    loudness_window_s: Annotated[float, Range(gt=0, le=1)] = 0.05
    """Loudness of a hit = RMS level of this much audio after its onset."""
    match_tolerance_s: Annotated[float, Range(gt=0, le=1)] = 0.05
    """Evaluator: a performed hit matches a target hit this close in time."""

    def __post_init__(self) -> None:
        if self.babble_strikes < 2:
            raise ConfigError(f"babble_strikes must be at least 2, got {self.babble_strikes}",
                              hint="a line needs two points")
        if not 0 < self.timestep_s <= 0.002:
            raise ConfigError(f"timestep_s must be in (0, 0.002] s, got {self.timestep_s}",
                              hint="impacts last a few milliseconds")
