"""The keyboard: hinged piano keys (the paper's four white keys C3 D3 E3 F3 by default, any
``keys`` with keyboard.py's geometry) that sound like a piano (paper 000, Fig. 3).

Each key is a body on a hinge at its back end with a preloaded return spring, damping, a top stop
(joint angle 0) and a bottom stop (``key_travel_m`` at the key front). As a MIDI keyboard does, a
key *sounds* when its front passes ``sound_threshold`` of the travel; the key-front speed at that
moment (m/s) is the excitation strength and sets the note velocity. When the key rises back above
``release_threshold`` the damper falls and the note is damped (``release_s``).

:meth:`PianoKeyboard.listen` emits an :class:`~musician.types.Excitation` once the note is released
(its ``time_s`` is the strike time, so the event carries both the strike and the release).
"""

from __future__ import annotations

import functools
import logging
import math
from typing import Any, Mapping, Sequence

import numpy as np

from musician.interfaces import Instrument, ModelPart, PhysicsBackend
from musician.types import Audio, Excitation, NoteEvent, SafetyLimits, note_name

from musician_piano_hand.audio import synthesize
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.joint_reader import JointReader
from musician_piano_hand.hardware import KeyboardHardware, apply_keyboard, draw_keyboard, realistic
from musician_piano_hand.key_sensor import velocity_of_speed
from musician_piano_hand.keyboard import KEY_GAP_M, layout, touch_scale

log = logging.getLogger(__name__)

_MINUS_INF = -math.inf


@functools.lru_cache(maxsize=16)
def warn_ignored_synth_settings(ignored: tuple[str, ...]) -> None:
    """Warn, once per process for the same settings, that the synth voice's ``ignored``
    settings do nothing while the sampled voice plays (every cell and check builds a keyboard)."""
    if ignored:
        log.warning("%s %s of the synth voice only: the sampled voice ignores %s",
                    ", ".join(ignored), "is a setting" if len(ignored) == 1 else "are settings",
                    "it" if len(ignored) == 1 else "them")


def key_joint(pitch: int) -> str:
    """Name of the hinge joint of the key tuned to ``pitch`` (``key_C3``, ``key_Cs3``)."""
    return "key_" + note_name(pitch).replace("#", "s")


def key_y_m(index: int, config: PianoHandConfig) -> float:
    """Lateral position (m) of the centre of white key ``index`` (0 = the keyboard's first
    white key; the paper's C3)."""
    pitch = config.key_width_m + KEY_GAP_M
    return (index - 1.5) * pitch


class PianoKeyboard(Instrument):
    """Hinged piano keys (``keys``) and a piano-like audio model (44.1 kHz)."""

    def __init__(self, config: PianoHandConfig) -> None:
        self.config = config
        warn_ignored_synth_settings(tuple(config.ignored_synth_settings()))
        self.sample_rate = int(config.sample_rate)
        self.layout = layout(config)
        self.pitches = self.layout.pitches
        """MIDI numbers of the keys, ascending."""
        self._lengths = [k.length_m for k in self.layout.keys]
        self._max_angles = [config.key_travel_m / length for length in self._lengths]
        self._joints = tuple(key_joint(p) for p in self.pitches)
        self._strike_angles = [config.sound_threshold * a for a in self._max_angles]
        self._release_angles = [config.release_threshold * a for a in self._max_angles]
        self._strike_angle = min(self._strike_angles)
        """The lowest strike angle: below it no key can sound (``listen``'s quick test)."""
        self.hardware: KeyboardHardware | None = None
        self._reader: JointReader | None = None
        """This keyboard's springs and hinges (``None`` with the ``ideal`` hardware)."""
        self._read_angles: Any = None
        """``self._reader``'s :meth:`~JointReader.positions_reader` (the keys' angles, rad)."""
        self._reader_backend: Any = None
        """The backend ``self._reader`` reads."""
        self._voice_prepared = False
        """Whether the first :meth:`reset` has prepared the sampled voice."""
        self._reset_state()

    # -- description ---------------------------------------------------------------------------

    @property
    def notes(self) -> tuple[int, ...]:
        return self.pitches

    @property
    def safety(self) -> SafetyLimits:
        return SafetyLimits(max_contact_force_n=self.config.max_contact_force_n)

    def model(self) -> ModelPart:
        """MJCF of the keyboard: hinged keys on a fixed keybed (keyboard.py's geometry)."""
        c = self.config
        half_h = 0.01
        bodies = []
        for key, max_angle in zip(self.layout.keys, self._max_angles):
            name = key_joint(key.pitch)
            geoms = self._key_geoms(name, key, half_h)
            k_scale, preload_scale = touch_scale(key, c.key_length_m)
            stiffness = c.key_stiffness_nm_per_rad * k_scale
            damping = c.key_damping_nms_per_rad * k_scale
            preload = -c.key_preload_rad * preload_scale
            bodies.append(
                f'<body name="{name}" pos="0 {key.y_m:.5f} 0" gravcomp="1">'
                f'<joint name="{name}" type="hinge" axis="0 1 0" pos="0 0 0" limited="true" '
                f'range="0 {max_angle:.5f}" stiffness="{stiffness:g}" '
                f'springref="{preload:g}" damping="{damping:g}" '
                f'armature="0.0001" solreflimit="0.004 1" solimplimit="0.95 0.99 0.001"/>'
                f'{geoms}</body>')
        left = min(k.y_m for k in self.layout.keys) - c.key_width_m
        right = max(k.y_m for k in self.layout.keys) + c.key_width_m
        centre, half = (left + right) / 2, max(0.06, (right - left) / 2)
        keybed = (f'<geom name="keybed" type="box" pos="0.075 {centre:g} '
                  f'-0.035" size="0.09 {half:.4f} 0.01" contype="0" conaffinity="0" '
                  f'rgba="0.2 0.2 0.2 1"/>')
        names = self.pitches
        title = (f"keyboard {note_name(names[0])}-{note_name(names[-1])}" if len(names) > 1
                 else f"keyboard {note_name(names[0])}")
        return ModelPart(name=title, mjcf={"worldbody": keybed + "".join(bodies)},
                         instability_hints=("key_stiffness_nm_per_rad", "key_damping_nms_per_rad",
                                            "timestep_s"))

    def _key_geoms(self, name: str, key, half_h: float) -> str:
        """Box geoms of one key in its body's frame (hinge at the origin): a white key whole, or
        with its tail narrowed next to black keys; a black key shorter, narrower and raised."""
        c = self.config
        common = 'contype="1" conaffinity="2"'
        if key.black:
            half_l = key.length_m / 2
            mass = c.key_mass_kg * key.length_m / c.key_length_m  # assumption: same wood per length
            return (f'<geom name="{name}_geom" type="box" pos="{half_l:.4f} 0 {key.rise_m - half_h:.4f}" '
                    f'size="{half_l:.4f} {key.width_m / 2:.4f} {half_h}" mass="{mass:.4f}" '
                    f'{common} rgba="0.08 0.08 0.08 1"/>')
        half_l, half_w = c.key_length_m / 2, key.width_m / 2
        lo, hi = key.tail_m
        if hi - lo >= key.width_m - 1e-9:  # no black neighbour: one box, as in the paper
            return (f'<geom name="{name}_geom" type="box" pos="{half_l:.4f} 0 {-half_h}" '
                    f'size="{half_l:.4f} {half_w - KEY_GAP_M:.4f} {half_h}" mass="{c.key_mass_kg}" '
                    f'{common} rgba="0.95 0.95 0.92 1"/>')
        front = c.key_length_m - c.black_key_length_m
        tail = c.black_key_length_m
        a_front, a_tail = front * key.width_m, tail * (hi - lo)
        m_front = c.key_mass_kg * a_front / (a_front + a_tail)
        m_tail = c.key_mass_kg - m_front
        tail_y = (lo + hi) / 2 - key.y_m
        return (f'<geom name="{name}_geom" type="box" pos="{tail + front / 2:.4f} 0 {-half_h}" '
                f'size="{front / 2:.4f} {half_w - KEY_GAP_M:.4f} {half_h}" mass="{m_front:.4f}" '
                f'{common} rgba="0.95 0.95 0.92 1"/>'
                f'<geom name="{name}_tail" type="box" pos="{tail / 2:.4f} {tail_y:.5f} {-half_h}" '
                f'size="{tail / 2:.4f} {(hi - lo) / 2:.4f} {half_h}" mass="{m_tail:.4f}" '
                f'{common} rgba="0.95 0.95 0.92 1"/>')

    # -- listening -----------------------------------------------------------------------------

    def _reset_state(self) -> None:
        self._sounding: dict[int, tuple[float, float]] = {}
        self._armed = [True] * len(self.pitches)
        """Per key (in key order): up, ready to sound again."""
        self._all_armed = True
        self._one_down = -1
        """The key that is down when it is the only one, else -1."""
        self._prev_angles = [0.0] * len(self.pitches)
        self._strikes: list[tuple[float, int, float]] = []

    def reset(self, backend: PhysicsBackend, rng: np.random.Generator) -> None:
        """Realistic hardware: the first reset draws each key's spring preload and hinge
        friction from ``rng`` (the run's seed) and writes them into the model. The first reset
        also prepares the sampled voice (:func:`~musician_piano_hand.sampled_voice.prepare`):
        what the first take's sound needs is then loaded before the learner forks its ear, which
        inherits scipy's filters instead of importing them (0.7 CPU s)."""
        self._reset_state()
        self._use_reader(JointReader(backend, self._joints))
        if not self._voice_prepared:  # once, before any take (a World resets when it is built)
            self._voice_prepared = True
            if self.config.voice == "sampled":
                from musician_piano_hand.sampled_voice import prepare

                prepare(self.config, self.pitches)
        if realistic(self.config):
            if self.hardware is None:
                drawn = draw_keyboard(self.config, rng, len(self.pitches))
                scales = [touch_scale(k, self.config.key_length_m) for k in self.layout.keys]
                self.hardware = KeyboardHardware(  # black keys: the white keys' touch
                    drawn.preload_rad * np.array([p for _, p in scales]),
                    drawn.friction_nm / np.array([p for _, p in scales]))
            apply_keyboard(self.hardware, backend, self._joints)

    def listen(self, backend: PhysicsBackend) -> Sequence[Excitation]:
        """Detect key strikes (travel threshold crossed downward) and releases from joint states.

        Called every physics step: while every key is up (armed) and below the strike angle
        nothing can happen but the angles' bookkeeping, which is all it then does; nor while the
        one key that is down stays below its release angle and the others below the strike
        angle (babbling's usual state)."""
        if self._reader_backend is not backend:
            self._use_reader(JointReader(backend, self._joints))
        angles = self._read_angles()
        if self._all_armed:
            if max(angles) < self._strike_angle:
                self._prev_angles = angles
                return ()
        elif self._one_down >= 0:
            down = self._one_down
            if angles[down] >= self._release_angles[down]:
                others = angles.copy()
                others[down] = _MINUS_INF
                if max(others) < self._strike_angle:
                    self._prev_angles = angles
                    return ()
        return self._events(angles, self._reader)

    def _use_reader(self, reader: JointReader) -> None:
        """Read the keys' angles through ``reader`` from now on."""
        self._reader, self._reader_backend = reader, reader.backend
        self._read_angles = reader.positions_reader()

    def _events(self, angles: list[float], reader: JointReader) -> list[Excitation]:
        """Strikes and releases of this step (key angles rad; the keys' angular speeds, rad/s,
        and the time, s, read from ``reader`` only when a key strikes or releases)."""
        out: list[Excitation] = []
        strikes, releases, armed, prev = (self._strike_angles, self._release_angles, self._armed,
                                          self._prev_angles)
        speeds: list[float] | None = None
        now = 0.0
        for i, q in enumerate(angles):
            if armed[i]:
                if not q >= strikes[i] > prev[i]:
                    continue
                if speeds is None:
                    speeds, now = reader.velocities(), reader.time_s()
                pitch = self.pitches[i]
                speed_m_s = max(0.0, speeds[i]) * self._lengths[i]
                self._sounding[pitch] = (now, speed_m_s)
                self._strikes.append((now, pitch, speed_m_s))
                armed[i] = False
            elif q < releases[i]:
                if speeds is None:
                    speeds, now = reader.velocities(), reader.time_s()
                pitch = self.pitches[i]
                armed[i] = True
                if pitch in self._sounding:
                    t_strike, speed_m_s = self._sounding.pop(pitch)
                    out.append(Excitation(t_strike, pitch, speed_m_s, release_s=now,
                                          params={"midi_velocity": self.midi_velocity(speed_m_s)}))
        self._prev_angles = angles
        if speeds is not None:  # a key struck or released
            self._all_armed = all(armed)
            down = [i for i, up in enumerate(armed) if not up]
            self._one_down = down[0] if len(down) == 1 else -1
        return out

    def truth(self) -> Mapping[str, Any]:
        """Every strike of the take: ``strikes`` = [(time_s, pitch, key speed m/s)]."""
        return {"strikes": [list(s) for s in self._strikes],
                "held_at_end": sorted(self._sounding)}

    # -- velocity curve ------------------------------------------------------------------------

    def midi_velocity(self, speed_m_s: float) -> float:
        """The keyboard's velocity curve: key-front speed (m/s) to MIDI velocity 1..127."""
        return velocity_of_speed(speed_m_s, self.config)

    def key_speed_m_s(self, midi_velocity: float) -> float:
        """Inverse velocity curve: MIDI velocity to key-front speed (m/s)."""
        c = self.config
        return c.velocity_ref_m_s * (float(np.clip(midi_velocity, 1, 127)) / 127.0) ** (
            1.0 / c.velocity_exponent)

    # -- audio ---------------------------------------------------------------------------------

    def sound(self, excitations: Sequence[Excitation], duration_s: float,
              rng: np.random.Generator) -> Audio:
        """Piano-like tones of every key strike (see :mod:`musician_piano_hand.audio`)."""
        notes = [(e.time_s, e.element, self.midi_velocity(e.strength), e.release_s)
                 for e in excitations]
        if self.config.voice == "sampled":
            from musician_piano_hand.sampled_voice import sampled

            samples = sampled(notes, duration_s, self.config, rng, self.pitches)
        else:
            samples = synthesize(notes, duration_s, self.config, rng)
        return Audio(samples, self.sample_rate)

    def nominal_excitation(self, note: NoteEvent) -> Excitation:
        """The strike that sounds ``note`` at its velocity, released after its duration."""
        duration = note.duration_s if note.duration_s > 0 else 0.3
        speed = self.key_speed_m_s(note.velocity)
        pitch = int(note.pitch) if note.pitch is not None else self.pitches[0]
        return Excitation(note.onset_s, pitch, speed, release_s=note.onset_s + duration,
                          params={"midi_velocity": float(note.velocity)})
