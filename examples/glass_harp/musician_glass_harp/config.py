"""The plugin's configuration: every field has a default, settable with ``--set key=value``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from musician import ConfigError
from musician.domains import Range


@dataclass
class GlassHarpConfig:
    """Parameters of the glasses, the hammer, the learner and the evaluator."""

    timestep_s: Annotated[float, Range(gt=0, le=0.002)] = 0.001
    """Physics step, s (the runner reads this field; impacts last a few milliseconds)."""
    glass_notes: Annotated[list[int], Range(ge=48, le=86, min_items=1, max_items=8)] = field(default_factory=lambda: [72, 76, 79])
    """MIDI notes of the glasses, left to right (C5, E5, G5); the ears name notes between 131 Hz
    (C3, 48) and 1.2 kHz (D6, 86)."""
    glass_spacing_m: Annotated[float, Range(ge=0.055, le=0.5)] = 0.06
    """Distance between neighbouring glasses along the rail, m (a glass is 5 cm wide)."""
    glass_mass_kg: Annotated[float, Range(gt=0, le=2.0)] = 0.1
    glass_stiffness_n_m: Annotated[float, Range(gt=0, le=1e5)] = 4000.0
    """Spring of each glass's soft mount, N/m."""
    glass_damping_n_s_m: Annotated[float, Range(ge=0, le=100.0)] = 5.0
    glass_decay_s: Annotated[float, Range(gt=0, le=10.0)] = 0.6
    """1/e decay time of a glass's fundamental, s."""
    full_scale_velocity_m_s: Annotated[float, Range(gt=0, le=10.0)] = 1.0
    """Glass velocity that sounds at full scale, m/s."""
    max_contact_force_n: Annotated[float, Range(gt=0, le=1000.0)] = 80.0
    """Safety limit on each glass, N (PyBullet's contact force at a full strike is about 45 N)."""
    hammer_kp_n_m_rad: Annotated[float, Range(gt=0, le=100.0)] = 1.0
    hammer_kd_n_m_s_rad: Annotated[float, Range(ge=0, le=10.0)] = 0.02
    hammer_max_torque_n_m: Annotated[float, Range(gt=0, le=10.0)] = 0.6
    rail_force_n: Annotated[float, Range(gt=0, le=1000.0)] = 60.0
    """Maximum force of the rail's position motor, N."""
    scan_positions: Annotated[int, Range(ge=2, le=200)] = 19
    """Rail positions the learner tries, spread over the whole rail, to find the glasses."""
    babble_strikes: Annotated[int, Range(ge=2, le=64)] = 6
    """Strike strengths the learner tries on each glass it found."""
    loudness_window_s: Annotated[float, Range(gt=0, le=1.0)] = 0.05
    """Loudness of a note = A-weighted level of this much audio after its onset, s."""
    match_tolerance_s: Annotated[float, Range(gt=0, le=0.5)] = 0.05
    """Evaluator: a performed note matches a score note this close in time, s."""

    def __post_init__(self) -> None:
        """The constraints that tie fields together (each field's own range is in its hint)."""
        if len(set(self.glass_notes)) != len(self.glass_notes):
            raise ConfigError(f"glass_notes must be distinct MIDI notes, got {self.glass_notes}")
        if self.scan_positions < 2 * len(self.glass_notes):
            raise ConfigError("scan_positions must be at least twice the number of glasses, got "
                              f"{self.scan_positions} for {len(self.glass_notes)} glasses")
