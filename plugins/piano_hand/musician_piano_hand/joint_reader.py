"""Joint angles read every physics step without the backend's per-call bookkeeping.

The keyboard listens and the hand senses every step (or control period); the backend's
:meth:`~musician.interfaces.PhysicsBackend.joint_state` looks the joints up and builds a
``JointState`` each time. On the MuJoCo backend, :class:`JointReader` looks the joints' addresses up
once (through the backend's public ``native`` handle) and reads ``qpos``/``qvel`` directly: the
same numbers, as plain floats. On any other backend it falls back to ``joint_state``.
"""

from __future__ import annotations

from operator import itemgetter
from typing import Any, Callable, Sequence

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
        self._qpos_all: Any = None
        self._qvel_all: Any = None
        self._qpos_view: Any = None
        self._qvel_view: Any = None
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
                # MjData's qpos/qvel stay where they are for its whole life: views read them
                self._qpos_all, self._qvel_all = self._data.qpos, self._data.qvel
                if type(self._qpos) is slice:
                    self._qpos_view = self._qpos_all[self._qpos]
                if type(self._qvel) is slice:
                    self._qvel_view = self._qvel_all[self._qvel]

    def positions(self) -> list[float]:
        """Joint positions now (rad or m)."""
        view = self._qpos_view
        if view is not None:
            return view.tolist()
        if self._qpos is None:
            return self.backend.joint_state(self.joints).positions.tolist()
        return list(self._qpos(self._qpos_all.tolist()))

    def velocities(self) -> list[float]:
        """Joint velocities now (rad/s or m/s)."""
        view = self._qvel_view
        if view is not None:
            return view.tolist()
        if self._qvel is None:
            return self.backend.joint_state(self.joints).velocities.tolist()
        return list(self._qvel(self._qvel_all.tolist()))

    def positions_and_velocities(self, first_velocity: int = 0) -> list[float]:
        """The joints' positions, then the velocities of ``joints[first_velocity:]`` (the same
        floats as ``positions() + velocities()[first_velocity:]``, a new list), read as a few
        strided views of ``qpos``/``qvel`` (runs of evenly spaced addresses: the hand's proximal
        joints every other one, the keys one after another)."""
        if self._qpos is None:
            state = self.backend.joint_state(self.joints)
            return state.positions.tolist() + state.velocities.tolist()[first_velocity:]
        views = self._both.get(first_velocity)
        if views is None:
            views = self._both[first_velocity] = (
                _strided_views(self._qpos_all, self._addresses[0])
                + _strided_views(self._qvel_all, self._addresses[1][first_velocity:]))
        out: list[float] = []
        for view in views:
            out += view.tolist()
        return out

    def positions_reader(self) -> Callable[[], list[float]]:
        """A function of no arguments giving :meth:`positions` (the same floats, a new list each
        call): on the MuJoCo backend with consecutive joints the view's own ``tolist``, which
        spares the keyboard's every-step listening one Python call."""
        view = self._qpos_view
        return view.tolist if view is not None else self.positions

    def values_reader(self, first_velocity: int = 0) -> Callable[[], list[float]]:
        """A function of no arguments giving :meth:`positions_and_velocities` of
        ``first_velocity`` (the same floats, a new list each call), its views looked up once:
        the hand senses every control period."""
        if self._qpos is None:
            return lambda: self.positions_and_velocities(first_velocity)
        self.positions_and_velocities(first_velocity)  # builds the views
        views = tuple(view.tolist for view in self._both[first_velocity])
        if len(views) == 3:  # the hand's proximal joints, the keys' angles, the keys' speeds
            a, b, c = views
            return lambda: a() + b() + c()

        def read() -> list[float]:
            out: list[float] = []
            for tolist in views:
                out += tolist()
            return out

        return read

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


def _strided_views(array: Any, addresses: list[int]) -> list[Any]:
    """Views of ``array`` that read ``array[addresses]`` in order: each a slice over a run of
    evenly spaced addresses."""
    views = []
    i = 0
    while i < len(addresses):
        j = i + 1
        if j < len(addresses) and addresses[j] > addresses[i]:
            step = addresses[j] - addresses[i]
            while j + 1 < len(addresses) and addresses[j + 1] - addresses[j] == step:
                j += 1
            views.append(array[addresses[i]:addresses[j] + 1:step])
            i = j + 1
        else:
            views.append(array[addresses[i]:addresses[i] + 1])
            i += 1
    return views


def _mujoco_native(backend: PhysicsBackend) -> Any:
    """``(MjModel, MjData)`` of a MuJoCo backend, else ``None``."""
    try:
        native = backend.native
        model, data = native
    except (AttributeError, TypeError, ValueError, NotImplementedError, MusicianError):
        return None
    module = type(model).__module__
    return (model, data) if module.startswith("mujoco") else None
