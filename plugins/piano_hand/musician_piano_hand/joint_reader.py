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
        model_data = _mujoco_native(backend)
        if model_data is not None:
            import mujoco

            model, self._data = model_data
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
            if min(ids) >= 0:
                self._qpos = _index([int(model.jnt_qposadr[i]) for i in ids])
                self._qvel = _index([int(model.jnt_dofadr[i]) for i in ids])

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

    def time_s(self) -> float:
        """Simulated time (s)."""
        return float(self._data.time) if self._qpos is not None else self.backend.time_s


def _index(addresses: list[int]) -> Any:
    """A slice for consecutive addresses (a view, no copy), else a getter of those items from
    the whole array as a list (faster than numpy's fancy indexing for a few joints)."""
    first = addresses[0]
    if addresses == list(range(first, first + len(addresses))):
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
