"""The robot (IV-B, IV-F): a 7-DoF KUKA iiwa with a compliant plectrum, imprecise as the PR2.

* Model: ``kuka_iiwa/model.urdf`` from ``pybullet_data`` with a tool: a finger on two spring
  joints (``plectrum_flex_y`` across the string, ``plectrum_flex_z`` along the tool axis) that
  carries a plectrum blade on a sprung mount along the blade's width (``plectrum_flex_x``). The
  springs play the role of the PR2's compliant finger joints: they store the pluck's energy and
  bound the force on a string, whichever face or edge of the blade meets it.
* Commands: one pluck primitive (IV-F) as an array ``[string, direction, eta, delta_y, delta_z,
  rho]``; the string frame comes from the robot's current belief of the string geometry
  (:meth:`KukaPlectrum.set_string`), initially the measured geometry. The Cartesian path in the
  string's frame starts beside the string, dives between two strings, reaches the waypoint
  ``(delta_y, delta_z)`` moving at angle ``rho`` upwards and ends above and behind the string; it
  is time-parametrised by toppra under per-axis velocity and acceleration limits and mapped to
  joint space by PyBullet's inverse kinematics. The transit to the start pose is kinematic.
* Imprecision: the arm really goes to the commanded path plus a direction-dependent backlash
  (across the strings, 5.5 mm, and vertically), a reach-dependent shoulder sag, constant joint
  encoder offsets (several mm, varying with the configuration) and a per-pluck jitter of about
  1 mm; under the pluck's load its links yield behind the encoders (``link_compliance_rad_per_nm``:
  ``J^T F`` times it per joint: 1.26 mm at 7 N on F#4 with the blade's sprung mount, more at
  a long reach); its joint
  sensors report the commanded joint path (the error is behind the sensors), and their time
  stamps against the pressure sensor scatter by a few ms per pluck.
* Guarded transit: the transit to the start pose is kinematic, but a guarded command whose start
  pose lies in a string is felt on arrival; the arm stops above it, the pluck is not played, and
  the ``blocked`` sensor channel says so.
* Sensors at 100 Hz: the fingertip pressure (BioTac-like: the load on the plectrum, from the
  three finger springs), the seven sensed joint angles, the sensor clock, which drifts slowly
  against the audio clock, and whether the guarded transit was blocked.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from musician.errors import SimulationError
from musician.interfaces import Actuator, JointSpring, ModelPart, PhysicsBackend

from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.strings import ARM_BASE_M, measured_strings, shoulder_sag_m

ARM_JOINTS = tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
"""The seven arm joints."""
FLEX_JOINTS = ("plectrum_flex_y", "plectrum_flex_z", "plectrum_flex_x")
"""The finger's spring joints (passive): across the string (the blade's thickness), along the
tool axis, and along the blade's width (its mount)."""
BASE_POSITION_M = ARM_BASE_M
"""Where the arm stands relative to the instrument (robot base frame = instrument frame)."""
FLANGE_TO_TIP_M = 0.145
"""Distance from the last link's origin to the plectrum tip along the tool axis."""
BACKOFF_RATE = 1.0
"""Once the force guard trips the arm retraces its path backwards at this multiple of the path's
own speed (backing off, rather than holding the plectrum pressed against the string)."""
GUARD_LOOKAHEAD_PERIODS = 1.0
"""The force guard trips on the sensed force extrapolated this many control periods ahead (its
rise over the last period times this, added to it): the arm's servo answers a command one period
later, so a guard on the force now lets it rise one more period (about 0.7 N on a fast press)
after the trip. Replaying verify s5's one violation (seed 2, geometry pluck 198, B3 outwards
pressing A3) gives 9.31 N true contact force with it and 10.03 N without; a deep outward pluck
whose overload the finger does not sense (tests/test_guzheng_pr2_guard.py) 8.35 N against 14.89 N
(both measured in session 5, before the link compliance and the blade's sprung mount)."""
ARRIVAL_LIFT_M = 0.02
"""A guarded transit that meets a string before its start pose stops this far above the start
pose (m; the path's own clearance is 7 mm) and the pluck is not played."""
PLECTRUM_LINK = 10
"""PyBullet link index of the plectrum blade (links 0-6 the arm, 7 the tool base, 8-9 the
finger's links on the ``FLEX_JOINTS`` across the string and along the tool axis, 10 the blade
on its width-wise mount)."""
FLEX_STIFFNESS = (600.0, 700.0, 1000.0)
"""Finger spring stiffness across the string, along the tool axis, and of the blade's mount along
its width, N/m. The third is an assumption (no published figure for the PR2's finger): a plectrum
held between a gripper's rubber-padded fingers yields in its own plane too, somewhat stiffer than
across it. Before it the blade's edge met a neighbour string rigidly (verify s7, seed 2, pluck
443 on B5 outwards: 4.8 -> 10.45 N in 50 ms, faster than the 100 Hz guard); on the spring the load
rises with the spring's deflection and the guard sees it."""
FLEX_MASS_KG = 0.05
"""Mass of the finger link and of the blade (kg)."""
MOUNT_MASS_KG = 0.01
"""Mass of the small carrier between the tool-axis spring and the blade's mount (kg)."""
REST_POSE = (0.0, 0.6, 0.0, -1.2, 0.0, 1.3, 0.0)
"""Null-space rest pose for inverse kinematics (rad)."""
KNOT_PERIOD_S = 0.045
"""Spacing of the inverse-kinematics knots along a pluck path."""
COMMAND_SIZE = 9
"""Length of a command array (an older 6-value array is read with no force guard, a 7-value one
as a pluck, an 8-value one with the start pose's usual clearance)."""
START_POSE_M = (-0.006, 0.007)
"""The pluck path's start pose in the string frame (m): 6 mm beside the robot's model of the
string, on the side it plucks from, and 7 mm above it."""
MAX_START_CLEARANCE_M = 0.02
"""Largest extra clearance of the start pose a command may ask for (m; assumption: a few retries
of 3 mm each, well within the 14 mm string spacing's reach above the strings)."""
TOUCH_HEIGHTS_M = (0.008, 0.004, 0.0, -0.006)
"""The damping touch's path, heights above the robot's model of the string (m): from above down
to below it; the force guard halts it on the string."""


@dataclass(frozen=True)
class PluckCommand:
    """One pluck primitive: a string, a direction, a position on the string and the waypoint."""

    string: int
    """Index into the instrument's 21 strings (0 = D2)."""
    direction: int
    """+1 inwards (along the string's lateral axis), -1 outwards."""
    eta: float
    """Normalised position along the robot's model of the string (0 head end, 1 bridge end)."""
    delta_y_m: float
    """Deflection offset: waypoint past the string in the pluck direction."""
    delta_z_m: float
    """Waypoint height relative to the string."""
    rho_rad: float
    """Angle of the waypoint velocity above the pluck direction."""
    guard_n: float = 0.0
    """Force guard: once the sensed finger force exceeds this (N), extrapolated
    ``GUARD_LOOKAHEAD_PERIODS`` control periods ahead, a pluck backs off along the path
    it came and a damping touch halts where it is; 0 = no guard."""
    touch: bool = False
    """A damping touch instead of a pluck: the plectrum, turned with its 12 mm blade across the
    string, comes down on the string from above at ``eta`` and rests there (halted by the force
    guard) until the next command, as a player stops a string still ringing. ``delta_y`` offsets
    it across the string; ``direction`` is the side of the arm's backlash (that of the string's
    last pluck); ``delta_z`` and ``rho`` are unused."""
    start_clearance_m: float = 0.0
    """Extra clearance of a pluck's start pose (m, 0 to ``MAX_START_CLEARANCE_M``): it lies this
    much further beside and this much higher above the robot's model of the string than
    ``START_POSE_M``. A retry after a blocked arrival raises it, so that the guarded transit
    stops short of the string that the model puts too far away (or too low)."""

    def array(self) -> np.ndarray:
        """The command as an element of the action space (9 values; the 8th is 1 for a touch,
        the 9th the start pose's extra clearance)."""
        values = [self.string + 0.5, float(self.direction), self.eta, self.delta_y_m,
                  self.delta_z_m, self.rho_rad, self.guard_n]
        return np.array(values + [1.0 if self.touch else 0.0, self.start_clearance_m], dtype=np.float64)

    @classmethod
    def from_array(cls, a: Any) -> "PluckCommand":
        """Decode an action-space element."""
        a = np.asarray(a, dtype=float).ravel()
        if a.shape[0] not in range(COMMAND_SIZE - 3, COMMAND_SIZE + 1):
            raise SimulationError(f"a pluck command has {COMMAND_SIZE - 3} to {COMMAND_SIZE} values, got {a.shape[0]}")
        guard = float(max(a[6], 0.0)) if a.shape[0] >= COMMAND_SIZE - 2 else 0.0
        touch = bool(a.shape[0] >= COMMAND_SIZE - 1 and a[7] >= 0.5)
        clearance = float(np.clip(a[8], 0.0, MAX_START_CLEARANCE_M)) if a.shape[0] == COMMAND_SIZE else 0.0
        return cls(int(np.clip(np.floor(a[0]), 0, 20)), 1 if a[1] >= 0 else -1,
                   float(np.clip(a[2], 0.0, 1.0)), float(a[3]), float(a[4]), float(a[5]), guard,
                   touch, clearance)


@lru_cache(maxsize=1)
def _kuka_urdf_text() -> str:
    import pybullet_data

    root = Path(pybullet_data.getDataPath()) / "kuka_iiwa"
    text = (root / "model.urdf").read_text(encoding="utf-8")
    return text.replace('filename="meshes/', f'filename="{root.as_posix()}/meshes/')


def _tool_urdf() -> str:
    inertia = '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>'
    return (
        '<joint name="tool_mount" type="fixed"><parent link="lbr_iiwa_link_7"/><child link="tool_base"/>'
        '<origin xyz="0 0 0.045" rpy="0 0 0"/></joint>'
        f'<link name="tool_base"><inertial><mass value="0.1"/>{inertia}</inertial></link>'
        '<joint name="plectrum_flex_y" type="prismatic"><parent link="tool_base"/><child link="finger"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="1000" velocity="10"/></joint>'
        f'<link name="finger"><inertial><mass value="{FLEX_MASS_KG}"/>{inertia}</inertial></link>'
        '<joint name="plectrum_flex_z" type="prismatic"><parent link="finger"/><child link="mount"/>'
        f'<origin xyz="0 0 {FLANGE_TO_TIP_M - 0.045:.4f}" rpy="0 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1000" velocity="10"/></joint>'
        f'<link name="mount"><inertial><mass value="{MOUNT_MASS_KG}"/>{inertia}</inertial></link>'
        '<joint name="plectrum_flex_x" type="prismatic"><parent link="mount"/><child link="plectrum"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>'
        '<limit lower="-1" upper="1" effort="1000" velocity="10"/></joint>'
        f'<link name="plectrum"><inertial><mass value="{FLEX_MASS_KG}"/>{inertia}</inertial>'
        '<collision><origin xyz="0 0 -0.0075" rpy="0 0 0"/><geometry><box size="0.012 0.001 0.015"/>'
        '</geometry></collision></link>')


def interp_rows(t: float, times: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Every column of ``table`` (knots x joints) linearly interpolated at time ``t`` (s): the
    same arithmetic as ``np.interp`` per column (``slope * (t - t_j) + q_j``, the end values
    outside the knots), in one step for all joints."""
    j = int(np.searchsorted(times, t, side="right")) - 1
    if j < 0:
        return table[0].copy()
    if j >= len(times) - 1:
        return table[-1].copy()
    slope = (table[j + 1] - table[j]) / (times[j + 1] - times[j])
    return slope * (t - times[j]) + table[j]


def tool_orientation(lateral: np.ndarray) -> np.ndarray:
    """Rotation matrix of the tool: axis pointing down, blade thin along ``lateral``."""
    z = np.array([0.0, 0.0, -1.0])
    y = np.asarray(lateral, float)
    y = y - np.dot(y, z) * z
    y /= np.linalg.norm(y)
    return np.column_stack([np.cross(y, z), y, z])


def _quaternion(rot: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rot).as_quat().tolist()


def pluck_waypoints(cmd: PluckCommand) -> np.ndarray:
    """The primitive's waypoints (y across in the pluck direction, z up) in the string frame, m."""
    if cmd.touch:
        return np.array([[cmd.delta_y_m, z] for z in TOUCH_HEIGHTS_M])
    c, s = np.cos(cmd.rho_rad), np.sin(cmd.rho_rad)
    p2 = np.array([cmd.delta_y_m, cmd.delta_z_m])
    start = np.asarray(START_POSE_M) + cmd.start_clearance_m * np.array([-1.0, 1.0])
    return np.array([start, [-0.0045, -0.006], p2, p2 + 0.002 * np.array([c, s]),
                     p2 + 0.016 * np.array([c, s])])


class Kinematics:
    """The robot's own kinematic model: the nominal plectrum tip from sensed joint angles
    (a private PyBullet client, so that the simulation is never disturbed)."""

    def __init__(self, actuator: "KukaPlectrum") -> None:
        import pybullet as p

        self._p = p
        self._client = p.connect(p.DIRECT)
        actuator._build(self._client)
        self._uid = actuator._uid.pop(self._client)

    def tip_m(self, joints: np.ndarray) -> np.ndarray:
        """Position of the plectrum tip (finger springs at rest) for seven joint angles."""
        p, c = self._p, self._client
        for i, q in enumerate(joints):
            p.resetJointState(self._uid, i, float(q), physicsClientId=c)
        return np.asarray(p.getLinkState(self._uid, PLECTRUM_LINK, computeForwardKinematics=True,
                                         physicsClientId=c)[4], float)

    def close(self) -> None:
        """Disconnect the private client (safe twice)."""
        if self._client is not None:
            self._p.disconnect(physicsClientId=self._client)
            self._client = None


class KukaPlectrum(Actuator):
    """The KUKA iiwa with a spring-mounted plectrum, playing pluck primitives."""

    control_period_s = 0.01

    def __init__(self, config: GuzhengConfig) -> None:
        self.config = config
        self._uid: dict[int, int] = {}
        self._frames: dict[int, tuple[np.ndarray, np.ndarray]] = {
            i: (s.head_m.copy(), s.bridge_m.copy()) for i, s in enumerate(measured_strings())}
        self._cart_cache: dict[bytes, tuple[float, Any, np.ndarray]] = {}
        self._plan: dict[str, Any] | None = None
        self._rng = np.random.default_rng(0)
        self._clock_s = 0.0
        self._stamp_error_s = 0.0

    # -- the robot's belief of the strings -----------------------------------------------------

    def set_string(self, index: int, head_m: np.ndarray, bridge_m: np.ndarray) -> None:
        """Set the robot's model of string ``index`` (a segment in its own frame)."""
        self._frames[int(index)] = (np.asarray(head_m, float).copy(), np.asarray(bridge_m, float).copy())
        self._cart_cache.clear()

    def string_frame(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """``(head, u along, n lateral, w up, length)`` of the robot's model of a string."""
        head, bridge = self._frames[int(index)]
        d = bridge - head
        length = float(np.linalg.norm(d))
        u = d / length
        n = np.cross([0.0, 0.0, 1.0], u)
        n /= np.linalg.norm(n)
        return head, u, n, np.cross(u, n), length

    # -- gymnasium space and model -------------------------------------------------------------

    @property
    def action_space(self):
        """Box ``[string, direction, eta, delta_y (m), delta_z (m), rho (rad), guard (N),
        touch (>= 0.5: a damping touch), start clearance (m)]``."""
        from gymnasium.spaces import Box

        c = self.config
        low = np.array([0.0, -1.0, 0.0, c.delta_y_min_m, c.delta_z_min_m, c.rho_min_rad, 0.0, 0.0, 0.0])
        high = np.array([20.999, 1.0, 1.0, c.delta_y_max_m, c.delta_z_max_m, c.rho_max_rad,
                         c.max_string_force_n, 1.0, MAX_START_CLEARANCE_M])
        return Box(low, high, dtype=np.float64)

    def model(self) -> ModelPart:
        """KUKA iiwa plus tool; arm joints position-controlled, finger joints on springs."""
        # damping 0.9 of critical for the mass each spring carries
        carried = (2 * FLEX_MASS_KG + MOUNT_MASS_KG, FLEX_MASS_KG + MOUNT_MASS_KG, FLEX_MASS_KG)
        springs = {j: JointSpring(k, 2 * 0.9 * np.sqrt(k * m))
                   for j, k, m in zip(FLEX_JOINTS, FLEX_STIFFNESS, carried)}
        return ModelPart(name="kuka_iiwa_plectrum", pybullet=self._build, joint_springs=springs,
                         position_motors={j: 300.0 for j in ARM_JOINTS},
                         instability_hints=("timestep_s",))

    def _build(self, client: int) -> None:
        import pybullet as p
        from musician_backends.pybullet_backend import load_urdf_string

        text = _kuka_urdf_text().replace("</robot>", _tool_urdf() + "</robot>")
        uid = load_urdf_string(client, text, BASE_POSITION_M, fixed_base=True, flags=0)
        # The arm's controller compensates gravity (the PR2's shoulders are spring-compensated);
        # nothing else in the scene moves vertically, so the scene runs without gravity.
        p.setGravity(0.0, 0.0, 0.0, physicsClientId=client)
        # a plucking scene needs few solver iterations; the default 50 triples the step cost
        p.setPhysicsEngineParameter(numSolverIterations=12, physicsClientId=client)
        n = p.getNumJoints(uid, physicsClientId=client)
        for j in range(-1, n):
            p.setCollisionFilterGroupMask(uid, j, 4, 0, physicsClientId=client)
        p.setCollisionFilterGroupMask(uid, n - 1, 1, 2, physicsClientId=client)
        for i, q in enumerate(REST_POSE):
            p.resetJointState(uid, i, q, physicsClientId=client)
        self._uid[client] = uid

    # -- the pluck path --------------------------------------------------------------------------

    def _cartesian(self, command: Any) -> tuple[float, Any, PluckCommand]:
        key = np.asarray(command, float).tobytes()
        hit = self._cart_cache.get(key)
        if hit is not None:
            return hit
        import toppra as ta
        import toppra.constraint as constraint

        cmd = PluckCommand.from_array(command)
        head, u, n, w, length = self.string_frame(cmd.string)
        origin = head + cmd.eta * length * u
        way = pluck_waypoints(cmd)
        points = np.array([origin + cmd.direction * y * n + z * w for y, z in way])
        chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
        path = ta.SplineInterpolator(chord / chord[-1], points)
        v, a = self.config.max_velocity_m_s, self.config.max_acceleration_m_s2
        pc = constraint.JointVelocityConstraint(np.array([[-v, v]] * 3))
        pa = constraint.JointAccelerationConstraint(np.array([[-a, a]] * 3))
        algo = ta.algorithm.TOPPRA([pc, pa], path, gridpoints=np.linspace(0, 1, 40),
                                   parametrizer="ParametrizeConstAccel")
        traj = algo.compute_trajectory(0.0, 0.0)
        if traj is None:
            raise SimulationError("toppra found no time parametrisation for a pluck path",
                                  hint="raise max_velocity_m_s or max_acceleration_m_s2")
        result = (float(traj.duration), traj, cmd)
        if len(self._cart_cache) > 256:
            self._cart_cache.clear()
        self._cart_cache[key] = result
        return result

    def command_duration_s(self, command: Any) -> float:
        """Duration of the time-parametrised pluck path."""
        return self._cartesian(command)[0]

    def path_error_m(self, point_m: np.ndarray, pluck_dir: np.ndarray) -> np.ndarray:
        """The unsensed Cartesian error of the arm at ``point_m`` moving along ``pluck_dir``:
        direction-dependent backlash (along the strings as on the PR2, 35 % of it behind the
        motion across the strings, and 30 % of it downwards when moving one way) plus the
        reach-dependent shoulder
        sag. The encoder offsets add a joint-space error on top (:meth:`encoder_offset_rad`)."""
        c = self.config
        sx = 1.0 if pluck_dir[0] >= 0 else -1.0
        backlash = np.array([-0.35 * sx, 0.8 * sx, -0.3 * (1.0 + sx) / 2.0]) * c.backlash_m
        return backlash + shoulder_sag_m(point_m, c.sag_m)

    def encoder_offset_rad(self) -> np.ndarray:
        """The constant, unsensed offset of the seven joint encoders (true angle = sensed angle +
        offset), a property of this robot (seeded by ``geometry_seed``)."""
        rng = np.random.default_rng([int(self.config.geometry_seed), 17])
        return rng.standard_normal(7) * self.config.encoder_offset_rad

    def kinesthetic_reading_m(self, points_m: np.ndarray, lateral: np.ndarray) -> np.ndarray:
        """What the robot's own sensors record when a person holds its plectrum tip at the true
        ``points_m`` (IV-G's kinesthetic demonstration): the sensed tip, which differs from the
        true one by the shoulder sag and the encoder offsets at that configuration (m)."""
        import pybullet as p

        client = p.connect(p.DIRECT)
        try:
            self._build(client)
            uid = self._uid.pop(client)
            rot = tool_orientation(lateral)
            quat = _quaternion(rot)
            offset, out = self.encoder_offset_rad(), []
            for point in np.asarray(points_m, float).reshape(-1, 3):
                seed = np.asarray(REST_POSE, float)
                for _ in range(4):
                    seed = self._ik(client, uid, point - shoulder_sag_m(point, self.config.sag_m), rot, seed, quat)
                sensed = seed - offset
                for i, q in enumerate(sensed):
                    p.resetJointState(uid, i, float(q), physicsClientId=client)
                out.append(np.asarray(p.getLinkState(uid, PLECTRUM_LINK, computeForwardKinematics=True,
                                                     physicsClientId=client)[4], float))
            return np.array(out)
        finally:
            p.disconnect(physicsClientId=client)

    def _ik(self, client: int, uid: int, tip_m: np.ndarray, rot: np.ndarray, seed: np.ndarray,
            quat: list[float] | None = None) -> np.ndarray:
        """Arm joints that put the plectrum tip at ``tip_m`` with orientation ``rot`` (PyBullet
        IK from ``seed``; it moves the arm's joints, so call it only while planning)."""
        import pybullet as p

        flange = (tip_m - rot[:, 2] * FLANGE_TO_TIP_M).tolist()
        quat = _quaternion(rot) if quat is None else quat
        for i, q in enumerate(seed):
            p.resetJointState(uid, i, float(q), physicsClientId=client)
        q = p.calculateInverseKinematics(uid, 6, flange, quat, maxNumIterations=40,
                                         residualThreshold=1e-6, physicsClientId=client)
        return np.asarray(q[:7], float)

    def _prepare(self, command: Any, backend: PhysicsBackend) -> None:
        import pybullet as p

        duration, traj, cmd = self._cartesian(command)
        client = backend.native
        uid = self._uid[client]
        _, u, n, _, _ = self.string_frame(cmd.string)
        rot = tool_orientation(u if cmd.touch else n)  # a touch lays the blade across the string
        times = np.r_[np.arange(0.0, duration, KNOT_PERIOD_S), duration]
        tips = np.asarray(traj(times))
        error = self.path_error_m(tips[0], cmd.direction * n)
        jitter = self._rng.standard_normal(3) * self.config.jitter_m * np.array([1.0, 3.0, 1.0])
        seed = np.asarray(REST_POSE, float)
        quat = _quaternion(rot)
        q_phys, q_nom = [], []
        for k, tip in enumerate(tips):
            for _ in range(4 if k == 0 else 1):
                seed = self._ik(client, uid, tip + error + jitter, rot, seed, quat)
            q_phys.append(seed)
            q_nom.append(self._ik(client, uid, tip, rot, seed, quat))
        q_phys_a = np.array(q_phys) + self.encoder_offset_rad()[None, :]
        q_nom_a = np.array(q_nom)
        for i, q in enumerate(q_phys_a[0]):
            p.resetJointState(uid, i, float(q), 0.0, physicsClientId=client)
        for j in range(8, PLECTRUM_LINK + 1):
            p.resetJointState(uid, j, 0.0, 0.0, physicsClientId=client)
        blocked = bool(cmd.guard_n > 0 and self._arrives_in_contact(client, uid))
        if blocked:
            # the guarded transit stopped on the string above the start pose: no pluck
            seed = q_phys_a[0] - self.encoder_offset_rad()
            for _ in range(4):
                seed = self._ik(client, uid, tips[0] + error + jitter + ARRIVAL_LIFT_M * np.array([0.0, 0.0, 1.0]),
                                rot, seed, quat)
            q_phys_a = np.tile(seed + self.encoder_offset_rad(), (len(times), 1))
            for i, q in enumerate(q_phys_a[0]):
                p.resetJointState(uid, i, float(q), 0.0, physicsClientId=client)
        self._plan = {"key": np.asarray(command, float).tobytes(), "times": times, "q": q_phys_a,
                      "rot": rot, "compliance": self._joint_compliance(client, uid, q_phys_a[0]),
                      "load": np.zeros(3), "yield": np.zeros(7),
                      "offset": q_phys_a - q_nom_a, "duration": duration, "guard": cmd.guard_n,
                      "touch": cmd.touch, "halt": None, "halt_at": None, "t": 0.0,
                      "elapsed": 0.0, "blocked": blocked}

    def controls(self, command: Any, elapsed_s: float, backend: PhysicsBackend) -> Mapping[str, float]:
        """Joint targets along the planned path (the first call places the arm at its start)."""
        key = np.asarray(command, float).tobytes()
        # a new command, or the same command again (its elapsed time starts over): plan it and
        # place the arm at its start; the same command again used to follow the old plan from
        # wherever the arm was, and the servo dragged the plectrum through the strings
        if (self._plan is None or self._plan["key"] != key or elapsed_s <= 1e-9
                or elapsed_s < self._plan["elapsed"]):
            self._prepare(command, backend)
        self._plan["elapsed"] = elapsed_s
        import pybullet as p

        plan = self._plan
        t = float(np.clip(elapsed_s + self.control_period_s, 0.0, plan["duration"]))
        step = 0.005
        if plan["halt"] is not None and plan["touch"]:  # a touch rests where the guard halted it
            t = plan["halt"]
            step = 0.0
        elif plan["halt"] is not None:  # the force guard tripped: back off along the path it came
            if plan["halt_at"] is None:
                plan["halt_at"] = elapsed_s
            t = max(0.0, plan["halt"] - BACKOFF_RATE * (elapsed_s - plan["halt_at"]))
            step = -0.005 if t > 0.0 else 0.0
        plan["t"] = t
        # the links yield under the load on the plectrum (behind the encoders, unsensed)
        plan["yield"] = plan["compliance"] @ plan["load"]
        q = interp_rows(t, plan["times"], plan["q"]) + plan["yield"]
        t2 = float(np.clip(t + step, 0.0, plan["duration"]))
        q2 = interp_rows(t2, plan["times"], plan["q"]) + plan["yield"]
        qd = (q2 - q) / abs(step) * (BACKOFF_RATE if step < 0 else 1.0) if t2 != t else np.zeros(7)
        # Position servo with velocity feed-forward on the engine itself (the backend's position
        # motors use PyBullet's default gains, which lag a fast pluck by about 20 ms).
        client = backend.native
        p.setJointMotorControlArray(self._uid[client], list(range(7)), p.POSITION_CONTROL,
                                    targetPositions=q.tolist(), targetVelocities=qd.tolist(),
                                    positionGains=[0.4] * 7, velocityGains=[1.0] * 7,
                                    forces=[300.0] * 7, physicsClientId=client)
        return {}

    def idle_controls(self, backend: PhysicsBackend) -> Mapping[str, float]:
        """Hold the last target."""
        return {}

    def reset(self, backend: PhysicsBackend, rng: np.random.Generator) -> None:
        """Forget the running plan; take the world's generator for the path jitter."""
        self._plan = None
        self._rng = rng
        self._stamp_error_s = float(rng.normal(0.0, self.config.release_timing_noise_s))

    def _offset_now(self, elapsed_s: float) -> np.ndarray:
        plan = self._plan
        if plan is None:
            return np.zeros(7)
        t = float(np.clip(elapsed_s, 0.0, plan["duration"]))
        return interp_rows(t, plan["times"], plan["offset"])

    def _arrives_in_contact(self, client: int, uid: int) -> bool:
        """Whether the plectrum, placed at a pluck's start pose, overlaps a string: the transit
        (kinematic here) comes down to the start pose from above with the force guard on, so a
        real arm would have felt the string on the way and stopped. The start pose lies 6 mm
        beside and 7 mm above the robot's model of the string; only a badly wrong model (dev
        seed 10's F#5: 4 mm into the string, 16 N that the finger barely sensed) puts it there."""
        import pybullet as p

        p.performCollisionDetection(physicsClientId=client)
        return any(pt[8] < 0.0 for pt in p.getContactPoints(bodyA=uid, linkIndexA=PLECTRUM_LINK,
                                                             physicsClientId=client))

    def _joint_compliance(self, client: int, uid: int, q: np.ndarray) -> np.ndarray:
        """The arm's link compliance at joint angles ``q`` (rad): a 7 x 3 map from a load on the
        plectrum (N, world frame) to how far each joint yields (rad), ``J^T F / k`` with the
        joint stiffness ``k`` of ``link_compliance_rad_per_nm`` and ``J`` the plectrum's position
        Jacobian. The tip moves by ``J J^T F / k``: across the strings and vertically, more at
        a long reach and for a deep pluck's load."""
        import pybullet as p

        c = float(self.config.link_compliance_rad_per_nm)
        if c <= 0.0:
            return np.zeros((7, 3))
        for i, qi in enumerate(q):
            p.resetJointState(uid, i, float(qi), physicsClientId=client)
        joints = [float(x) for x in q] + [0.0] * len(FLEX_JOINTS)
        zeros = [0.0] * len(joints)
        jac, _ = p.calculateJacobian(uid, PLECTRUM_LINK, [0.0, 0.0, 0.0], joints, zeros, zeros,
                                     physicsClientId=client)
        return c * np.asarray(jac, float)[:, :7].T

    def sense(self, backend: PhysicsBackend) -> Mapping[str, float]:
        """Pressure (1 + the load on the plectrum in N, from the three finger springs, plus
        noise), sensed joints (the link compliance's yield is behind them), sensor clock (s), and
        ``blocked`` (1 when the guarded transit met a string before the start pose and the arm
        stopped above it: the robot knows its transit halted)."""
        state = backend.joint_state(ARM_JOINTS + FLEX_JOINTS)
        fy, fz, fx = (k * x for k, x in zip(FLEX_STIFFNESS, state.positions[7:10]))
        plan = self._plan
        if plan is not None:
            plan["load"] = plan["rot"] @ np.array([fx, fy, fz])
        pressure = 1.0 + float(np.sqrt(fx * fx + fy * fy + fz * fz)) + 0.01 * float(self._rng.standard_normal())
        if plan is not None and plan["guard"] > 0 and plan["halt"] is None:
            force = pressure - 1.0
            rise = max(0.0, force - plan.get("force", force))
            plan["force"] = force
            if force + GUARD_LOOKAHEAD_PERIODS * rise > plan["guard"]:
                plan["halt"] = max(0.0, plan["t"] - self.control_period_s)
        elapsed = backend.time_s
        offset = self._offset_now(elapsed)
        out = {"pressure": pressure,
               "blocked": 1.0 if plan is not None and plan["blocked"] else 0.0}
        for i in range(7):
            # the joint readings lag (or lead) the pressure reading by this pluck's stamp error
            q = state.positions[i] - self._stamp_error_s * state.velocities[i]
            out[f"q{i}"] = float(q - offset[i] - (plan["yield"][i] if plan is not None else 0.0))
        drift = -0.004 - self.config.clock_drift_s * 0.5 * (1.0 + np.sin(2 * np.pi * self._clock_s / 300.0))
        out["clock_s"] = elapsed + drift + self._stamp_error_s
        self._clock_s += self.control_period_s
        return out

    def close(self) -> None:
        """Nothing to release: the URDF lives only while PyBullet loads it."""
