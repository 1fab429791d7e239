"""The shared test scene of both backends: a spring-loaded hinged key struck by a falling striker.

Geometry (SI units, world z up):

- The **key** is a box lever 0.2 m x 0.02 m x 0.01 m of mass 0.1 kg, hinged at its back end
  (joint ``key_hinge``, axis +y, at ``(0, 0, 0.1)``); a positive angle moves the front end down.
  A return spring of stiffness ``spring_n_m_rad`` with damping ``damping_n_m_s_rad`` holds it;
  the spring's rest angle is chosen so that the key alone rests at 0 rad (gravity compensated).
  The bottom stop is the joint's upper limit ``stop_rad``.
- The **striker** is a sphere of radius 0.01 m and mass 0.05 kg on a vertical slide (joint
  ``striker_slide``, +z), starting ``drop_height_m`` above the key's top face at
  ``x = 0.15 m``; it falls under gravity (or is pushed by a force on ``striker_slide``).

:func:`key_scene` returns a :class:`~musician.ModelPart` with both an MJCF description and a
PyBullet builder (URDF); :func:`strike` runs one drop and measures key travel and timing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musician.interfaces import JointSpring, ModelPart, PhysicsBackend

KEY_LENGTH_M = 0.2
KEY_WIDTH_M = 0.02
KEY_THICKNESS_M = 0.01
KEY_MASS_KG = 0.1
HINGE_HEIGHT_M = 0.1
STRIKER_RADIUS_M = 0.01
STRIKER_MASS_KG = 0.05
STRIKE_X_M = 0.15
GRAVITY_M_S2 = 9.81
CONTACT_SOLREF = "0.002 3"
"""MuJoCo ``solref`` of the striker (time constant 2 ms, damping ratio 3): a stiff, inelastic
contact like PyBullet's rigid one with zero restitution. MuJoCo's default (20 ms, 1) is softer
and gives about 7 % more key travel and an 8 ms later peak on this scene."""


@dataclass(frozen=True)
class StrikeResult:
    """What one drop of the striker did to the key."""

    first_contact_s: float | None
    """Time of the first key-striker contact, in seconds (None: no contact)."""
    max_angle_rad: float
    """Largest key angle (travel) over the run, in radians."""
    max_angle_time_s: float
    """When the largest angle happened, in seconds."""
    max_force_n: float
    """Largest contact normal force over the run, in newtons."""
    angles_rad: np.ndarray
    """Key angle after every step, in radians."""


def _box_inertia(mass_kg: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (mass_kg * (sy ** 2 + sz ** 2) / 12.0, mass_kg * (sx ** 2 + sz ** 2) / 12.0,
            mass_kg * (sx ** 2 + sy ** 2) / 12.0)


def spring_rest_rad(spring_n_m_rad: float) -> float:
    """Rest angle (rad) of the return spring that makes the key alone balance at 0 rad."""
    return -KEY_MASS_KG * GRAVITY_M_S2 * (KEY_LENGTH_M / 2.0) / spring_n_m_rad


FIXED_BASE_INERTIAL = ('<inertial><mass value="0"/>'
                       '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>')
"""A massless inertial for fixed URDF bases (silences PyBullet's "no inertial data" warning)."""

STRIKER_KP_N_M = 2000.0
"""Stiffness of the striker's MuJoCo position actuator (N/m) in ``driven`` mode."""
STRIKER_KV_N_S_M = 20.0
"""Damping of that actuator (N s/m): critical for the striker's mass."""
STRIKER_MAX_FORCE_N = 20.0
"""Maximum force of the striker's PyBullet position motor (N) in ``driven`` mode."""


def key_scene(drop_height_m: float = 0.03, spring_n_m_rad: float = 10.0,
              damping_n_m_s_rad: float = 0.01, stop_rad: float = 0.1,
              driven: bool = False) -> ModelPart:
    """The key-and-striker scene for both engines (see the module docstring).

    The control ``striker_slide`` works on both engines: a force (N) on the slide when
    ``driven`` is false (MuJoCo ``<motor>``; PyBullet joint force), a target slide position (m,
    0 = start, negative = down) when ``driven`` is true (MuJoCo ``<position>``; PyBullet
    position motor).
    """
    half = (KEY_LENGTH_M / 2.0, KEY_WIDTH_M / 2.0, KEY_THICKNESS_M / 2.0)
    ixx, iyy, izz = _box_inertia(KEY_MASS_KG, KEY_LENGTH_M, KEY_WIDTH_M, KEY_THICKNESS_M)
    i_ball = 0.4 * STRIKER_MASS_KG * STRIKER_RADIUS_M ** 2
    striker_z = HINGE_HEIGHT_M + half[2] + STRIKER_RADIUS_M + drop_height_m
    rest = spring_rest_rad(spring_n_m_rad)
    lower = -0.5
    mjcf_body = f"""
    <body name="key" pos="0 0 {HINGE_HEIGHT_M}">
      <joint name="key_hinge" type="hinge" axis="0 1 0" range="{lower} {stop_rad}"
             stiffness="{spring_n_m_rad}" springref="{rest}" damping="{damping_n_m_s_rad}"
             solreflimit="{CONTACT_SOLREF}"/>
      <inertial pos="{half[0]} 0 0" mass="{KEY_MASS_KG}" diaginertia="{ixx} {iyy} {izz}"/>
      <geom name="key_geom" type="box" pos="{half[0]} 0 0" size="{half[0]} {half[1]} {half[2]}"/>
    </body>
    <body name="striker" pos="{STRIKE_X_M} 0 {striker_z}">
      <joint name="striker_slide" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{STRIKER_MASS_KG}" diaginertia="{i_ball} {i_ball} {i_ball}"/>
      <geom name="striker_geom" type="sphere" size="{STRIKER_RADIUS_M}"
            solref="{CONTACT_SOLREF}"/>
    </body>"""
    if driven:
        mjcf_actuator = (f'<position name="striker_slide" joint="striker_slide" '
                         f'kp="{STRIKER_KP_N_M}" kv="{STRIKER_KV_N_S_M}"/>')
        motors = {"striker_slide": STRIKER_MAX_FORCE_N}
    else:
        mjcf_actuator = '<motor name="striker_slide" joint="striker_slide" gear="1"/>'
        motors = {}

    key_urdf = f"""<?xml version="1.0"?>
<robot name="key_robot">
  <link name="key_base">{FIXED_BASE_INERTIAL}</link>
  <link name="key">
    <inertial><origin xyz="{half[0]} 0 0"/><mass value="{KEY_MASS_KG}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>
    <collision><origin xyz="{half[0]} 0 0"/>
      <geometry><box size="{KEY_LENGTH_M} {KEY_WIDTH_M} {KEY_THICKNESS_M}"/></geometry></collision>
  </link>
  <joint name="key_hinge" type="revolute">
    <parent link="key_base"/><child link="key"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="{lower}" upper="{stop_rad}" effort="1000" velocity="1000"/>
  </joint>
</robot>"""
    striker_urdf = f"""<?xml version="1.0"?>
<robot name="striker_robot">
  <link name="striker_base">{FIXED_BASE_INERTIAL}</link>
  <link name="striker">
    <inertial><origin xyz="0 0 0"/><mass value="{STRIKER_MASS_KG}"/>
      <inertia ixx="{i_ball}" ixy="0" ixz="0" iyy="{i_ball}" iyz="0" izz="{i_ball}"/></inertial>
    <collision><geometry><sphere radius="{STRIKER_RADIUS_M}"/></geometry></collision>
  </link>
  <joint name="striker_slide" type="prismatic">
    <parent link="striker_base"/><child link="striker"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="1000" velocity="1000"/>
  </joint>
</robot>"""

    def build(client_id: int) -> None:
        from musician_backends.pybullet_backend import import_pybullet, load_urdf_string

        pybullet = import_pybullet()

        for urdf, position in ((key_urdf, (0.0, 0.0, HINGE_HEIGHT_M)),
                               (striker_urdf, (STRIKE_X_M, 0.0, striker_z))):
            uid = load_urdf_string(client_id, urdf, position)
            # PyBullet damps link velocities by default (0.04); MuJoCo does not.
            pybullet.changeDynamics(uid, 0, linearDamping=0.0, angularDamping=0.0,
                                    physicsClientId=client_id)

    return ModelPart(
        name="key_scene",
        mjcf={"worldbody": mjcf_body, "actuator": mjcf_actuator},
        pybullet=build,
        joint_springs={"key_hinge": JointSpring(spring_n_m_rad, damping_n_m_s_rad, rest)},
        position_motors=motors,
    )


def strike(backend: PhysicsBackend, duration_s: float = 0.25, seed: int = 0) -> StrikeResult:
    """Reset ``backend`` (loaded with :func:`key_scene`), drop the striker, watch the key.

    The key angle is read after every step; contact is any contact whose normal force is
    positive.
    """
    backend.reset(seed)
    n = int(round(duration_s / backend.timestep_s))
    angles = np.zeros(n)
    first_contact = None
    max_force = 0.0
    for i in range(n):
        backend.step(1)
        angles[i] = backend.joint_state(("key_hinge",)).positions[0]
        force = backend.max_contact_force_n()
        if force > 0.0 and first_contact is None:
            first_contact = (i + 1) * backend.timestep_s
        max_force = max(max_force, force)
    peak = int(np.argmax(angles))
    return StrikeResult(first_contact, float(angles[peak]), (peak + 1) * backend.timestep_s,
                        max_force, angles)
