"""The PyBullet backend: one ``DIRECT`` client per instance, every call on its own client id.

:meth:`PybulletBackend.load` connects, sets the timestep and gravity, and calls each part's
``pybullet(client_id)`` builder. It then discovers every body and joint by name: joint names
from ``getJointInfo``, link names and base names (``getBodyInfo``) as body names (see
``docs/engines.md`` for how names map in each engine).

Joint semantics match the MuJoCo backend's, where joints are passive unless an actuator drives
them:

- Every movable joint's default velocity motor is switched off (``VELOCITY_CONTROL``, force 0).
- A joint of :attr:`ModelPart.position_motors` is driven by ``POSITION_CONTROL`` with the given
  maximum force (N or N m); its control value is the target position (rad or m); the initial
  target is the joint's position after loading. :meth:`PybulletBackend.set_motor_forces` changes
  the maximum force per command; :func:`musician.control.pd_torques` computes PD torques for a
  torque-driven joint instead.
- Any other movable joint named in :meth:`PybulletBackend.set_controls` gets that value as a
  torque (N m) or force (N), held until changed.
- :attr:`ModelPart.joint_springs` are applied as torques, ``-k (q - rest) - c q'``, computed from
  the state before every step (explicit, so keep ``c dt / I`` well below 1).

:meth:`PybulletBackend.reset` restores the state saved right after loading (``saveState`` /
``restoreState``), zeroes the torques and returns position targets to their initial values.

The backend leaves PyBullet's own defaults alone otherwise: e.g. link velocity damping (0.04 per
link; a builder may set it to 0 with ``changeDynamics`` to match MuJoCo, as the test scene does),
restitution 0, and the contact force reported at an impact, which is the step's impulse divided
by the timestep (several times MuJoCo's peak on the test scene; see the benchmark).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Collection, Mapping, Sequence

import numpy as np

from musician.errors import SimulationError, exception_line
from musician.interfaces import JointSpring, ModelPart, PhysicsBackend
from musician.types import Contact, JointState

from musician_backends.instability import hint_keys, instability_error

CHECK_EVERY_S = 0.01
"""How often (simulated seconds) :meth:`PybulletBackend.step` checks that every joint state and
body position is finite: PyBullet does not report a blow-up itself."""

_FIXED = 4
"""``pybullet.JOINT_FIXED``."""


@dataclass
class _Joint:
    body: int
    index: int


def import_pybullet() -> Any:
    """``import pybullet`` without the "pybullet build time" banner it prints (on stderr)."""
    import sys

    module = sys.modules.get("pybullet")
    if module is not None:
        return module
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:  # no standard file descriptors (embedded interpreters): import as is
        import pybullet

        return pybullet
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            os.dup2(devnull.fileno(), 2)
            import pybullet

            _flush_c_stdio()
    finally:
        for fd, copy in zip((1, 2), saved):
            os.dup2(copy, fd)
            os.close(copy)
    return pybullet


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: write out C-level buffered output while it is still redirected."""
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library symbols (unusual platforms)
        pass


def load_urdf_string(client_id: int, urdf: str, base_position_m: Sequence[float] = (0.0, 0.0, 0.0),
                     fixed_base: bool = True, flags: int | None = None) -> int:
    """Load a URDF document given as text into client ``client_id``; returns the body id.

    The text goes through a temporary file (``loadURDF`` reads files only). ``flags`` default to
    ``URDF_USE_INERTIA_FROM_FILE`` (the file's inertia, not one recomputed from the collision
    shapes) plus ``URDF_MAINTAIN_LINK_ORDER``. Raises :class:`SimulationError` on failure.
    """
    import os
    import tempfile

    pybullet = import_pybullet()
    if flags is None:
        flags = pybullet.URDF_USE_INERTIA_FROM_FILE | pybullet.URDF_MAINTAIN_LINK_ORDER
    with tempfile.TemporaryDirectory(prefix="musician_urdf_") as directory:
        path = os.path.join(directory, "model.urdf")
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(urdf)
        try:
            uid = pybullet.loadURDF(path, basePosition=[float(x) for x in base_position_m],
                                    useFixedBase=bool(fixed_base), flags=flags,
                                    physicsClientId=client_id)
        except pybullet.error as error:
            raise SimulationError(f"PyBullet could not load a URDF: {exception_line(error)}",
                                  hint="check the URDF text") from None
    return int(uid)


class PybulletBackend(PhysicsBackend):
    """PyBullet behind :class:`musician.PhysicsBackend`. ``native`` is the client id."""

    name = "pybullet"
    requires = ("pybullet",)

    def __init__(self) -> None:
        self._p: Any = None
        self._client: int | None = None
        self._closed = False
        self._timestep_s = 0.001
        self._steps = 0
        self._state_id: int | None = None
        self._joints: dict[str, _Joint] = {}
        self._joint_names: tuple[str, ...] = ()
        self._bodies: dict[str, tuple[int, int]] = {}
        self._body_by_key: dict[tuple[int, int], str] = {}
        self._motors: dict[str, float] = {}
        self._motor_forces: dict[str, float] = {}
        self._targets: dict[str, float] = {}
        self._initial_targets: dict[str, float] = {}
        self._torques: dict[str, float] = {}
        self._state_index: dict[tuple[str, ...], list[tuple[int, list[int], np.ndarray]]] = {}
        self._spring_groups: list[tuple[int, list[int], list[float], list[float], list[float]]] = []
        self._torque_groups: list[tuple[int, list[int], list[str]]] = []
        self._part_names: tuple[str, ...] = ()
        self._hints: tuple[str, ...] = ()
        self._check_every = 1
        self._unchecked = 0

    # -- building ------------------------------------------------------------------------------

    def load(self, parts: Sequence[ModelPart], timestep_s: float = 0.001,
             gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81)) -> None:
        """Connect a ``DIRECT`` client, build every part and index the scene's names.

        Raises :class:`SimulationError` ("part X has no PyBullet model") when a part has MJCF
        fragments but no builder (a part with neither is an empty part, allowed), or when a
        builder fails.
        """
        pybullet = import_pybullet()
        if self._closed:
            raise SimulationError("the PyBullet backend is closed", hint="create a new backend")
        if not timestep_s > 0:
            raise SimulationError(f"timestep_s must be positive, got {timestep_s}")
        if self._client is not None:
            self._disconnect()
        self._p = pybullet
        client = pybullet.connect(pybullet.DIRECT)
        if client < 0:
            raise SimulationError("PyBullet could not open a DIRECT client")
        self._client = client
        self._timestep_s = float(timestep_s)
        pybullet.setTimeStep(self._timestep_s, physicsClientId=client)
        pybullet.setGravity(*(float(g) for g in gravity_m_s2), physicsClientId=client)
        springs: dict[str, JointSpring] = {}
        motors: dict[str, float] = {}
        for part in parts:
            if part.pybullet is None:
                if part.mjcf:
                    self._disconnect()
                    raise SimulationError(f"part {part.name!r} has no PyBullet model",
                                          hint="give its ModelPart a pybullet builder, or run the "
                                               "plugin on the mujoco backend (registrar.uses_backend)")
                continue
            try:
                part.pybullet(client)
            except SimulationError:
                self._disconnect()
                raise
            except Exception as error:
                self._disconnect()
                raise SimulationError(f"PyBullet could not build model part {part.name!r}: "
                                      f"{exception_line(error)}",
                                      hint="check the part's pybullet builder") from None
            springs.update(part.joint_springs)
            motors.update(part.position_motors)
        try:
            self._index_names()
        except SimulationError:
            self._disconnect()
            raise
        for name in list(springs) + list(motors):
            if name not in self._joints:
                self._disconnect()
                raise SimulationError(f"spring or position motor on unknown joint {name!r}",
                                      hint=f"known joints: {', '.join(self._joint_names)}")
        self._motors = {k: float(v) for k, v in motors.items()}
        self._motor_forces = dict(self._motors)
        self._initial_targets = {k: self._position(k) for k in self._motors}
        self._targets = dict(self._initial_targets)
        self._build_spring_groups(springs)
        self._apply_motor_modes()
        self._state_id = pybullet.saveState(physicsClientId=client)
        self._steps = 0
        self._part_names = tuple(p.name for p in parts)
        self._hints = hint_keys(parts)
        self._check_every = max(1, int(round(CHECK_EVERY_S / self._timestep_s)))
        self._unchecked = 0
        self._torques = {}
        self._torque_groups = []

    def _index_names(self) -> None:
        p, c = self._p, self._client
        self._joints.clear()
        self._bodies.clear()
        self._body_by_key.clear()
        self._state_index.clear()
        names: list[str] = []
        for i in range(p.getNumBodies(physicsClientId=c)):
            uid = p.getBodyUniqueId(i, physicsClientId=c)
            base = p.getBodyInfo(uid, physicsClientId=c)[0].decode() or f"body{uid}"
            self._add_body(base, uid, -1)
            seen_here: set[str] = set()
            for j in range(p.getNumJoints(uid, physicsClientId=c)):
                info = p.getJointInfo(uid, j, physicsClientId=c)
                link = info[12].decode() or f"body{uid}_link{j}"
                self._add_body(link, uid, j)
                if info[2] == _FIXED:
                    continue
                name = info[1].decode() or f"body{uid}_joint{j}"
                if name in seen_here:
                    raise SimulationError(f"joint name {name!r} occurs twice in body {uid}",
                                          hint="give every joint a unique name")
                seen_here.add(name)
                if name in self._joints:
                    name = f"{name}@{uid}"
                self._joints[name] = _Joint(uid, j)
                names.append(name)
        self._joint_names = tuple(names)

    def _add_body(self, name: str, uid: int, link: int) -> None:
        if name in self._bodies:
            name = f"{name}@{uid}"
        self._bodies[name] = (uid, link)
        self._body_by_key[(uid, link)] = name

    def _build_spring_groups(self, springs: Mapping[str, JointSpring]) -> None:
        groups: dict[int, list[tuple[int, JointSpring]]] = {}
        for name, spring in springs.items():
            joint = self._joints[name]
            groups.setdefault(joint.body, []).append((joint.index, spring))
        self._spring_groups = [
            (uid, [j for j, _ in items], [float(s.stiffness) for _, s in items],
             [float(s.damping) for _, s in items], [float(s.rest_position) for _, s in items])
            for uid, items in groups.items()]

    def _apply_motor_modes(self) -> None:
        p, c = self._p, self._client
        self._motor_forces = dict(self._motors)
        self._targets = dict(self._initial_targets)
        for name, joint in self._joints.items():
            if name in self._motors:
                p.setJointMotorControl2(joint.body, joint.index, p.POSITION_CONTROL,
                                        targetPosition=self._initial_targets[name],
                                        force=self._motors[name], physicsClientId=c)
            else:
                p.setJointMotorControl2(joint.body, joint.index, p.VELOCITY_CONTROL,
                                        targetVelocity=0.0, force=0.0, physicsClientId=c)

    def _require(self) -> None:
        if self._closed:
            raise SimulationError("the PyBullet backend is closed", hint="create a new backend")
        if self._client is None:
            raise SimulationError("the PyBullet backend has no model", hint="call load() first")

    def _position(self, name: str) -> float:
        joint = self._joints[name]
        state = self._p.getJointState(joint.body, joint.index, physicsClientId=self._client)
        return float(state[0])

    # -- time ----------------------------------------------------------------------------------

    def reset(self, seed: int) -> None:
        """Restore the state saved after loading; zero torques; initial position targets.
        PyBullet is deterministic; ``seed`` changes nothing."""
        self._require()
        self._p.restoreState(self._state_id, physicsClientId=self._client)
        self._torques = {}
        self._torque_groups = []
        self._apply_motor_modes()
        self._steps = 0

    def step(self, n: int = 1) -> None:
        """``n`` steps; springs and held torques are applied before each one."""
        self._require()
        p, c = self._p, self._client
        if not self._spring_groups and not self._torque_groups:
            for _ in range(int(n)):
                p.stepSimulation(physicsClientId=c)
            self._steps += max(0, int(n))
            self._count_unchecked(int(n))
            return
        for _ in range(int(n)):
            self._apply_torques()
            p.stepSimulation(physicsClientId=c)
            self._steps += 1
        self._count_unchecked(int(n))

    def _count_unchecked(self, n: int) -> None:
        self._unchecked += max(0, n)
        if self._unchecked >= self._check_every:
            self._unchecked = 0
            self.check_finite()

    def check_finite(self) -> None:
        """Raise :class:`SimulationError` if a joint state or a body position is NaN or infinite
        (the simulation blew up), naming the parts, the time and the parts' instability hints."""
        self._require()
        p, c = self._p, self._client
        for uid, indices, _ in self._groups(self._joint_names):
            for index, state in zip(indices, p.getJointStates(uid, indices, physicsClientId=c)):
                if not (math.isfinite(state[0]) and math.isfinite(state[1])):
                    name = self._body_by_key.get((uid, index), f"body{uid}")
                    self._blow_up(f"joint state of link {name!r} is {state[0]}, {state[1]}")
        for uid, link in self._bodies.values():
            if link == -1:
                position = p.getBasePositionAndOrientation(uid, physicsClientId=c)[0]
                if not all(math.isfinite(x) for x in position):
                    self._blow_up(f"position of body {self._body_by_key[(uid, -1)]!r} is {position}")

    def _blow_up(self, detail: str) -> None:
        raise instability_error("PyBullet", self._part_names, self.time_s,
                                f"by then the {detail}", self._hints)

    def _apply_torques(self) -> None:
        p, c = self._p, self._client
        torque_mode = p.TORQUE_CONTROL
        per_body: dict[int, tuple[list[int], list[float]]] = {}
        for uid, indices, k, damping, rest in self._spring_groups:
            states = p.getJointStates(uid, indices, physicsClientId=c)
            per_body[uid] = (list(indices), [-ki * (s[0] - ri) - di * s[1]
                                             for s, ki, di, ri in zip(states, k, damping, rest)])
        for uid, indices, names in self._torque_groups:
            js, taus = per_body.setdefault(uid, ([], []))
            for j, name in zip(indices, names):
                value = self._torques[name]
                if j in js:
                    taus[js.index(j)] += value
                else:
                    js.append(j)
                    taus.append(value)
        for uid, (indices, taus) in per_body.items():
            p.setJointMotorControlArray(uid, indices, torque_mode, forces=taus, physicsClientId=c)

    @property
    def time_s(self) -> float:
        """Simulated time since the last reset, in seconds."""
        return self._steps * self._timestep_s

    @property
    def timestep_s(self) -> float:
        """Physics step in seconds."""
        return self._timestep_s

    # -- joints and controls -------------------------------------------------------------------

    def joint_names(self) -> tuple[str, ...]:
        """Names of all movable joints, in body then joint order."""
        self._require()
        return self._joint_names

    def _groups(self, names: tuple[str, ...]) -> list[tuple[int, list[int], np.ndarray]]:
        cached = self._state_index.get(names)
        if cached is None:
            missing = [n for n in names if n not in self._joints]
            if missing:
                raise SimulationError(f"unknown joint(s) {', '.join(map(repr, missing))}",
                                      hint=f"known joints: {', '.join(self._joint_names)}")
            groups: dict[int, tuple[list[int], list[int]]] = {}
            for slot, name in enumerate(names):
                joint = self._joints[name]
                indices, slots = groups.setdefault(joint.body, ([], []))
                indices.append(joint.index)
                slots.append(slot)
            cached = [(uid, idx, np.array(slots, dtype=np.intp))
                      for uid, (idx, slots) in groups.items()]
            self._state_index[names] = cached
        return cached

    def joint_state(self, names: Sequence[str] | None = None) -> JointState:
        """Positions (rad or m) and velocities of the named joints (all movable if ``None``)."""
        self._require()
        key = self._joint_names if names is None else tuple(names)
        positions = np.zeros(len(key))
        velocities = np.zeros(len(key))
        p, c = self._p, self._client
        for uid, indices, slots in self._groups(key):
            states = p.getJointStates(uid, indices, physicsClientId=c)
            positions[slots] = [s[0] for s in states]
            velocities[slots] = [s[1] for s in states]
        return JointState(key, positions, velocities)

    def set_joint_positions(self, positions: Mapping[str, float]) -> None:
        """Teleport joints (``resetJointState``) with zero velocity."""
        self._require()
        for name, value in positions.items():
            joint = self._joints.get(name)
            if joint is None:
                raise SimulationError(f"unknown joint {name!r}",
                                      hint=f"known joints: {', '.join(self._joint_names)}")
            self._p.resetJointState(joint.body, joint.index, float(value), 0.0,
                                    physicsClientId=self._client)

    def set_controls(self, controls: Mapping[str, float]) -> None:
        """Position targets of position-motor joints; torques (held) of other joints."""
        self._require()
        p, c = self._p, self._client
        torques_changed = False
        for name, value in controls.items():
            joint = self._joints.get(name)
            if joint is None:
                raise SimulationError(f"unknown actuator {name!r}",
                                      hint=f"controllable joints: {', '.join(self._joint_names)}")
            if name in self._motors:
                self._targets[name] = float(value)
                p.setJointMotorControl2(joint.body, joint.index, p.POSITION_CONTROL,
                                        targetPosition=float(value),
                                        force=self._motor_forces[name], physicsClientId=c)
            else:
                if name not in self._torques:
                    torques_changed = True
                self._torques[name] = float(value)
        if torques_changed:
            groups: dict[int, tuple[list[int], list[str]]] = {}
            for name in self._torques:
                joint = self._joints[name]
                indices, names = groups.setdefault(joint.body, ([], []))
                indices.append(joint.index)
                names.append(name)
            self._torque_groups = [(uid, idx, nm) for uid, (idx, nm) in groups.items()]

    def set_motor_forces(self, forces: Mapping[str, float]) -> None:
        """Change the maximum force (N) or torque (N m) of position motors, e.g. per command
        for a strike whose strength is the motor's force; the current target is kept. Held until
        changed; :meth:`reset` restores the forces of :attr:`ModelPart.position_motors`.

        Raises :class:`SimulationError` for a joint that is not a position motor or a negative
        force.
        """
        self._require()
        p, c = self._p, self._client
        for name, force in forces.items():
            if name not in self._motors:
                raise SimulationError(f"{name!r} is not a position motor",
                                      hint=f"position motors: {', '.join(self._motors) or 'none'}")
            if not force >= 0:
                raise SimulationError(f"motor force of {name!r} must be >= 0, got {force}")
            joint = self._joints[name]
            self._motor_forces[name] = float(force)
            p.setJointMotorControl2(joint.body, joint.index, p.POSITION_CONTROL,
                                    targetPosition=self._targets[name], force=float(force),
                                    physicsClientId=c)

    # -- contacts and bodies -------------------------------------------------------------------

    def contacts(self) -> list[Contact]:
        """Contact points (``getContactPoints``): body or link names, position on A (m), normal
        force (N)."""
        self._require()
        names = self._body_by_key
        out = []
        for point in self._p.getContactPoints(physicsClientId=self._client):
            a = names.get((point[1], point[3]), f"body{point[1]}")
            b = names.get((point[2], point[4]), f"body{point[2]}")
            out.append(Contact(a, b, tuple(float(x) for x in point[5]), float(point[9])))
        return out

    def max_contact_force_n(self, bodies: Collection[str] | None = None) -> float:
        """Largest normal force of the contact points now (N); with ``bodies``, only of contacts
        that touch one of the named bodies or links."""
        self._require()
        points = self._p.getContactPoints(physicsClientId=self._client)
        if bodies is None:
            return float(max((pt[9] for pt in points), default=0.0))
        missing = sorted(b for b in bodies if b not in self._bodies)
        if missing:
            raise SimulationError(f"unknown body(ies) {', '.join(map(repr, missing))}",
                                  hint=f"known bodies: {', '.join(self._bodies)}")
        keys = {self._bodies[b] for b in bodies}
        return float(max((pt[9] for pt in points
                          if (pt[1], pt[3]) in keys or (pt[2], pt[4]) in keys), default=0.0))

    def body_position(self, body: str) -> np.ndarray:
        """World position (m): a link's frame origin (``getLinkState`` index 4), or a base's
        position (``getBasePositionAndOrientation``, the base's inertial frame)."""
        self._require()
        key = self._bodies.get(body)
        if key is None:
            raise SimulationError(f"unknown body {body!r}",
                                  hint=f"known bodies: {', '.join(self._bodies)}")
        uid, link = key
        p, c = self._p, self._client
        if link < 0:
            return np.array(p.getBasePositionAndOrientation(uid, physicsClientId=c)[0])
        return np.array(p.getLinkState(uid, link, computeForwardKinematics=True,
                                       physicsClientId=c)[4])

    def body_names(self) -> tuple[str, ...]:
        """Names of all bases and links."""
        self._require()
        return tuple(self._bodies)

    @property
    def native(self) -> int:
        """The PyBullet client id (pass it as ``physicsClientId=``)."""
        self._require()
        return self._client

    def _disconnect(self) -> None:
        if self._client is not None and self._p is not None:
            try:
                if self._p.isConnected(physicsClientId=self._client):
                    self._p.disconnect(physicsClientId=self._client)
            finally:
                self._client = None

    def close(self) -> None:
        """Disconnect the client. Safe to call more than once."""
        self._disconnect()
        self._closed = True

    def __del__(self) -> None:  # pragma: no cover - interpreter shutdown order varies
        try:
            self._disconnect()
        except Exception:
            pass
