"""The tendon-driven hand and its Hill-type motor activations (paper 000, Fig. 3-4, Eq. 1-2).

Four fingers, one above each of the paper's four keys (on a wider keyboard the hand rides a rail,
rail.py, and each finger plays the key it is carried over). Each finger has a proximal and a distal phalanx on hinge joints
(flexion is positive rotation about y, which brings the tip down onto the key), a passive extension
spring on each joint, a foam fingertip (a soft sphere contact, ``fingertip_solref``) and a flexor
tendon (a MuJoCo fixed tendon whose joint coefficients are the moment arms r of Eq. 2). A DC motor
(a MuJoCo ``general`` actuator on the tendon with ``gear = F0`` and a first-order lag for its electrical and
mechanical time constant) pulls the tendon: the joint torques are ``T = r F0 a`` (Eq. 2) with
``a`` the normalised activation in [0, 1].

Activation profiles (Fig. 4A): profile i rises exponentially toward its plateau ``K_i`` with time
constant ``tau_i`` for ``hold_s`` seconds, then falls exponentially (``fall_tau_s``):

    a(t) = level K_i (1 - exp(-t / tau_i))                     0 <= t < hold_s
    a(t) = a(hold_s) exp(-(t - hold_s) / fall_tau_s)           t >= hold_s

Commands: a :class:`Press` (one finger, one profile, one level; one babbling action of
``action_s``) or an :class:`ActivationSequence` (the generator's A(t) for all four fingers, Eq. 7).
A bare 4-vector in [0, 1] (an element of :attr:`HandActuator.action_space`) gives the plateaus of
the four motors for one action, with the fastest profile's rise time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from musician.errors import ConfigError
from musician.interfaces import Actuator, ModelPart, PhysicsBackend

from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.hardware import (
    HandHardware,
    TrialNoise,
    apply_hand,
    draw_hand,
    press_starts,
    realistic,
)
from musician_piano_hand.instrument import key_y_m
from musician_piano_hand.joint_reader import JointReader
from musician_piano_hand.key_sensor import key_joints, key_sensor_names
from musician_piano_hand import rail

N_FINGERS = 4
MOTORS = tuple(f"motor{i}" for i in range(N_FINGERS))
"""Actuator names (Fig. 3B: Motor0-3); finger i rests above key i (C3, D3, E3, F3)."""
_MOTORS_OFF: dict[str, float] = dict.fromkeys(MOTORS, 0.0)
"""Every motor at 0, in :data:`MOTORS` order: copied (faster than building it) each control
period; never handed out itself."""
SENSED_JOINTS = tuple(f"mcp{i}" for i in range(N_FINGERS))
"""Joints the hand senses (its proximal joints)."""

PROXIMAL_ARM_M = 0.010
DISTAL_ARM_M = 0.007
"""Tendon moment arms r (Eq. 2) at the proximal and distal joints."""
PIP_MAX_RAD = 0.5
"""Flexion range of the distal joint (a fingertip curled further would hook the key down)."""


@dataclass(frozen=True)
class Press:
    """One babbling action: finger ``finger`` (0-3) runs profile ``profile`` (0-3) at ``level``;
    on the rail (rail.py) with the hand held at ``position`` over key ``key`` (index)."""

    finger: int
    profile: int
    level: float
    position: Any = None
    key: int | None = None

    @property
    def key_index(self) -> int:
        """The key (note class) the press sounds: ``key``, or the paper's finger i over key i."""
        return self.finger if self.key is None else self.key


@dataclass(frozen=True, eq=False)
class ActivationSequence:
    """Activations A(t) of the four motors: ``values`` (frames x 4) every ``period_s`` seconds."""

    values: np.ndarray
    period_s: float
    rail: np.ndarray | None = None
    """With the rail: the carriage's reference (frames x 3: y, x, z in metres, rail.py)."""

    @property
    def duration_s(self) -> float:
        """Length in seconds."""
        return len(self.values) * self.period_s


def profile_activation(t_s: np.ndarray | float, k: float, tau_s: float, hold_s: float,
                       fall_tau_s: float) -> np.ndarray:
    """The Hill-type activation profile (Fig. 4A) at times ``t_s`` after its start (0 before)."""
    if isinstance(t_s, float):  # the control loop's scalar case, without numpy's overhead
        if t_s < 0:
            return np.float64(0.0)
        rise_s = k * (1.0 - math.exp(-min(t_s, hold_s) / tau_s))
        return np.float64(rise_s * math.exp(-max(0.0, t_s - hold_s) / fall_tau_s))
    t = np.asarray(t_s, dtype=float)
    rise = k * (1.0 - np.exp(-np.clip(t, 0.0, hold_s) / tau_s))
    fall = np.exp(-np.maximum(0.0, t - hold_s) / fall_tau_s)
    return np.where(t < 0, 0.0, rise * fall)


class HandActuator(Actuator):
    """Four tendon-driven fingers pulled by four motors."""

    def __init__(self, config: PianoHandConfig) -> None:
        self.config = config
        self.control_period_s = float(config.control_period_s)
        self.hardware: HandHardware | None = None
        """This hand's motors and tendons (``None`` with the ``ideal`` hardware)."""
        self._noise: TrialNoise | None = None
        self._running: Any = None
        self._last_elapsed_s = 0.0
        self._delays: Any = None
        self._press_index: Any = None
        self._gains: Any = None
        self._press_scalars: Any = None
        self._sequence_lists: Any = None
        self._reader: JointReader | None = None
        self._sensed_backend: Any = None
        """``self._reader``'s backend (``None``: no reader yet)."""
        self._read_sensors: Any = None
        """``self._reader``'s :meth:`~JointReader.values_reader` (what :meth:`sense_values`
        gives)."""
        self._sensed_joints = SENSED_JOINTS + key_joints(config)
        angles, speeds = key_sensor_names(config)
        self._sensor_names = SENSED_JOINTS + angles + speeds
        self.rail = rail.has_rail(config)
        """Whether the hand rides the rail (more keys than its fingers cover, rail.py)."""
        self._rail_ref = rail.axes_m(rail.home(config), config) if self.rail else None

    @property
    def action_space(self):
        """One frame of motor activations, each in [0, 1]."""
        import gymnasium

        return gymnasium.spaces.Box(0.0, 1.0, shape=(N_FINGERS,), dtype=np.float32)

    def profile(self, index: int, level: float, t_s: np.ndarray | float,
                hold_s: float | None = None) -> np.ndarray:
        """Activation of profile ``index`` (0-3) scaled by ``level`` at ``t_s`` after its start,
        rising for ``hold_s`` (default: the config's) before it falls."""
        c = self.config
        hold = c.hold_s if hold_s is None else hold_s
        return level * profile_activation(t_s, c.profiles_k[index], c.profiles_tau_s[index],
                                          hold, c.fall_tau_s)

    def model(self) -> ModelPart:
        """MJCF of the hand: palm, four two-phalanx fingers, flexor tendons and motors."""
        c = self.config
        k = c.finger_stiffness_nm_per_rad
        solref = f"{c.fingertip_solref[0]} {c.fingertip_solref[1]}"
        fingers, tendons, motors = [], [], []
        for i in range(N_FINGERS):
            y = key_y_m(i, c)
            fingers.append(
                f'<body name="proximal{i}" pos="0.07 {y:.5f} 0.035" gravcomp="1">'
                f'<joint name="mcp{i}" type="hinge" axis="0 1 0" limited="true" range="0 1.2" '
                f'stiffness="{k}" springref="-0.15" damping="0.002" armature="0.00005"/>'
                f'<geom type="capsule" fromto="0 0 0 0.04 0 -0.01" size="0.0075" mass="0.012" '
                f'contype="0" conaffinity="0" rgba="0.6 0.6 0.65 1"/>'
                f'<body name="distal{i}" pos="0.04 0 -0.01" gravcomp="1">'
                f'<joint name="pip{i}" type="hinge" axis="0 1 0" limited="true" range="0 {PIP_MAX_RAD}" '
                f'stiffness="{k}" springref="-0.15" damping="0.002" armature="0.00005"/>'
                f'<geom type="capsule" fromto="0 0 0 0.024 0 -0.011" size="0.0065" mass="0.008" '
                f'contype="0" conaffinity="0" rgba="0.6 0.6 0.65 1"/>'
                f'<geom name="fingertip{i}" type="sphere" pos="0.025 0 -0.013" size="0.007" '
                f'mass="0.003" contype="2" conaffinity="1" condim="3" friction="0.8" '
                f'solref="{solref}" solimp="0.6 0.95 0.004" rgba="0.2 0.5 0.9 1"/>'
                f'</body></body>')
            tendons.append(f'<fixed name="flexor{i}"><joint joint="mcp{i}" coef="{PROXIMAL_ARM_M}"/>'
                           f'<joint joint="pip{i}" coef="{DISTAL_ARM_M}"/></fixed>')
            motors.append(f'<general name="{MOTORS[i]}" tendon="flexor{i}" gear="{c.motor_force_n}" '
                          f'ctrllimited="true" ctrlrange="0 1" dyntype="filter" gainprm="1" '
                          f'dynprm="{c.motor_time_constant_s}"/>')
        palm = ('<geom name="palm" type="box" pos="0.05 0 0.05" size="0.025 0.05 0.01" '
                'contype="0" conaffinity="0" rgba="0.3 0.3 0.35 1"/>')
        bodies = palm + "".join(fingers)
        if self.rail:
            bodies, rail_motors = rail.carriage_mjcf(bodies, c)
            motors.append(rail_motors)
        return ModelPart(name="tendon-driven hand" + (" on a rail" if self.rail else ""),
                         mjcf={"worldbody": bodies, "tendon": "".join(tendons),
                               "actuator": "".join(motors)},
                         instability_hints=("finger_stiffness_nm_per_rad", "motor_force_n"))

    def reset(self, backend: PhysicsBackend, rng: np.random.Generator) -> None:
        """Realistic hardware: the first reset draws this hand's motors and tendons from ``rng``
        (the run's seed) and writes them into the model; every reset starts the take's own
        press-to-press noise from ``rng``."""
        self._use_reader(JointReader(backend, self._sensed_joints))
        if self.rail:
            self._rail_ref = rail.axes_m(rail.home(self.config), self.config)
        if not realistic(self.config):
            return
        if self.hardware is None:
            self.hardware = draw_hand(self.config, rng, N_FINGERS)
        apply_hand(self.hardware, backend, MOTORS, [f"flexor{i}" for i in range(N_FINGERS)])
        self._noise = TrialNoise(self.config, rng)
        self._running = None

    # -- commands ------------------------------------------------------------------------------

    def command_duration_s(self, command: Any) -> float:
        """Length of a command (s); on the realistic hardware a sequence runs on for its
        latest press's latency and slack."""
        extra = 0.0
        if self.hardware is not None and isinstance(command, ActivationSequence):
            extra = (self.config.control_latency_s + 4 * self.config.control_jitter_s
                     + float(self.hardware.slack_delay_s.max()))
        if isinstance(command, ActivationSequence):
            return command.duration_s + extra
        if isinstance(command, rail.Move):
            return max(self.config.action_s, rail.move_s(command.start, command.end, self.config))
        return self.config.action_s

    def activations(self, command: Any, elapsed_s: float) -> np.ndarray:
        """The four motor activations ``elapsed_s`` seconds into ``command``."""
        a = np.zeros(N_FINGERS)
        if isinstance(command, rail.Move):
            return a
        if isinstance(command, Press):
            a[command.finger] = float(self.profile(command.profile, command.level, elapsed_s))
        elif isinstance(command, ActivationSequence):
            frame = int(elapsed_s / command.period_s + 1e-9)
            if 0 <= frame < len(command.values):
                a = np.asarray(command.values[frame], float)
        else:
            vec = np.asarray(command, float).reshape(-1)
            if vec.shape != (N_FINGERS,):
                raise ConfigError(f"a hand command needs {N_FINGERS} activations, got {vec.shape}")
            c = self.config
            a = vec * profile_activation(elapsed_s, 1.0, min(c.profiles_tau_s), c.hold_s,
                                         c.fall_tau_s)
        return np.clip(a, 0.0, 1.0)

    def controls(self, command: Any, elapsed_s: float, backend: PhysicsBackend) -> Mapping[str, float]:
        if type(command) is Press and not self.rail and self._noise is not None \
                and self.hardware is not None:  # babbling's case, straight to it
            return self._realistic_press(command, elapsed_s)
        if self.rail:
            out = dict(self._finger_controls(command, elapsed_s, backend))
            out.update(self._rail_controls(command, elapsed_s))
            return out
        return self._finger_controls(command, elapsed_s, backend)

    def _rail_controls(self, command: Any, elapsed_s: float) -> dict[str, float]:
        """The carriage servos' references (m): a move's profile, a press's position, a
        sequence's track; otherwise where the hand was last sent."""
        c = self.config
        if isinstance(command, rail.Move):
            self._rail_ref = rail.move_reference(command.start, command.end, elapsed_s, c)
        elif isinstance(command, Press) and command.position is not None:
            self._rail_ref = rail.axes_m(command.position, c)
        elif isinstance(command, ActivationSequence) and command.rail is not None:
            frame = min(max(int(elapsed_s / command.period_s + 1e-9), 0), len(command.rail) - 1)
            self._rail_ref = tuple(float(v) for v in command.rail[frame])
        return dict(zip(rail.AXES, self._rail_ref))

    def _finger_controls(self, command: Any, elapsed_s: float,
                         backend: PhysicsBackend) -> Mapping[str, float]:
        if self.hardware is None or self._noise is None:
            a = self.activations(command, elapsed_s)
        elif isinstance(command, Press):
            return self._realistic_press(command, elapsed_s)
        elif isinstance(command, ActivationSequence):
            return self._realistic_sequence(command, elapsed_s)
        else:
            a = self._realistic_activations(command, elapsed_s)
        return {m: float(v) for m, v in zip(MOTORS, a)}

    def _realistic_press(self, command: Press, elapsed_s: float) -> dict[str, float]:
        """:meth:`_realistic_activations` of a babbling press in plain floats (it runs every
        control period): only the pressing finger moves, late by its latency and slack."""
        if command is not self._running or elapsed_s < self._last_elapsed_s:
            self._start(command)
        self._last_elapsed_s = elapsed_s
        delay, slack, gain, motor, k, tau, hold, fall, level = self._press_scalars
        out = _MOTORS_OFF.copy()
        t = elapsed_s - delay - slack
        if t >= 0:  # the Hill profile of profile_activation, the same operations in plain floats
            # (min/max of two written out as the comparisons they make, NaN included; each
            # clip to [0, 1] as two tests: a value inside is left as it is)
            exp = math.exp
            rise = k * (1.0 - exp(-(hold if hold < t else t) / tau))
            after = t - hold
            a = level * (rise * exp(-(after if after > 0.0 else 0.0) / fall))
            if a < 0.0:
                a = 0.0
            elif a > 1.0:
                a = 1.0
            a = a * gain
            if a < 0.0:
                a = 0.0
            elif a > 1.0:
                a = 1.0
            out[motor] = a
        return out

    def _realistic_sequence(self, command: ActivationSequence, elapsed_s: float) -> dict[str, float]:
        """:meth:`_realistic_activations` of an activation sequence in plain floats (the same
        operations in the same order, on lists cached when the sequence starts)."""
        if command is not self._running or elapsed_s < self._last_elapsed_s:
            self._start(command)
        self._last_elapsed_s = elapsed_s
        values, press_index, delays, gains, slack, period, latency = self._sequence_lists
        last = len(values) - 1
        out = {}
        for i, motor in enumerate(MOTORS):
            first = min(max(int((elapsed_s - latency - slack[i]) / period + 1e-9), 0), max(last, 0))
            press = press_index[first][i]
            delay, gain = (delays[press][i], gains[press][i]) if press >= 0 else (0.0, 1.0)
            late = elapsed_s - delay - slack[i]
            frame = min(max(int(late / period + 1e-9), 0), max(last, 0))
            a = values[min(frame, last)][i] if late >= 0 else 0.0
            out[motor] = float(min(max(a * gain, 0.0), 1.0))
        return out

    def _realistic_activations(self, command: Any, elapsed_s: float) -> np.ndarray:
        """What the motors get ``elapsed_s`` into ``command`` on the real hardware: each press
        late by its control latency plus its tendon's slack take-up, scaled by its trial error."""
        if command is not self._running or elapsed_s < self._last_elapsed_s:
            self._start(command)
        self._last_elapsed_s = elapsed_s
        slack = self.hardware.slack_delay_s
        if isinstance(command, ActivationSequence):
            values, period = command.values, command.period_s
            first = self._frame(elapsed_s - self.config.control_latency_s - slack, period, len(values))
            press = self._press_index[first, np.arange(N_FINGERS)]
            ok = press >= 0
            delay = np.where(ok, self._delays[np.maximum(press, 0), np.arange(N_FINGERS)], 0.0)
            gain = np.where(ok, self._gains[np.maximum(press, 0), np.arange(N_FINGERS)], 1.0)
            frame = self._frame(elapsed_s - delay - slack, period, len(values))
            inside = (elapsed_s - delay - slack >= 0) & (frame < len(values))
            a = np.where(inside, values[np.minimum(frame, len(values) - 1), np.arange(N_FINGERS)], 0.0)
            return np.clip(a * gain, 0.0, 1.0)
        late = elapsed_s - self._delays - slack
        if isinstance(command, Press):  # only the pressing finger moves
            a = np.zeros(N_FINGERS)
            t = float(late[command.finger])
            if t >= 0:
                a[command.finger] = self.activations(command, t)[command.finger]
        else:
            a = np.array([self.activations(command, float(t))[i] if t >= 0 else 0.0
                          for i, t in enumerate(late)])
        return np.clip(a * self._gains, 0.0, 1.0)

    def _start(self, command: Any) -> None:
        """Draw the latency and activation error of each press of a command that starts now."""
        self._running = command
        if isinstance(command, ActivationSequence):
            self._press_index = press_starts(np.asarray(command.values))
            n = int(self._press_index.max()) + 1 if self._press_index.size else 0
            self._delays = self._noise.latency_s((max(n, 1), N_FINGERS))
            self._gains = self._noise.gain((max(n, 1), N_FINGERS))
            self._sequence_lists = (np.asarray(command.values, float).tolist(),
                                    self._press_index.tolist(), self._delays.tolist(),
                                    self._gains.tolist(), self.hardware.slack_delay_s.tolist(),
                                    float(command.period_s), float(self.config.control_latency_s))
        else:
            self._delays = np.full(N_FINGERS, float(self._noise.latency_s()))
            self._gains = np.full(N_FINGERS, float(self._noise.gain()))
            if not isinstance(command, Press):
                return
            c, f = self.config, command.finger
            self._press_scalars = (float(self._delays[f]), float(self.hardware.slack_delay_s[f]),
                                   float(self._gains[f]), MOTORS[f],
                                   float(c.profiles_k[command.profile]),
                                   float(c.profiles_tau_s[command.profile]), float(c.hold_s),
                                   float(c.fall_tau_s), float(command.level))

    @staticmethod
    def _frame(t_s: np.ndarray, period_s: float, n: int) -> np.ndarray:
        """Frame index of times ``t_s`` in a sequence of ``n`` frames (clipped to 0..n-1)."""
        return np.clip((np.asarray(t_s) / period_s + 1e-9).astype(int), 0, max(n - 1, 0))

    def idle_controls(self, backend: PhysicsBackend) -> Mapping[str, float]:
        """Motors off: the springs extend the fingers; the carriage stays where it was sent."""
        out = _MOTORS_OFF.copy()
        if self.rail:
            out.update(zip(rail.AXES, self._rail_ref))
        return out

    def sense(self, backend: PhysicsBackend) -> Mapping[str, float]:
        """Proximal joint angles (rad), the hand's own proprioception, and each key's hinge
        angle (rad) and angular speed (rad/s), the keyboard's key sensors (key_sensor.py)."""
        return dict(zip(self._sensor_names, self.sense_values(backend)))

    @property
    def sensor_names(self) -> tuple[str, ...]:
        """The names of :meth:`sense`'s readings, in order (the World records
        :meth:`sense_values` under them)."""
        return self._sensor_names

    def sense_values(self, backend: PhysicsBackend) -> list[float]:
        """:meth:`sense`'s values, in the order of :attr:`sensor_names`."""
        if backend is not self._sensed_backend:  # also before the first reader
            self._use_reader(JointReader(backend, self._sensed_joints))
        return self._read_sensors()

    def _use_reader(self, reader: JointReader) -> None:
        """Sense through ``reader`` from now on."""
        self._reader = reader
        self._sensed_backend = reader.backend
        self._read_sensors = reader.values_reader(len(SENSED_JOINTS))


