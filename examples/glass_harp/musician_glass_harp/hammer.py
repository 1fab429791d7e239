"""The robot: a hammer on a hinge, on a carriage that slides along a rail over the glasses.

PyBullet names (see musician's ``docs/engines.md``): one URDF robot whose prismatic joint
``rail`` is a position motor (:attr:`ModelPart.position_motors`: its control is a target position
in m) and whose revolute joint ``hammer_hinge`` is driven by torque (its control is a torque in
N m, computed by :func:`musician.control.pd_torques`). Only the hammer's head collides.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from musician import Actuator, ModelPart
from musician.control import pd_torques

RAIL = "rail"
HINGE = "hammer_hinge"
HINGE_Z_M = 0.15
"""The hinge runs 15 cm above the ground; the arm is 10 cm long, the head 8 mm in radius."""
REST_RAD = -0.5
"""Hammer raised (positive angles turn the head down); the head clears the glasses."""
CONTACT_RAD = 0.22
"""About where the head meets a glass's rim."""
MOVE_S = 0.12
"""Time given to the carriage to reach its place before the strike, s."""
STRIKE_S = 0.1
"""Longest strike phase before the hammer returns to rest, s."""
FIXED_BASE = ('<inertial><mass value="0"/>'
              '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>')


def rail_half_m(config) -> float:
    """Half the rail's travel: half a spacing beyond the outer glasses, m."""
    return len(config.glass_notes) / 2 * config.glass_spacing_m


def slot_to_y_m(config, slot: float) -> float:
    """Carriage position (m) of a command's ``slot`` in [0, 1] (0: left end, 1: right end)."""
    half = rail_half_m(config)
    return -half + 2 * half * float(np.clip(slot, 0.0, 1.0))


def parse(command: Any) -> tuple[float, float]:
    """A command ``[slot, strength]`` as two floats in [0, 1]."""
    slot, strength = np.clip(np.asarray(command, float).reshape(-1)[:2], 0.0, 1.0)
    return float(slot), float(strength)


class RailHammer(Actuator):
    """A command ``[slot, strength]``: the carriage moves to ``slot`` along the rail, then the
    hammer aims 0.05 to 0.5 rad past the rim (harder for a stronger command) and pulls back as
    soon as it bounces, as drum_pad's finger does."""

    control_period_s = 0.001

    def __init__(self, config) -> None:
        self.config = config
        self._last_elapsed_s = np.inf
        self._peak_velocity_rad_s = 0.0
        self._retracting = False

    @property
    def action_space(self):
        import gymnasium

        return gymnasium.spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)

    def model(self) -> ModelPart:
        half = rail_half_m(self.config)
        urdf = f"""<?xml version="1.0"?>
<robot name="rail_hammer">
  <link name="rail_base">{FIXED_BASE}</link>
  <link name="carriage"><inertial><mass value="0.2"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <link name="hammer">
    <inertial><origin xyz="0.0667 0 0"/><mass value="0.03"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="3.3e-5" iyz="0" izz="3.3e-5"/></inertial>
    <collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.008"/></geometry></collision>
  </link>
  <joint name="{RAIL}" type="prismatic"><parent link="rail_base"/><child link="carriage"/>
    <axis xyz="0 1 0"/><limit lower="{-half}" upper="{half}" effort="1000" velocity="10"/></joint>
  <joint name="{HINGE}" type="revolute"><parent link="carriage"/><child link="hammer"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="100"/></joint>
</robot>"""

        def build(client_id: int) -> None:
            from musician_backends import import_pybullet, load_urdf_string

            pybullet = import_pybullet()
            uid = load_urdf_string(client_id, urdf, (0.0, 0.0, HINGE_Z_M))
            for j in range(pybullet.getNumJoints(uid, physicsClientId=client_id)):
                pybullet.changeDynamics(uid, j, linearDamping=0.0, angularDamping=0.0,
                                        physicsClientId=client_id)

        return ModelPart("rail_hammer", pybullet=build,
                         position_motors={RAIL: self.config.rail_force_n})

    def reset(self, backend, rng: np.random.Generator) -> None:
        backend.set_joint_positions({HINGE: REST_RAD, RAIL: 0.0})
        backend.set_controls({RAIL: 0.0})
        self._last_elapsed_s, self._peak_velocity_rad_s, self._retracting = np.inf, 0.0, False

    def command_duration_s(self, command: Any) -> float:
        return MOVE_S + 0.18

    def _hammer(self, backend, target_rad: float) -> dict[str, float]:
        c = self.config
        return pd_torques(backend.joint_state((HINGE,)), {HINGE: target_rad}, kp=c.hammer_kp_n_m_rad,
                          kd=c.hammer_kd_n_m_s_rad, max_torque=c.hammer_max_torque_n_m)

    def controls(self, command: Any, elapsed_s: float, backend) -> Mapping[str, float]:
        slot, strength = parse(command)
        if elapsed_s < self._last_elapsed_s:  # a new command has started
            self._peak_velocity_rad_s, self._retracting = 0.0, False
        self._last_elapsed_s = elapsed_s
        out = {RAIL: slot_to_y_m(self.config, slot)}
        if elapsed_s < MOVE_S:
            return {**out, **self._hammer(backend, REST_RAD)}
        velocity = float(backend.joint_state((HINGE,)).velocities[0])
        self._peak_velocity_rad_s = max(self._peak_velocity_rad_s, velocity)
        if (self._peak_velocity_rad_s > 1.0 and velocity < 0.0) or elapsed_s >= MOVE_S + STRIKE_S:
            self._retracting = True  # bounced off the rim, or took too long
        target = REST_RAD if self._retracting else CONTACT_RAD + 0.05 + 0.45 * strength
        return {**out, **self._hammer(backend, target)}

    def idle_controls(self, backend) -> Mapping[str, float]:
        return self._hammer(backend, REST_RAD)
