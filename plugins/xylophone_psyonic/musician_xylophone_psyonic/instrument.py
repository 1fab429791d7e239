"""The xylophone: bars of the C major scale C6..C7 on soft supports at their nodal points.

Physical model (MuJoCo): each bar is a rosewood box on a vertical slide joint whose spring and
damper are the felt cords under its two nodal points (0.224 L from each end; the support posts are
drawn there). Only the mallet head collides with the bars; the contact is soft with a damping
ratio below 1, so the mallet bounces and can strike twice, as a real one does.

Hearing the simulation (:class:`ContactTracker`): an impact is the first physics step of a
head-bar contact; its speed is the head's normal speed just before it. A contact that lasts longer
than ``rest_after_s`` is the mallet resting on the bar, which damps it until the mallet lifts.
With ``contact_merge_s`` > 0 a contact with the bar just left that begins within that time of the
last one's end continues it: no impact of its own, and a rest goes on at once (the simulated
mallet lying on a bar leaves it for a physics step or two and lands again every 26-30 ms, faster
than ``min_impact_speed_m_s``: plugin README, "The mallet buzzes on the bar").
The audio model is :mod:`musician_xylophone_psyonic.audio`.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from musician.interfaces import Instrument, ModelPart, PhysicsBackend
from musician.types import Audio, Excitation, NoteEvent, SafetyLimits, midi_to_hz

from musician_xylophone_psyonic.config import XylophoneConfig

BAR_TOP_Z_M = 0.81
"""Height of the top face of every bar above the floor."""
HEAD_GEOM = "mallet_head"
"""Name of the mallet-head geom (defined by the robot)."""
HEAD_SITE = "mallet_head_site"
NODAL_FRACTION = 0.224
"""Nodal points of the fundamental of a free-free bar, as a fraction of its length from each end."""


def bar_name(note: int) -> str:
    """Body name of the bar tuned to MIDI ``note``."""
    return f"bar_{note}"


def bar_x_m(config: XylophoneConfig, note: int) -> float:
    """x position (m) of a bar's centre; the B6 bar sits at x = 0."""
    notes = list(config.bar_notes)
    return (notes.index(note) - notes.index(config.strike_note)) * config.bar_spacing_m


def bar_length_m(config: XylophoneConfig, note: int) -> float:
    """Length (m) of a bar: 1/sqrt(f) scaling from the B6 bar (uniform bars, same thickness)."""
    ratio = midi_to_hz(note) / midi_to_hz(95)
    return config.bar_length_b6_m / np.sqrt(ratio)


def xylophone_mjcf(config: XylophoneConfig) -> dict[str, str]:
    """MJCF fragments of the frame, the supports and the bars."""
    t = config.bar_thickness_m
    w = config.bar_width_m
    z = BAR_TOP_Z_M - t / 2
    bodies = []
    xs = [bar_x_m(config, n) for n in config.bar_notes]
    span = (min(xs) - 0.04, max(xs) + 0.04)
    frame_y = 0.5 * bar_length_m(config, config.bar_notes[0]) * (1 - 2 * NODAL_FRACTION)
    for side in (-1, 1):
        bodies.append(
            f'<geom name="frame_{"front" if side < 0 else "back"}" type="box" contype="0" '
            f'conaffinity="0" pos="{(span[0] + span[1]) / 2:.4f} {side * frame_y:.4f} '
            f'{z - t / 2 - 0.02:.4f}" size="{(span[1] - span[0]) / 2:.4f} 0.012 0.01" '
            f'rgba="0.35 0.25 0.15 1"/>')
    for note in config.bar_notes:
        length = bar_length_m(config, note)
        mass = config.bar_density_kg_m3 * length * w * t
        x = bar_x_m(config, note)
        node = length * (0.5 - NODAL_FRACTION)
        supports = "".join(
            f'<geom type="cylinder" contype="0" conaffinity="0" fromto="{x - w / 2:.4f} {s * node:.4f} '
            f'{z - t / 2 - 0.003:.4f} {x + w / 2:.4f} {s * node:.4f} {z - t / 2 - 0.003:.4f}" '
            f'size="0.003" rgba="0.6 0.1 0.1 1"/>' for s in (-1, 1))
        bodies.append(supports)
        bodies.append(
            f'<body name="{bar_name(note)}" pos="{x:.4f} 0 {z:.4f}">'
            f'<joint name="{bar_name(note)}_support" type="slide" axis="0 0 1" '
            f'stiffness="{config.support_stiffness_n_m}" damping="{config.support_damping_ns_m}" '
            f'range="-0.01 0.01"/>'
            f'<geom name="{bar_name(note)}_geom" type="box" size="{w / 2:.4f} {length / 2:.4f} '
            f'{t / 2:.4f}" mass="{mass:.4f}" contype="0" conaffinity="2" '
            f'solref="{config.contact_timeconst_s} {config.contact_dampratio}" solimp="0.95 0.99 0.001" '
            f'friction="0.4" rgba="0.55 0.3 0.15 1"/></body>')
    return {"worldbody": "\n".join(bodies)}


class ContactTracker:
    """Watches mallet-head/bar contacts after every physics step (MuJoCo native data)."""

    def __init__(self, config: XylophoneConfig) -> None:
        self.config = config
        self._model: Any = None
        self._head_geom = -1
        self._head_site = -1
        self._bar_of_geom: dict[int, int] = {}
        self.reset_state()

    def bind(self, backend: PhysicsBackend) -> None:
        """Find the head and bar geoms in a loaded MuJoCo backend."""
        import mujoco

        model, _ = backend.native
        if model is self._model:
            return
        self._model = model
        self._head_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, HEAD_GEOM)
        self._head_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, HEAD_SITE)
        self._bar_of_geom = {}
        for note in self.config.bar_notes:
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{bar_name(note)}_geom")
            self._bar_of_geom[gid] = note
        self._dt = float(model.opt.timestep)

    def reset_state(self) -> None:
        """Forget contacts (after a reset)."""
        self._in_contact: int | None = None
        self._contact_start_s = 0.0
        self._rest_from_s = 0.0
        """When the ongoing contact starts to count as a rest (s)."""
        self._last_bar: int | None = None
        """The bar of the last contact that ended, and when it ended (s)."""
        self._last_end_s = -np.inf
        self._prev_head: float | None = None
        """Height (m) of the mallet head after the previous physics step."""
        self._prev_time_s = 0.0
        self._depth_m = 0.0
        """Penetration (m) of the head-bar contact last seen by :meth:`touching`."""
        self.max_force_n = 0.0
        self.impacts: list[tuple[float, int, float]] = []
        """(time_s, note, speed_m_s) of every impact since the reset."""
        self.rests: list[tuple[int, float, float]] = []
        """(note, start_s, end_s) of every closed rest since the reset."""
        self.contact_durations_s: list[float] = []
        """Duration (s) of every MuJoCo contact since the reset; a contact that
        ``contact_merge_s`` continues counts as a contact of its own here."""

    def touching(self, data: Any) -> int | None:
        """The bar (MIDI note) the head touches now, or ``None``."""
        head = self._head_geom
        for i in range(int(data.ncon)):
            c = data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 == head and g2 in self._bar_of_geom:
                self._depth_m = -float(c.dist)
                return self._bar_of_geom[g2]
            if g2 == head and g1 in self._bar_of_geom:
                self._depth_m = -float(c.dist)
                return self._bar_of_geom[g1]
        return None

    def contact_start_s(self, time_s: float, speed_m_s: float) -> float:
        """When a contact found after the physics step ending at ``time_s`` began (s).

        With ``subsample_onsets`` the head is taken to approach the bar at ``speed_m_s`` through
        the step: it began ``depth / speed`` before ``time_s``, ``depth`` the contact's
        penetration (m, MuJoCo's ``-dist``), at most one step earlier. Otherwise (before session
        20) the step's start, ``time_s - dt``: every impact then fell on the 600 Hz grid."""
        if not self.config.subsample_onsets or speed_m_s <= 0:
            return time_s - self._dt
        lag = min(self._dt, max(0.0, self._depth_m) / speed_m_s)
        return time_s - lag

    def update(self, data: Any, time_s: float) -> tuple[list[tuple[float, int, float]], list[tuple[int, float, float]]]:
        """Call after each physics step with the take's time; returns the new impacts and the
        rest intervals (``end_s`` = now for an ongoing rest) of this step."""
        head_z = float(data.site_xpos[self._head_site, 2])
        new_impacts: list[tuple[float, int, float]] = []
        new_rests: list[tuple[int, float, float]] = []
        touching = self.touching(data) if data.ncon else None
        if touching is None and self._in_contact is None:  # in the air: the common case
            self._prev_head = head_z
            return new_impacts, new_rests
        if touching is not None and self._in_contact is None:
            if self._prev_head is not None:
                speed = -(head_z - self._prev_head) / max(self._dt, 1e-9)
            else:
                speed = 0.0
            self._in_contact = touching
            start_s = self.contact_start_s(time_s, speed)
            merge_s = self.config.contact_merge_s  # 0: never (not even at -1 ulp of float time)
            if merge_s > 0 and touching == self._last_bar and start_s - self._last_end_s < merge_s:
                # the last contact goes on: resting at once if it rested, else from its start
                self._rest_from_s = max(start_s, self._rest_from_s)
            else:
                self._rest_from_s = start_s + self.config.rest_after_s
                if speed >= self.config.min_impact_speed_m_s:
                    impact = (start_s, touching, float(speed))
                    self.impacts.append(impact)
                    new_impacts.append(impact)
            self._contact_start_s = start_s
        elif touching is None and self._in_contact is not None:
            self.contact_durations_s.append(time_s - self._contact_start_s)
            rest_start = self._rest_from_s
            if time_s > rest_start:
                self.rests.append((self._in_contact, rest_start, time_s))
            self._last_bar, self._last_end_s = self._in_contact, time_s
            self._in_contact = None
        if self._in_contact is not None:
            rest_start = self._rest_from_s
            if time_s > rest_start:
                new_rests.append((self._in_contact, max(rest_start, time_s - self._dt), time_s))
        self._prev_head = head_z
        return new_impacts, new_rests

    def open_rest(self, time_s: float) -> list[tuple[int, float, float]]:
        """The rest still in progress at ``time_s`` (the mallet lying on a bar), if any."""
        if self._in_contact is None:
            return []
        rest_start = self._rest_from_s
        return [(self._in_contact, rest_start, time_s)] if time_s > rest_start else []


class Xylophone(Instrument):
    """Eight bars C6..C7, tuned to A4 = 443 Hz like the recorded instrument (key B = 1989 Hz).

    Excitations: an impact is ``Excitation(time_s, note, speed_m_s, params={"hertz_contact_s"})``;
    a mallet resting on a bar is ``Excitation(start_s, note, 0.0, release_s=end_s,
    params={"rest": 1.0})``.
    """

    def __init__(self, config: XylophoneConfig) -> None:
        from musician_xylophone_psyonic.audio import BarModes

        self.config = config
        self.sample_rate = int(config.sample_rate)
        self.modes = BarModes(config.bar_notes, config.tuning_a4_hz, config.mallet_modulus_pa,
                              gain_scale=config.strike_gain)
        self.tracker = ContactTracker(config)
        self._time_s = 0.0
        self._speeds: list[float] = []

    @property
    def notes(self) -> tuple[int, ...]:
        """MIDI notes of the bars."""
        return tuple(int(n) for n in self.config.bar_notes)

    @property
    def safety(self) -> SafetyLimits:
        """Largest allowed mallet force on a bar."""
        return SafetyLimits(max_contact_force_n=self.config.max_contact_force_n)

    def model(self) -> ModelPart:
        """Frame, supports and bars."""
        return ModelPart("xylophone", mjcf=xylophone_mjcf(self.config),
                         instability_hints=("support_stiffness_n_m",))

    def reset(self, backend: PhysicsBackend, rng: np.random.Generator) -> None:
        """Forget the contact state."""
        self.tracker.bind(backend)
        self.tracker.reset_state()
        self._t0 = backend.time_s

    def listen(self, backend: PhysicsBackend) -> Sequence[Excitation]:
        """New impacts (and ended rests) after one physics step."""
        tracker = self.tracker
        tracker.bind(backend)
        _, data = backend.native
        n_rests = len(tracker.rests)
        impacts, _ = tracker.update(data, backend.time_s)
        out = [self._impact(t, n, v) for t, n, v in impacts]
        for note, start, end in tracker.rests[n_rests:]:
            out.append(Excitation(start, note, 0.0, release_s=end, params={"rest": 1.0}))
        return out

    def _impact(self, time_s: float, note: int, speed: float) -> Excitation:
        from musician_xylophone_psyonic.audio import hertz_contact_s

        return Excitation(time_s, note, speed, params={
            "hertz_contact_s": hertz_contact_s(speed, self.config.mallet_modulus_pa), "rest": 0.0})

    def sound(self, excitations: Sequence[Excitation], duration_s: float,
              rng: np.random.Generator) -> Audio:
        """Modal synthesis of the impacts, damped where the mallet rested, plus the noise floor."""
        from musician_xylophone_psyonic.audio import noise, render

        impacts = [(e.time_s, e.element, e.strength) for e in excitations
                   if not e.params.get("rest") and e.strength > 0]
        rests = [(e.element, e.time_s, e.release_s if e.release_s is not None else duration_s)
                 for e in excitations if e.params.get("rest")]
        y = render(self.modes, impacts, rests, duration_s, self.sample_rate,
                   self.config.rest_damping_per_s,
                   subsample_onsets=self.config.subsample_onsets)
        y = y + noise(rng, len(y), self.config.noise_db)
        return Audio(np.clip(y, -1.0, 1.0).astype(np.float32), self.sample_rate)

    def nominal_excitation(self, note: NoteEvent) -> Excitation:
        """An impact of 2.6 m/s (the calibration's reference strike, peak 0.5) on the bar of
        ``note`` (nearest bar), scaled by velocity / 90."""
        pitch = note.pitch if note.pitch is not None else self.config.strike_note
        bar = min(self.notes, key=lambda n: abs(n - pitch))
        speed = 2.6 * (note.velocity / 90.0 if note.velocity else 1.0)
        return self._impact(note.onset_s, bar, speed)

    def truth(self) -> Mapping[str, Any]:
        """Impact speeds (m/s) and MuJoCo contact durations (s) of the take."""
        return {"impact_speeds_m_s": [v for _, _, v in self.tracker.impacts],
                "contact_durations_s": list(self.tracker.contact_durations_s)}
