"""The instrument: three tuned glasses on soft mounts in a row, their impacts and their sound.

PyBullet names (see musician's ``docs/engines.md``): one URDF robot ``glass_row`` whose base link
is the stand and whose links ``glass_<note>`` (e.g. ``glass_72``) are the glasses, each on a
prismatic joint ``glass_<note>_mount`` whose spring is a :attr:`ModelPart.joint_springs` entry.
``contacts()`` reports the link names, so they are the safety bodies and what the impact
detectors watch.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from musician import Audio, Excitation, Instrument, JointSpring, ModelPart, NoteEvent, SafetyLimits
from musician.impacts import ImpactDetector
from musician.modal import ModalModel, modal_sound
from musician.types import midi_to_hz

GLASS_RADIUS_M = 0.025
GLASS_HEIGHT_M = 0.02
"""The struck part: a 5 cm wide, 2 cm tall rim whose top is 12 cm above the ground."""
TOP_Z_M = 0.12
ROW_X_M = 0.1
"""The glasses stand on the line x = 0.1 m, centred on y = 0."""
PARTIAL_RATIOS = (1.0, 2.66, 5.02, 8.1)
"""Partials of a wine glass's bending modes (2,0), (3,0), (4,0), (5,0) over the fundamental."""
PARTIAL_WEIGHTS = (1.0, 0.3, 0.12, 0.05)
HARDEST_STRIKE_M_S = 0.48
"""Glass velocity of the hammer's hardest strike in PyBullet, m/s (measured: 0.45-0.48)."""
REFRACTORY_S = 0.03
"""Contacts closer than this to the last impact on a glass are the same impact, s."""
FIXED_BASE = ('<inertial><mass value="0"/>'
              '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>')


def glass_link(note: int) -> str:
    """The URDF link (PyBullet body name) of the glass tuned to ``note``."""
    return f"glass_{note}"


def glass_joint(note: int) -> str:
    """The prismatic joint of that glass's mount."""
    return f"glass_{note}_mount"


def glass_y_m(config, index: int) -> float:
    """Where glass ``index`` (left to right) stands along the rail, m."""
    return (index - (len(config.glass_notes) - 1) / 2) * config.glass_spacing_m


class GlassRow(Instrument):
    """The glasses. ``Excitation.strength`` is the struck glass's peak downward velocity (m/s);
    ``Excitation.element`` its note."""

    def __init__(self, config) -> None:
        self.config = config
        self.detectors = {n: ImpactDetector((glass_link(n),), refractory_s=REFRACTORY_S)
                          for n in config.glass_notes}
        self.models = {n: ModalModel.scaled_decays(
            midi_to_hz(n), PARTIAL_RATIOS, PARTIAL_WEIGHTS, config.glass_decay_s,
            full_scale_strength=config.full_scale_velocity_m_s, brightness=0.5,
            click_level=0.05, click_s=0.001) for n in config.glass_notes}

    @property
    def notes(self) -> tuple[int, ...]:
        return tuple(sorted(self.config.glass_notes))

    @property
    def safety(self) -> SafetyLimits:
        return SafetyLimits(max_contact_force_n=self.config.max_contact_force_n)

    @property
    def safety_bodies(self) -> tuple[str, ...]:
        return tuple(glass_link(n) for n in self.config.glass_notes)

    def model(self) -> ModelPart:
        c = self.config
        m, r, h = c.glass_mass_kg, GLASS_RADIUS_M, GLASS_HEIGHT_M
        ixx = m * (3 * r * r + h * h) / 12
        links, joints = [], []
        for i, note in enumerate(c.glass_notes):
            links.append(
                f'<link name="{glass_link(note)}"><inertial><origin xyz="0 0 {-h / 2}"/>'
                f'<mass value="{m}"/><inertia ixx="{ixx:.4e}" ixy="0" ixz="0" iyy="{ixx:.4e}" '
                f'iyz="0" izz="{m * r * r / 2:.4e}"/></inertial><collision><origin xyz="0 0 {-h / 2}"/>'
                f'<geometry><cylinder radius="{r}" length="{h}"/></geometry></collision></link>')
            joints.append(
                f'<joint name="{glass_joint(note)}" type="prismatic"><parent link="stand"/>'
                f'<child link="{glass_link(note)}"/><origin xyz="0 {glass_y_m(c, i):.4f} 0"/>'
                '<axis xyz="0 0 1"/><limit lower="-0.05" upper="0.05" effort="1000" velocity="100"/>'
                '</joint>')
        urdf = (f'<?xml version="1.0"?><robot name="glass_row"><link name="stand">{FIXED_BASE}</link>'
                + "".join(links) + "".join(joints) + "</robot>")

        def build(client_id: int) -> None:
            from musician_backends import import_pybullet, load_urdf_string

            pybullet = import_pybullet()
            uid = load_urdf_string(client_id, urdf, (ROW_X_M, 0.0, TOP_Z_M))
            for j in range(pybullet.getNumJoints(uid, physicsClientId=client_id)):
                # PyBullet damps link velocities by default (0.04); the mounts' dampers suffice.
                pybullet.changeDynamics(uid, j, linearDamping=0.0, angularDamping=0.0,
                                        physicsClientId=client_id)

        springs = {glass_joint(n): JointSpring(c.glass_stiffness_n_m, c.glass_damping_n_s_m)
                   for n in c.glass_notes}
        return ModelPart("glass_row", pybullet=build, joint_springs=springs)

    def reset(self, backend, rng: np.random.Generator) -> None:
        for detector in self.detectors.values():
            detector.reset()

    def listen(self, backend) -> Sequence[Excitation]:
        """Each glass's impact detector, its strength the glass's peak downward velocity."""
        notes = list(self.detectors)
        velocities = backend.joint_state(tuple(glass_joint(n) for n in notes)).velocities
        out = []
        for note, velocity in zip(notes, velocities):
            impact = self.detectors[note].update(backend, strength=-float(velocity))
            if impact is not None:
                out.append(self._excitation(note, impact))
        return out

    def finish(self, backend) -> Sequence[Excitation]:
        out = []
        for note, detector in self.detectors.items():
            impact = detector.finish(backend)
            if impact is not None:
                out.append(self._excitation(note, impact))
        return out

    @staticmethod
    def _excitation(note: int, impact) -> Excitation:
        return Excitation(impact.onset_s, note, max(impact.peak_strength, 0.0),
                          params={"peak_force_n": impact.peak_force_n})

    def sound(self, excitations: Sequence[Excitation], duration_s: float,
              rng: np.random.Generator) -> Audio:
        """Each glass rings its partials (:mod:`musician.modal`), louder and brighter when struck
        faster, plus a 1 ms click of the hammer's contact."""
        known = [e for e in excitations if e.element in self.models]
        return modal_sound(known, duration_s, rng, lambda e: self.models[e.element], self.sample_rate)

    def nominal_excitation(self, note: NoteEvent) -> Excitation:
        """MIDI velocity 127 is a glass velocity of 0.48 m/s, the hammer's hardest strike."""
        if note.pitch not in self.models:
            from musician import AudioInputError

            raise AudioInputError(f"the glass harp has no glass for note {note.pitch}",
                                  hint=f"its glasses are {self.config.glass_notes}")
        velocity = HARDEST_STRIKE_M_S * note.velocity / 127.0
        return Excitation(note.onset_s, note.pitch, velocity)
