"""The drum pad: a membrane on a spring, its impact detection and its audio model."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from musician import Audio, Excitation, Instrument, ModelPart, NoteEvent, SafetyLimits
from musician.impacts import ImpactDetector
from musician.modal import ModalModel, modal_sound
from musician.types import midi_to_hz

PAD_BODY = "drum_pad"
PAD_JOINT = "pad_slide"

MODE_RATIOS = (1.0, 1.594, 2.136, 2.296, 2.653, 2.918)
"""Frequencies of the first circular-membrane modes (01, 11, 21, 02, 31, 12) over the
fundamental: ratios of the zeros of the Bessel functions."""
MODE_WEIGHTS = np.array([1.0, 0.7, 0.45, 0.3, 0.25, 0.15]) / 2.85
"""Relative amplitudes of the modes for a strike off centre (they sum to 1)."""
FUNDAMENTAL_DECAY_S = 0.12
"""1/e decay time of the fundamental (a damped practice pad); mode k decays in 0.12 s / ratio_k."""
FULL_SCALE_VELOCITY_M_S = 0.5
"""Pad velocity that gives a full-scale sound."""
REFRACTORY_S = 0.03
"""Contacts closer than this to the last impact are the same impact (bounces)."""


class DrumPad(Instrument):
    """One pad: a 12 cm disc on a vertical spring, tuned to ``config.pad_note``.

    ``Excitation.strength`` is the peak downward velocity of the pad during an impact (m/s):
    the momentum the striker gave the membrane, which grows with its impact velocity.
    """

    def __init__(self, config) -> None:
        self.config = config
        self.impacts = ImpactDetector((PAD_BODY,), refractory_s=REFRACTORY_S)
        self.modes = ModalModel.scaled_decays(
            midi_to_hz(config.pad_note), MODE_RATIOS, MODE_WEIGHTS, FUNDAMENTAL_DECAY_S,
            full_scale_strength=FULL_SCALE_VELOCITY_M_S, click_level=0.1, click_s=0.002)

    @property
    def notes(self) -> tuple[int, ...]:
        return (self.config.pad_note,)

    @property
    def safety(self) -> SafetyLimits:
        return SafetyLimits(max_contact_force_n=self.config.max_contact_force_n)

    def model(self) -> ModelPart:
        c = self.config
        body = f"""
    <body name="{PAD_BODY}" pos="0.1 0 0.12">
      <joint name="{PAD_JOINT}" type="slide" axis="0 0 1" stiffness="{c.pad_stiffness_n_m}"
             damping="{c.pad_damping_n_s_m}"/>
      <geom name="pad_head" type="cylinder" size="0.06 0.01" pos="0 0 -0.005"
            mass="{c.pad_mass_kg}" solref="0.004 1" rgba="0.9 0.9 0.8 1"/>
    </body>"""
        return ModelPart("drum_pad", mjcf={"worldbody": body})

    def reset(self, backend, rng: np.random.Generator) -> None:
        self.impacts.reset()

    def listen(self, backend) -> Sequence[Excitation]:
        """An impact starts when something touches the pad and ends when it lets go (or after
        the refractory time); its strength is the pad's peak downward velocity in between
        (:class:`musician.impacts.ImpactDetector`)."""
        velocity = -float(backend.joint_state((PAD_JOINT,)).velocities[0])
        return self._excitation(self.impacts.update(backend, strength=velocity))

    def finish(self, backend) -> Sequence[Excitation]:
        """A strike still touching the pad when the take ends."""
        return self._excitation(self.impacts.finish(backend))

    def _excitation(self, impact) -> tuple[Excitation, ...]:
        if impact is None:
            return ()
        return (Excitation(impact.onset_s, self.config.pad_note, max(impact.peak_strength, 0.0)),)

    def sound(self, excitations: Sequence[Excitation], duration_s: float,
              rng: np.random.Generator) -> Audio:
        """Each impact rings the membrane's modes (amplitude proportional to the pad velocity)
        plus a 2 ms noise click of the finger's contact (:mod:`musician.modal`)."""
        return modal_sound(excitations, duration_s, rng, self.modes, self.sample_rate)

    def nominal_excitation(self, note: NoteEvent) -> Excitation:
        """MIDI velocity 127 is a pad velocity of 0.4 m/s (the finger's hardest strike gives
        about 0.35 m/s)."""
        return Excitation(note.onset_s, self.config.pad_note, 0.4 * note.velocity / 127.0)
