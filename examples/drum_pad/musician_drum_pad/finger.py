"""The robot: one finger on a hinge, driven by a position servo, striking down onto the pad."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from musician import Actuator, ModelPart

HINGE = "finger_hinge"
SERVO = "finger_servo"
REST_RAD = -0.5
"""Finger raised (positive angles turn the fingertip down)."""
CONTACT_RAD = 0.15
"""About where the fingertip meets the pad."""
STRIKE_S = 0.1
"""Longest strike phase before the servo returns to rest."""


def strength(command: Any) -> float:
    """A command (a float or a one-element array) as a strike strength in [0, 1]."""
    return float(np.clip(np.asarray(command, float).reshape(-1)[0], 0.0, 1.0))


class OneJointFinger(Actuator):
    """A 10 cm finger on a hinge 15 cm above the ground.

    A command is a strike strength in [0, 1]: the servo aims 0.05 to 0.5 rad past the pad, so a
    stronger command accelerates the finger harder. Like a drummer, it pulls back as soon as the
    finger bounces (its own joint velocity turns upward after moving down) or after ``STRIKE_S``.
    """

    control_period_s = 0.001

    def __init__(self, config) -> None:
        self.config = config
        self._last_elapsed_s = np.inf
        self._peak_velocity_rad_s = 0.0
        self._retracting = False

    @property
    def action_space(self):
        import gymnasium

        return gymnasium.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)

    def model(self) -> ModelPart:
        c = self.config
        body = f"""
    <body name="finger" pos="0 0 0.15">
      <joint name="{HINGE}" type="hinge" axis="0 1 0" damping="0.001"/>
      <geom name="finger_link" type="capsule" fromto="0 0 0 0.1 0 0" size="0.006" mass="0.02"
            contype="0" conaffinity="0"/>
      <geom name="finger_tip" type="sphere" pos="0.1 0 0" size="0.01" mass="0.01"/>
    </body>"""
        servo = (f'<position name="{SERVO}" joint="{HINGE}" kp="{c.finger_kp_n_m_rad}" '
                 f'kv="{c.finger_kv_n_m_s_rad}"/>')
        return ModelPart("one_joint_finger", mjcf={"worldbody": body, "actuator": servo})

    def reset(self, backend, rng: np.random.Generator) -> None:
        backend.set_joint_positions({HINGE: REST_RAD})
        backend.set_controls({SERVO: REST_RAD})
        self._last_elapsed_s, self._peak_velocity_rad_s, self._retracting = np.inf, 0.0, False

    def command_duration_s(self, command: Any) -> float:
        return 0.15

    def controls(self, command: Any, elapsed_s: float, backend) -> Mapping[str, float]:
        if elapsed_s < self._last_elapsed_s:  # a new command has started
            self._peak_velocity_rad_s, self._retracting = 0.0, False
        self._last_elapsed_s = elapsed_s
        velocity = float(backend.joint_state((HINGE,)).velocities[0])
        self._peak_velocity_rad_s = max(self._peak_velocity_rad_s, velocity)
        if (self._peak_velocity_rad_s > 1.0 and velocity < 0.0) or elapsed_s >= STRIKE_S:
            self._retracting = True  # bounced off the pad, or took too long
        if self._retracting:
            return {SERVO: REST_RAD}
        return {SERVO: CONTACT_RAD + 0.05 + 0.45 * strength(command)}

    def idle_controls(self, backend) -> Mapping[str, float]:
        return {SERVO: REST_RAD}
