"""The Guzheng (III): 21 compliant strings in PyBullet and a plucked-string audio model.

Physical model
    Every string is a thin cylinder on a prismatic joint across the string (horizontal, the
    inward pluck direction) with a spring whose stiffness follows from the tension ``T`` and the
    contact position ``a`` along the vibrating length ``L``: ``k = T L / (a (L - a))`` (the
    transverse stiffness of a string pulled sideways at one point). The plectrum pushes the
    string aside; once it rises over the string (the release point) the string slips free. The
    instrument watches every step: a string that loses contact after being deflected emits an
    :class:`~musician.types.Excitation` whose strength is the deflection at release (m).

Audio model
    Modal synthesis of a stiff plucked string: partial ``n`` has amplitude proportional to the
    release deflection times ``sin(n pi beta) / (n beta (1 - beta))`` (the comb filter of the
    pluck position ``beta = a / L``), slightly inharmonic frequencies and faster decay for higher
    partials; the sum passes a body resonance (three resonant modes of the soundboard) and a
    contact microphone with a broadband noise floor and fan hum.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from musician.interfaces import Instrument, ModelPart, PhysicsBackend
from musician.types import Audio, Excitation, NoteEvent, SafetyLimits

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.strings import StringGeometry, displaced_strings

HEAD_MARGIN_M = 0.06
"""Vibrating string beyond the measured head end (to the tuning-head bridge)."""
BRIDGE_MARGIN_M = 0.04
"""Vibrating string beyond the measured bridge end (to the movable bridge)."""
STRING_MASS_KG = 0.05
"""Mass of the rigid body that stands for the deflected string (a numerical proxy)."""
DAMPING_RATIO = 0.7
"""Damping of the string body's spring (the audio model carries the real vibration)."""
RELEASE_STEPS = 2
"""Steps without contact after which a deflected string counts as released."""
COLLISION_OVERHANG_M = 0.03
"""The string's collision body runs this far beyond the measured segment at each end (the real
string continues to its bridges), so that a pluck at the segment's end meets the string's side."""
MIN_DEFLECTION_M = 5e-5
"""Deflections below this make no sound (a graze)."""
BODY_MODES = ((185.0, 9.0, 0.6), (420.0, 12.0, 0.4), (910.0, 15.0, 0.25))
"""Soundboard resonances: (frequency Hz, quality factor, gain)."""
FADE_S = 0.5
"""A tone is synthesised for 3 s and faded out over its last half second (a cut would click)."""
GAIN = 40.0
"""Bridge-force to full-scale gain of the contact microphone."""
DAMPED_TAU_S = 0.02
"""Decay time constant (s) of a ringing string once something rests on it (the plectrum of a
new pluck of the same string, or a touch that damps it): the contact takes the vibration's energy
within tens of milliseconds (assumption; a guzheng player stops a string the same way)."""


def string_radius_m(index: int) -> float:
    """Radius of string ``index`` (0 = D2): thicker low strings."""
    return 0.0009 - 0.0005 * index / 20.0


class GuzhengInstrument(Instrument):
    """The Guzheng with movable bridges (seeded displacement) and compliant strings."""

    sample_rate = 44100

    def __init__(self, config: GuzhengConfig) -> None:
        self.config = config
        self.strings: tuple[StringGeometry, ...] = displaced_strings(
            config.geometry_seed, config.bridge_displacement_m)  # the arm's sag is not the strings'
        self._midi_index = {s.midi: i for i, s in enumerate(self.strings)}
        self._uid: dict[int, int] = {}
        self._truth: dict[str, Any] = {"strings": [
            {"key": s.key, "midi": s.midi, "head_m": s.head_m.tolist(), "bridge_m": s.bridge_m.tolist()}
            for s in self.strings]}
        self._reset_state()

    # -- declared facts ------------------------------------------------------------------------

    @property
    def notes(self) -> tuple[int, ...]:
        """D-major pentatonic from D2 (38) to D6 (86)."""
        return tuple(s.midi for s in self.strings)

    def playable(self, pitch: int) -> bool:
        """A note is playable when a string has its pitch class (D E F# A B): the learner moves
        notes by octaves onto the explored strings (and skips, with a warning, a pitch class
        that ``config.strings`` leaves out)."""
        return any((s.midi - int(pitch)) % 12 == 0 for s in self.strings)

    @property
    def safety(self) -> SafetyLimits:
        """The force the instrument takes without damage (``string_damage_force_n``), which
        every action of the action space respects. The tighter ``max_string_force_n`` is the
        experiment's safe string force that deep plucks exceed (the evaluator counts those)."""
        return SafetyLimits(max_contact_force_n=float(self.config.string_damage_force_n))

    def vibrating_length_m(self, index: int) -> float:
        """Length of the vibrating string ``index``."""
        return self.strings[index].length_m + HEAD_MARGIN_M + BRIDGE_MARGIN_M

    def stiffness_n_m(self, index: int, a_m: float) -> float:
        """Transverse stiffness of string ``index`` pulled at ``a_m`` from its head end."""
        length = self.vibrating_length_m(index)
        a = float(np.clip(a_m, 0.01, length - 0.01))
        return self.config.string_tension_n * length / (a * (length - a))

    # -- physical model ------------------------------------------------------------------------

    def model(self) -> ModelPart:
        """One URDF: a fixed body with 21 prismatic string links (``string_<key>``)."""
        return ModelPart(name="guzheng", pybullet=self._build,
                         instability_hints=("string_tension_n", "timestep_s"))

    def _urdf(self) -> str:
        from scipy.spatial.transform import Rotation

        parts = ['<?xml version="1.0"?>', '<robot name="guzheng">',
                 '<link name="guzheng_body"><inertial><mass value="0"/>'
                 '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>']
        for i, s in enumerate(self.strings):
            u, n = s.direction, s.lateral
            w = np.cross(u, n)
            rot = np.column_stack([n, w, u])  # local x across (joint axis), local z along
            rpy = Rotation.from_matrix(rot).as_euler("xyz")
            mid = 0.5 * (s.head_m + s.bridge_m)
            length = s.length_m + 2 * COLLISION_OVERHANG_M
            r = string_radius_m(i)
            parts.append(
                f'<link name="string_{s.key}"><inertial><mass value="{STRING_MASS_KG}"/>'
                f'<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-6"/></inertial>'
                f'<collision><geometry><cylinder radius="{r:.6f}" length="{length:.6f}"/></geometry>'
                f'</collision></link>'
                f'<joint name="string_{s.key}_slide" type="prismatic"><parent link="guzheng_body"/>'
                f'<child link="string_{s.key}"/><origin xyz="{mid[0]:.6f} {mid[1]:.6f} {mid[2]:.6f}" '
                f'rpy="{rpy[0]:.8f} {rpy[1]:.8f} {rpy[2]:.8f}"/><axis xyz="1 0 0"/>'
                f'<limit lower="-0.03" upper="0.03" effort="100" velocity="10"/></joint>')
        parts.append("</robot>")
        return "\n".join(parts)

    def _build(self, client: int) -> None:
        import pybullet as p
        from musician_backends.pybullet_backend import load_urdf_string

        uid = load_urdf_string(client, self._urdf(), fixed_base=True, flags=0)
        for j in range(p.getNumJoints(uid, physicsClientId=client)):
            p.setCollisionFilterGroupMask(uid, j, 2, 1, physicsClientId=client)
        p.setCollisionFilterGroupMask(uid, -1, 0, 0, physicsClientId=client)
        self._uid[client] = uid

    # -- watching the simulation ---------------------------------------------------------------

    def _reset_state(self) -> None:
        n = len(self.strings)
        self._k = np.array([self.stiffness_n_m(i, 0.5 * self.vibrating_length_m(i)) for i in range(n)])
        self._contact_a = np.full(n, np.nan)
        self._last_contact_q = np.zeros(n)
        self._since_contact = np.full(n, 10**6)
        self._max_q = np.zeros(n)
        self._active = np.zeros(n, bool)
        self._busy: set[int] = set()
        self._touches: list[tuple[float, int]] = []
        """``(time s, string)`` where a contact with a string began (in the backend's time)."""

    def reset(self, backend: PhysicsBackend, rng: np.random.Generator) -> None:
        """Strings at rest, no contact history, and no spring force left pending on a string.

        :meth:`listen` sets the strings' spring forces as PyBullet joint torques after each step,
        to act in the next one. PyBullet adds such torques up until the next step and neither
        ``restoreState`` nor a zero torque clears them, so the forces set after a take's last
        step acted in the first step of the next take, on strings at rest: a string pressed at
        the end of one take (a guarded pluck that halted against a neighbour, about 7 N) was
        kicked to 0.3 m/s in the next and met the plectrum two string spacings aside (a 122 N
        contact spike and a wrong note, found by replaying a verify run's plucks in order).
        Here the pending forces are cancelled by their opposites."""
        pending = getattr(self, "_pending", None)
        if pending:
            import pybullet as p

            uid = self._uid.get(backend.native)
            if uid is not None:
                joints = sorted(pending)
                p.setJointMotorControlArray(uid, joints, p.TORQUE_CONTROL,
                                            forces=[-pending[j] for j in joints],
                                            physicsClientId=backend.native)
        self._pending: dict[int, float] = {}
        self._reset_state()

    def listen(self, backend: PhysicsBackend) -> Sequence[Excitation]:
        """Apply the springs of the strings in play, detect releases (contact lost after a
        deflection). Strings at rest and untouched cost nothing."""
        import pybullet as p

        client = backend.native
        uid = self._uid[client]
        points = p.getContactPoints(bodyA=uid, physicsClientId=client)
        if not points and not self._busy:
            self._pending = {}
            return ()
        touching: set[int] = set()
        for point in points:
            j = point[3]
            if j < 0 or j >= len(self.strings):
                continue
            touching.add(j)
            s = self.strings[j]
            a = HEAD_MARGIN_M + float(np.dot(np.asarray(point[5]) - s.head_m, s.direction))
            self._contact_a[j] = a
            self._k[j] = self.stiffness_n_m(j, a)
        joints = sorted(self._busy | touching)
        states = p.getJointStates(uid, joints, physicsClientId=client)
        out: list[Excitation] = []
        now = backend.time_s
        forces = []
        still_busy: set[int] = set()
        for j, (q, qd, _, _) in zip(joints, states):
            if j in touching:
                if self._since_contact[j] > RELEASE_STEPS:  # a new contact: it damps the string
                    self._touches.append((now, j))
                self._since_contact[j] = 0
                self._last_contact_q[j] = q
                self._active[j] = True
            else:
                self._since_contact[j] += 1
                if self._active[j] and self._since_contact[j] == RELEASE_STEPS:
                    self._active[j] = False
                    deflection = abs(float(self._last_contact_q[j]))
                    if deflection >= MIN_DEFLECTION_M:
                        length = self.vibrating_length_m(j)
                        beta = float(np.clip(self._contact_a[j] / length, 0.02, 0.98))
                        out.append(Excitation(
                            time_s=now - RELEASE_STEPS * backend.timestep_s, element=self.strings[j].midi,
                            strength=deflection,
                            params={"position": beta, "force_n": float(self._k[j] * deflection),
                                    "direction": float(np.sign(self._last_contact_q[j]))}))
            k = self._k[j]
            c = 2.0 * DAMPING_RATIO * np.sqrt(k * STRING_MASS_KG)
            forces.append(-k * q - c * qd)
            if j in touching or self._active[j] or abs(q) > 1e-6 or abs(qd) > 1e-5:
                still_busy.add(j)
        p.setJointMotorControlArray(uid, joints, p.TORQUE_CONTROL, forces=forces, physicsClientId=client)
        self._pending = dict(zip(joints, forces))  # they act in the next step (see reset)
        self._busy = still_busy
        return out

    def finish(self, backend: PhysicsBackend) -> Sequence[Excitation]:
        """Nothing in progress; notes when the take ended (to place its touches in time)."""
        self._take_end_s = float(backend.time_s)
        return ()

    def _damped_at(self, ex: Excitation, touches: list[tuple[float, int]]) -> float | None:
        """When the tone of ``ex`` stops ringing freely (s, take time): its ``release_s``, or the
        first new contact with its string after its release (a re-pluck or a damping touch)."""
        index = self._midi_index.get(int(ex.element))
        later = [t for t, j in touches if j == index and t > ex.time_s + 1e-9]
        candidates = ([ex.release_s] if ex.release_s is not None else []) + later[:1]
        return min(candidates) if candidates else None

    def truth(self) -> Mapping[str, Any]:
        """The true (displaced) string geometry."""
        return self._truth

    # -- audio model ---------------------------------------------------------------------------

    def sound(self, excitations: Sequence[Excitation], duration_s: float,
              rng: np.random.Generator) -> Audio:
        """Plucked strings through the body resonance into the noisy contact microphone."""
        from scipy.signal import lfilter

        sr = self.sample_rate
        n_total = int(round(duration_s * sr))
        y = np.zeros(n_total, np.float64)
        start_s = getattr(self, "_take_end_s", duration_s) - duration_s  # the take's start
        touches = [(t - start_s, j) for t, j in self._touches]
        self._touches = []
        for ex in excitations:
            index = self._midi_index.get(int(ex.element))
            if index is None:
                continue
            start = int(round(ex.time_s * sr))
            if start >= n_total or start < 0:
                continue
            m = min(n_total - start, int(3.0 * sr))
            beta = float(ex.params.get("position", 0.4))
            tone = self._pluck(index, float(ex.strength), beta, m)
            fade = min(m, int(FADE_S * sr))  # no click where the synthesised tone is cut off
            if m == int(3.0 * sr) and fade > 0:
                tone[-fade:] *= 0.5 * (1.0 + np.cos(np.linspace(0.0, np.pi, fade)))
            damped = self._damped_at(ex, touches)
            if damped is not None and damped < ex.time_s + m / sr:
                k = max(0, int(round((damped - ex.time_s) * sr)))
                tone[k:] *= np.exp(-np.arange(m - k) / (DAMPED_TAU_S * sr))
            y[start:start + m] += tone
        out = y.copy()
        for f, q, g in BODY_MODES:
            w = 2 * np.pi * f / sr
            r = np.exp(-w / (2 * q))
            b = [(1 - r) * g, 0.0, -(1 - r) * g]
            a = [1.0, -2 * r * np.cos(w), r * r]
            out += lfilter(b, a, y)
        noise_rms = 10.0 ** (self.config.noise_floor_dbfs / 20.0)
        t = np.arange(n_total) / sr
        hum = 0.5 * noise_rms * (np.sin(2 * np.pi * 100.0 * t) + 0.5 * np.sin(2 * np.pi * 200.0 * t + 1.0))
        out += noise_rms * rng.standard_normal(n_total) + hum
        if getattr(self, "_room", True):
            out += self._room_events(n_total, noise_rms, rng)
        return Audio(out.astype(np.float32), sr)

    def render(self, score: Any, rng: np.random.Generator, tail_s: float = 1.0) -> Audio:
        """A reference render of a score: the audio model without the room's events."""
        self._room = False
        try:
            return super().render(score, rng, tail_s)
        finally:
            self._room = True

    def _room_events(self, n_total: int, noise_rms: float, rng: np.random.Generator) -> np.ndarray:
        """Knocks and clicks of the room (Poisson, ``room_event_rate_hz``): short resonant bursts
        ``room_event_db`` above the noise floor at a random pitch, heard as false onsets."""
        sr = self.sample_rate
        out = np.zeros(n_total)
        count = rng.poisson(self.config.room_event_rate_hz * n_total / sr)
        for _ in range(int(count)):
            start = int(rng.integers(0, max(1, n_total)))
            m = min(n_total - start, int(0.25 * sr))
            t = np.arange(m) / sr
            f = float(rng.uniform(80.0, 1500.0))
            amp = noise_rms * 10.0 ** (self.config.room_event_db / 20.0) * np.sqrt(2.0)
            burst = np.sin(2 * np.pi * f * t) * np.exp(-t / float(rng.uniform(0.02, 0.12)))
            out[start:start + m] += amp * (burst + 0.3 * rng.standard_normal(m) * np.exp(-t / 0.01))
        return out

    def _pluck(self, index: int, deflection_m: float, beta: float, m: int) -> np.ndarray:
        """The string's tone: damped partials, each a two-pole resonator's impulse response,
        summed in one pass by :func:`synthesis.partial_sum` (bit-identical to filtering an
        impulse per partial with ``scipy.signal.lfilter`` and adding them in order)."""
        from musician_guzheng_pr2.synthesis import partial_sum

        sr = self.sample_rate
        f0 = self.strings[index].frequency_hz
        n_partials = int(min(30, 9000.0 // f0))
        tau1 = float(np.clip(3.0 * (150.0 / f0) ** 0.5, 0.8, 4.0))
        numerators, a1, a2 = [], [], []
        for k in range(1, n_partials + 1):
            fk = k * f0 * np.sqrt(1.0 + 2e-4 * k * k)
            if fk >= 0.45 * sr:
                break
            amp = GAIN * deflection_m * np.sin(k * np.pi * beta) / (k * np.pi * beta * (1.0 - beta))
            if abs(amp) < 1e-7:
                continue
            tau = tau1 / (1.0 + 0.35 * (k - 1))
            r = np.exp(-1.0 / (tau * sr))
            w = 2 * np.pi * fk / sr
            numerators.append(amp * np.sin(w))
            a1.append(-2 * r * np.cos(w))
            a2.append(r * r)
        return partial_sum(np.array(numerators), np.array(a1), np.array(a2), m)

    def nominal_excitation(self, note: NoteEvent) -> Excitation:
        """A pluck at 35 % of the string whose deflection grows with the MIDI velocity."""
        pitch = int(note.pitch) if note.pitch is not None else self.strings[0].midi
        if pitch not in self._midi_index:
            pitch = min(self.notes, key=lambda m: abs(m - pitch))
        deflection = 0.0004 * 15.0 ** (float(np.clip(note.velocity, 1, 127)) / 127.0)
        return Excitation(note.onset_s, pitch, deflection, None, {"position": 0.35})

    def close(self) -> None:
        """Nothing to release: the URDF lives only while PyBullet loads it."""
