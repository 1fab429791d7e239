"""Joint angles read every physics step without the backend's per-call bookkeeping.

The keyboard listens and the hand senses every step (or control period); the backend's
:meth:`~musician.interfaces.PhysicsBackend.joint_state` looks the joints up and builds a
``JointState`` each time. On the MuJoCo backend, :class:`JointReader` looks the joints' addresses up
once (through the backend's public ``native`` handle) and reads ``qpos``/``qvel`` directly: the
same numbers, as plain floats. On any other backend it falls back to ``joint_state``.
"""

from __future__ import annotations

from operator import itemgetter
from typing import Any, Sequence

from musician.errors import MusicianError
from musician.interfaces import PhysicsBackend


class JointReader:
    """Positions (rad) and velocities (rad/s) of ``joints`` in ``backend``, as lists of floats.

    Build it after the backend has loaded its model (its addresses are those of that model).
    """

    def __init__(self, backend: PhysicsBackend, joints: Sequence[str]) -> None:
        self.backend = backend
        self.joints = tuple(joints)
        self._data: Any = None
        self._qpos: Any = None
        self._qvel: Any = None
        self._both: dict[int, Any] = {}
        self._addresses: tuple[list[int], list[int]] = ([], [])
        model_data = _mujoco_native(backend)
        if model_data is not None:
            import mujoco

            model, self._data = model_data
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
            if min(ids) >= 0:
                self._addresses = ([int(model.jnt_qposadr[i]) for i in ids],
                                   [int(model.jnt_dofadr[i]) for i in ids])
                self._qpos = _index(self._addresses[0])
                self._qvel = _index(self._addresses[1])

    def positions(self) -> list[float]:
        """Joint positions now (rad or m)."""
        if self._qpos is None:
            return self.backend.joint_state(self.joints).positions.tolist()
        if type(self._qpos) is slice:
            return self._data.qpos[self._qpos].tolist()
        return list(self._qpos(self._data.qpos.tolist()))

    def velocities(self) -> list[float]:
        """Joint velocities now (rad/s or m/s)."""
        if self._qvel is None:
            return self.backend.joint_state(self.joints).velocities.tolist()
        if type(self._qvel) is slice:
            return self._data.qvel[self._qvel].tolist()
        return list(self._qvel(self._data.qvel.tolist()))

    def positions_and_velocities(self, first_velocity: int = 0) -> tuple[float, ...]:
        """The joints' positions, then the velocities of ``joints[first_velocity:]``, in one
        read of the state (the same floats as ``positions() + velocities()[first_velocity:]``)."""
        if self._qpos is None:
            state = self.backend.joint_state(self.joints)
            return tuple(state.positions.tolist() + state.velocities.tolist()[first_velocity:])
        getter = self._both.get(first_velocity)
        if getter is None:
            nq = len(self._data.qpos)
            addresses = self._addresses[0] + [nq + a for a in self._addresses[1][first_velocity:]]
            getter = self._both[first_velocity] = _index(addresses, always_getter=True)
        data = self._data
        return getter(data.qpos.tolist() + data.qvel.tolist())

    def time_s(self) -> float:
        """Simulated time (s)."""
        return float(self._data.time) if self._qpos is not None else self.backend.time_s


def _index(addresses: list[int], always_getter: bool = False) -> Any:
    """A slice for consecutive addresses (a view, no copy), else (or with ``always_getter``) a
    getter of those items, as a tuple, from the whole array as a list (faster than numpy's fancy
    indexing for a few joints)."""
    first = addresses[0]
    if not always_getter and addresses == list(range(first, first + len(addresses))):
        return slice(first, first + len(addresses))
    getter = itemgetter(*addresses)
    if len(addresses) == 1:
        return lambda values: (getter(values),)
    return getter


def _mujoco_native(backend: PhysicsBackend) -> Any:
    """``(MjModel, MjData)`` of a MuJoCo backend, else ``None``."""
    try:
        native = backend.native
        model, data = native
    except (AttributeError, TypeError, ValueError, NotImplementedError, MusicianError):
        return None
    module = type(model).__module__
    return (model, data) if module.startswith("mujoco") else None
