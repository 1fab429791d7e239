"""Real hardware: how one tendon hand and one keyboard differ from their drawings (issue 14).

The paper's hand (seed 000, Methods) is four DC motors pulling four tendons through a custom
NI-DAQmx control loop; no two of its fingers and no two presses are alike. With
``hardware = "realistic"`` (the default) the simulation draws, from the run's seed:

once per robot (:class:`HandHardware`, :class:`KeyboardHardware`, drawn at the world's first
reset from the generator the run's seed started, and kept for the whole run: babbling and
performance are the same robot):

- each motor's time constant (lognormal around ``motor_time_constant_s``) and strength
  (normal around ``motor_force_n``);
- each tendon's Coulomb friction (MuJoCo ``tendon_frictionloss``) and slack (the motor reels it
  in before the tendon pulls: a take-up delay of ``slack / take_up_speed``);
- each key's spring preload and hinge friction (MuJoCo ``qpos_spring`` and ``dof_frictionloss``);

once per press (:class:`TrialNoise`, drawn from the take's generator, so a take replays
exactly under the same seed):

- the control latency from command to motor (a mean plus Gaussian jitter);
- a multiplicative activation error of the whole press.

With ``hardware = "ideal"`` nothing is drawn and nothing changes: the behaviour before issue 14
(every finger and key as drawn, presses exact, zero latency), for debugging.

The magnitudes and their sources are documented on the config fields
(:class:`~musician_piano_hand.config.PianoHandConfig`, section "real hardware").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from musician_piano_hand.config import PianoHandConfig


@dataclass(frozen=True)
class HandHardware:
    """One hand's fingers as built: per finger (arrays of 4)."""

    motor_time_constant_s: np.ndarray
    motor_force_n: np.ndarray
    tendon_friction_n: np.ndarray
    slack_delay_s: np.ndarray
    """Time the motor needs to reel in the tendon's slack before it pulls (s)."""


@dataclass(frozen=True)
class KeyboardHardware:
    """One keyboard's keys as built: per key (arrays of 4)."""

    preload_rad: np.ndarray
    friction_nm: np.ndarray
    """Coulomb friction about the key's hinge (N m)."""


def realistic(config: PianoHandConfig) -> bool:
    """True unless the config asks for the ``ideal`` hardware."""
    return config.hardware == "realistic"


def draw_hand(config: PianoHandConfig, rng: np.random.Generator, n: int = 4) -> HandHardware:
    """The fingers of one hand, drawn from ``rng``."""
    c = config
    tau = c.motor_time_constant_s * np.exp(rng.normal(0.0, c.motor_time_constant_spread, n))
    force = c.motor_force_n * np.clip(1.0 + rng.normal(0.0, c.motor_strength_spread, n), 0.5, 1.5)
    friction = c.tendon_friction_n * rng.uniform(1 - c.tendon_friction_spread,
                                                 1 + c.tendon_friction_spread, n)
    slack = rng.uniform(0.0, c.tendon_slack_max_m, n)
    return HandHardware(tau, force, friction, slack / c.tendon_take_up_speed_m_s)


def draw_keyboard(config: PianoHandConfig, rng: np.random.Generator, n: int = 4) -> KeyboardHardware:
    """The keys of one keyboard, drawn from ``rng``."""
    c = config
    preload = c.key_preload_rad * np.clip(1.0 + rng.normal(0.0, c.key_preload_spread, n), 0.2, 2.0)
    friction_n = c.key_friction_n * rng.uniform(1 - c.key_friction_spread,
                                                1 + c.key_friction_spread, n)
    return KeyboardHardware(preload, friction_n * c.key_length_m)


def apply_hand(hand: HandHardware, backend: Any, motors: Sequence[str],
               tendons: Sequence[str]) -> None:
    """Write the drawn motors and tendons into the loaded MuJoCo model (absolute values, so
    applying twice changes nothing)."""
    import mujoco

    model, _ = backend.native
    for i, (motor, tendon) in enumerate(zip(motors, tendons)):
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, motor)
        t = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, tendon)
        model.actuator_dynprm[a, 0] = hand.motor_time_constant_s[i]
        model.actuator_gear[a, 0] = hand.motor_force_n[i]
        model.tendon_frictionloss[t] = hand.tendon_friction_n[i]


def apply_keyboard(keys: KeyboardHardware, backend: Any, joints: Sequence[str]) -> None:
    """Write the drawn key springs and hinge friction into the loaded MuJoCo model, then
    recompute the state (the keys rest against their top stops either way)."""
    import mujoco

    model, data = backend.native
    for i, joint in enumerate(joints):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        model.qpos_spring[model.jnt_qposadr[j]] = -keys.preload_rad[i]
        model.dof_frictionloss[model.jnt_dofadr[j]] = keys.friction_nm[i]
    mujoco.mj_forward(model, data)


class TrialNoise:
    """Per-press latency and activation error of one take (drawn from the take's generator)."""

    def __init__(self, config: PianoHandConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = np.random.default_rng(rng.integers(2**63 - 1))

    def latency_s(self, size: int | None = None) -> np.ndarray | float:
        """Command-to-motor latencies (s, never negative)."""
        c = self.config
        return np.maximum(0.0, c.control_latency_s + self.rng.normal(0.0, c.control_jitter_s, size))

    def gain(self, size: int | None = None) -> np.ndarray | float:
        """Multiplicative activation errors of whole presses (never negative)."""
        return np.maximum(0.0, 1.0 + self.rng.normal(0.0, self.config.activation_noise, size))


def press_starts(values: np.ndarray) -> np.ndarray:
    """Index (frames x fingers) of the press each frame of an activation sequence belongs to:
    a press starts where a finger's activation rises from zero; -1 before a finger's first."""
    active = values > 0
    starts = active & ~np.vstack([np.zeros((1, values.shape[1]), bool), active[:-1]])
    return np.cumsum(starts, axis=0) - 1
