"""The plugin's configuration: every field has a default, settable with ``--set key=value``."""

from __future__ import annotations

from dataclasses import dataclass, field

from musician import ConfigError


@dataclass
class GlassHarpConfig:
    """Parameters of the glasses, the hammer, the learner and the evaluator."""

    timestep_s: float = 0.001
    """Physics step, s (the runner reads this field)."""
    glass_notes: list[int] = field(default_factory=lambda: [72, 76, 79])
    """MIDI notes of the glasses, left to right (C5, E5, G5)."""
    glass_spacing_m: float = 0.06
    """Distance between neighbouring glasses along the rail, m."""
    glass_mass_kg: float = 0.1
    glass_stiffness_n_m: float = 4000.0
    """Spring of each glass's soft mount, N/m."""
    glass_damping_n_s_m: float = 5.0
    glass_decay_s: float = 0.6
    """1/e decay time of a glass's fundamental, s."""
    full_scale_velocity_m_s: float = 1.0
    """Glass velocity that sounds at full scale, m/s."""
    max_contact_force_n: float = 80.0
    """Safety limit on each glass, N (PyBullet's contact force at a full strike is about 45 N)."""
    hammer_kp_n_m_rad: float = 1.0
    hammer_kd_n_m_s_rad: float = 0.02
    hammer_max_torque_n_m: float = 0.6
    rail_force_n: float = 60.0
    """Maximum force of the rail's position motor, N."""
    scan_positions: int = 19
    """Rail positions the learner tries, spread over the whole rail, to find the glasses."""
    babble_strikes: int = 6
    """Strike strengths the learner tries on each glass it found."""
    loudness_window_s: float = 0.05
    """Loudness of a note = A-weighted level of this much audio after its onset, s."""
    match_tolerance_s: float = 0.05
    """Evaluator: a performed note matches a score note this close in time, s."""

    def __post_init__(self) -> None:
        if len(self.glass_notes) < 1 or len(set(self.glass_notes)) != len(self.glass_notes):
            raise ConfigError(f"glass_notes must be distinct MIDI notes, got {self.glass_notes}")
        if not all(48 <= n <= 86 for n in self.glass_notes):
            raise ConfigError(f"glass_notes must lie in 48-86 (C3-D6), got {self.glass_notes}",
                              hint="the ears name notes between 131 Hz and 1.2 kHz")
        if self.babble_strikes < 2 or self.scan_positions < 2 * len(self.glass_notes):
            raise ConfigError("babble_strikes must be at least 2 and scan_positions at least "
                              f"twice the number of glasses, got {self.babble_strikes} and "
                              f"{self.scan_positions}")
        if not 0 < self.timestep_s <= 0.002:
            raise ConfigError(f"timestep_s must be in (0, 0.002] s, got {self.timestep_s}",
                              hint="impacts last a few milliseconds")
        if self.glass_spacing_m < 0.055:
            raise ConfigError(f"glass_spacing_m must be at least 0.055 m (a glass is 5 cm wide), "
                              f"got {self.glass_spacing_m}")
