"""The MuJoCo backend: MJCF fragments of all model parts merged into one ``<mujoco>`` document.

Document the backend writes (parts supply everything inside the sections)::

    <mujoco model="musician">
      <compiler angle="radian" autolimits="true"/>
      <option timestep="..." gravity="..." integrator="implicitfast" [part option attributes]/>
      <default>...</default> <asset>...</asset> <worldbody>...</worldbody>
      <contact>...</contact> <equality>...</equality> <tendon>...</tendon>
      <actuator>...</actuator> <sensor>...</sensor>
    </mujoco>

Angles in the fragments are therefore in **radians** (``range``, ``euler``, ``ref``), and a
``range`` implies ``limited``. A part may add attributes to ``<option>`` (not ``timestep`` or
``gravity``, which :meth:`MujocoBackend.load` sets) through the pseudo-section ``"option"``, e.g.
``{"option": 'cone="elliptic" impratio="10"'}``; parts must not contradict each other there.

Joints, bodies and actuators are addressed by their MJCF names; unnamed joints are left out of
:meth:`MujocoBackend.joint_names`. A free or ball joint reports its first position coordinate and
first velocity coordinate in :meth:`MujocoBackend.joint_state` and cannot be set by
:meth:`MujocoBackend.set_joint_positions`.

Blow-ups: MuJoCo meets a NaN, infinite or huge position, velocity or acceleration by warning and
resetting the state (``mjWARN_BADQPOS``/``BADQVEL``/``BADQACC``; ``BADCTRL`` for bad controls), so
a run would go on from rest and fail later for another reason. :meth:`MujocoBackend.step` counts
these warnings in ``mjData.warning`` and raises :class:`SimulationError` at the first one, naming
the parts, the simulated time and the parts' ``instability_hints``. MuJoCo's warning text goes to
the ``musician_backends.mujoco_backend`` logger instead of stdout and ``MUJOCO_LOG.TXT`` in the
current directory (:func:`route_mujoco_warnings`).
"""

from __future__ import annotations

import logging
import re
from collections import deque
from functools import partial
from typing import Any, Collection, Mapping, Sequence

import numpy as np

from musician.errors import SimulationError, exception_line
from musician.interfaces import ModelPart, PhysicsBackend
from musician.types import Contact, JointState

from musician_backends.instability import hint_keys, instability_error

log = logging.getLogger(__name__)

UNSTABLE_WARNINGS: tuple[str, ...] = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC",
                                      "mjWARN_BADCTRL")
"""MuJoCo warnings that mean the simulation blew up (MuJoCo resets the state on the first three)."""

_MESSAGES: list[str] = []
"""MuJoCo warning texts since the last :meth:`MujocoBackend.step` looked (see
:func:`route_mujoco_warnings`)."""


def _collect_warning(message: str) -> None:
    _MESSAGES.append(" ".join(str(message).split()))
    del _MESSAGES[:-100]  # keep the latest only


def route_mujoco_warnings(mujoco: Any) -> None:
    """Send MuJoCo's warnings to this module instead of stdout and ``MUJOCO_LOG.TXT`` (MuJoCo
    writes that file into the current directory whenever it warns). Idempotent, process-wide."""
    if mujoco.get_mju_user_warning() is not _collect_warning:
        mujoco.set_mju_user_warning(_collect_warning)

SECTIONS: tuple[str, ...] = ("default", "asset", "worldbody", "contact", "equality", "tendon",
                             "actuator", "sensor")
"""MJCF sections a part may contribute to, in document order."""

OPTION_KEY = "option"
"""Pseudo-section: extra attributes of ``<option>`` (a string of ``name="value"`` pairs)."""

_CONSUME = deque(maxlen=0).extend
"""Runs an iterator to its end, keeping nothing (drives :meth:`MujocoBackend.set_controls`'s
C-level loop)."""

_SCALAR_CONTACTS = 8
"""Up to this many contacts, :meth:`MujocoBackend.max_contact_force_n` loops in Python (faster than
numpy for few contacts); beyond, it is vectorised."""

DEFAULT_INTEGRATOR = "implicitfast"
"""Integrator unless a part's option attributes name another (stable with stiff position gains)."""


def merge_mjcf(parts: Sequence[ModelPart], timestep_s: float,
               gravity_m_s2: tuple[float, float, float]) -> str:
    """The ``<mujoco>`` document of ``parts``, sections concatenated in part order.

    Raises :class:`SimulationError` for an unknown section name.
    """
    chunks: dict[str, list[str]] = {s: [] for s in SECTIONS}
    option_attrs: list[str] = []
    for part in parts:
        for section, text in part.mjcf.items():
            if section == OPTION_KEY:
                if "timestep" in text or "gravity" in text:
                    raise SimulationError(
                        f"model part {part.name!r}: option attributes may not set timestep or "
                        "gravity", hint="pass timestep_s/gravity_m_s2 to load()")
                option_attrs.append(text.strip())
            elif section in chunks:
                chunks[section].append(text)
            else:
                raise SimulationError(
                    f"model part {part.name!r} has unknown MJCF section {section!r}",
                    hint=f"use one of {', '.join(SECTIONS)} or {OPTION_KEY!r}")
    extra = " ".join(a for a in option_attrs if a)
    if "integrator" not in extra:
        extra = f'integrator="{DEFAULT_INTEGRATOR}" {extra}'.strip()
    gx, gy, gz = (float(g) for g in gravity_m_s2)
    lines = ['<mujoco model="musician">',
             '  <compiler angle="radian" autolimits="true"/>',
             f'  <option timestep="{float(timestep_s)!r}" gravity="{gx!r} {gy!r} {gz!r}" {extra}/>']
    for section in SECTIONS:
        if chunks[section]:
            lines.append(f"  <{section}>")
            lines.extend(chunks[section])
            lines.append(f"  </{section}>")
    lines.append("</mujoco>")
    return "\n".join(lines)


def _counts_view(data: Any, indices: Sequence[int]) -> np.ndarray | None:
    """A live view of ``data.warning.number`` at ``indices`` where they are consecutive (MuJoCo
    numbers the unstable warnings one after another) and the bindings give a view, not a copy
    (which would not see later warnings); else ``None``."""
    numbers = data.warning.number
    first, last = min(indices), max(indices)
    if list(indices) != list(range(first, last + 1)) or numbers.base is None:
        return None
    return numbers[first:last + 1]


class MujocoBackend(PhysicsBackend):
    """MuJoCo behind :class:`musician.PhysicsBackend`.

    Controls are MuJoCo actuator controls (``data.ctrl``) by ``<actuator>`` name; MuJoCo clamps
    them to ``ctrlrange`` where the actuator is ``ctrllimited``. ``native`` is ``(model, data)``.
    """

    name = "mujoco"
    requires = ("mujoco",)

    def __init__(self) -> None:
        self._model: Any = None
        self._data: Any = None
        self._xml: str = ""
        self._timestep_s = 0.001
        self._closed = False
        self._joint_names: tuple[str, ...] = ()
        self._joint_qadr: dict[str, int] = {}
        self._joint_dadr: dict[str, int] = {}
        self._joint_scalar: dict[str, bool] = {}
        self._state_index: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._actuator_id: dict[str, int] = {}
        self._body_id: dict[str, int] = {}
        self._body_names: tuple[str, ...] = ()
        self._pyramidal = True
        self._geom_masks: dict[frozenset[str], np.ndarray] = {}
        self._part_names: tuple[str, ...] = ()
        self._hints: tuple[str, ...] = ()
        self._unstable: list[tuple[str, Any]] = []
        self._unstable_counts: Any = None
        """Live view of ``data.warning.number`` at the :data:`UNSTABLE_WARNINGS` (``None``:
        :meth:`step` reads ``_unstable`` one by one)."""
        self._unstable_now: Any = None
        """A function of no arguments: whether an unstable warning has happened since the last
        reset (``any`` of a live ``memoryview`` of ``_unstable_counts``, which reads the same
        MjData memory without numpy's per-call overhead; else the counters one by one)."""
        self._mj_step: Any = None
        self._ctrl: Any = None
        """``data.ctrl``, a view that stays valid as long as the data (set every control period)."""
        self._store_control: Any = None
        """``memoryview(data.ctrl).__setitem__``: storing a float through it is about twice as
        fast as numpy's item assignment and writes the same double."""
        self._mj_contact_force: Any = None
        self._wrench = np.zeros(6)
        self._wrench_memory = memoryview(self._wrench)
        """``_wrench`` read as plain floats (its items without numpy scalars)."""

    # -- building ------------------------------------------------------------------------------

    def load(self, parts: Sequence[ModelPart], timestep_s: float = 0.001,
             gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81)) -> None:
        """Merge the parts' MJCF, compile it and run ``mj_forward``.

        Raises :class:`SimulationError` with MuJoCo's message when the document does not compile,
        and "part X has no MJCF model" for a part that has only a PyBullet builder (a part with
        neither is an empty part, allowed).
        """
        import mujoco

        if self._closed:
            raise SimulationError("the MuJoCo backend is closed", hint="create a new backend")
        if not timestep_s > 0:
            raise SimulationError(f"timestep_s must be positive, got {timestep_s}")
        route_mujoco_warnings(mujoco)
        for part in parts:
            if not part.mjcf and part.pybullet is not None:
                raise SimulationError(f"part {part.name!r} has no MJCF model",
                                      hint="give its ModelPart mjcf fragments, or run the plugin "
                                           "on the pybullet backend (registrar.uses_backend)")
        xml = merge_mjcf(parts, timestep_s, gravity_m_s2)
        names = ", ".join(p.name for p in parts) or "no parts"
        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except Exception as error:  # MuJoCo raises ValueError; XML errors vary.
            raise SimulationError(f"MuJoCo could not compile the model of {names}: "
                                  f"{exception_line(error)}",
                                  hint="check the MJCF fragments of the model parts") from None
        self._xml = xml
        self._model = model
        self._data = mujoco.MjData(model)
        self._timestep_s = float(model.opt.timestep)
        self._pyramidal = int(model.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
        self._index_names(mujoco)
        self._part_names = tuple(p.name for p in parts)
        self._hints = hint_keys(parts)
        indices = [int(getattr(mujoco.mjtWarning, name)) for name in UNSTABLE_WARNINGS]
        self._unstable = [(name, self._data.warning[i]) for name, i in zip(UNSTABLE_WARNINGS, indices)]
        self._unstable_counts = _counts_view(self._data, indices)
        if self._unstable_counts is None:
            self._unstable_now = lambda: any(stat.number for _, stat in self._unstable)
        else:
            self._unstable_now = partial(any, memoryview(self._unstable_counts))
        self._mj_step, self._mj_contact_force = mujoco.mj_step, mujoco.mj_contactForce
        self._ctrl = self._data.ctrl
        self._store_control = memoryview(self._ctrl).__setitem__
        mujoco.mj_forward(model, self._data)
        self._report_warnings()

    def _index_names(self, mujoco: Any) -> None:
        m = self._model
        free_or_ball = {int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)}
        joints = []
        self._joint_qadr.clear()
        self._joint_dadr.clear()
        self._joint_scalar.clear()
        self._state_index.clear()
        for j in range(m.njnt):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            if not name:
                continue
            joints.append(name)
            self._joint_qadr[name] = int(m.jnt_qposadr[j])
            self._joint_dadr[name] = int(m.jnt_dofadr[j])
            self._joint_scalar[name] = int(m.jnt_type[j]) not in free_or_ball
        self._joint_names = tuple(joints)
        self._actuator_id = {}
        for a in range(m.nu):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
            if name:
                self._actuator_id[name] = a
        self._body_id = {}
        bodies = []
        for b in range(m.nbody):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
            self._body_id[name] = b
            bodies.append(name)
        self._body_names = tuple(bodies)
        self._geom_masks = {}

    def _require(self) -> None:
        if self._closed:
            raise SimulationError("the MuJoCo backend is closed", hint="create a new backend")
        if self._model is None:
            raise SimulationError("the MuJoCo backend has no model", hint="call load() first")

    # -- time ----------------------------------------------------------------------------------

    def reset(self, seed: int) -> None:
        """``mj_resetData`` + ``mj_forward``. MuJoCo is deterministic; ``seed`` changes nothing."""
        import mujoco

        self._require()
        mujoco.mj_resetData(self._model, self._data)
        mujoco.mj_forward(self._model, self._data)

    def step(self, n: int = 1) -> None:
        """``n`` calls of ``mj_step`` (one C call). Raises :class:`SimulationError` if MuJoCo
        warned that the simulation became unstable (see the module docstring).

        It runs every physics step of a World: the unstable warnings' counters are read through
        one live ``memoryview`` (all zero: none happened) instead of one attribute at a time, and
        the simulated time is not read (a blow-up takes it from MuJoCo's own warning text)."""
        data = self._data
        if data is None:  # closed or never loaded (close() drops the data)
            self._require()
        if n > 0:
            self._mj_step(self._model, data, int(n))
            if self._unstable_now():
                self._blow_up()
            if _MESSAGES:
                self._report_warnings()

    def _report_warnings(self) -> None:
        """Log MuJoCo's warnings gathered so far (not blow-ups: :meth:`step` raises for those)."""
        for message in _MESSAGES:
            log.warning("MuJoCo: %s", message)
        _MESSAGES.clear()

    def _blow_up(self) -> None:
        """Raise the :class:`SimulationError` of the unstable step that :meth:`step` just ran.

        Its time is the one in MuJoCo's own text of the first warning (``Time = %.4f``: the time
        at the start of the step that warned, the same 4 decimals the message prints); only if
        that text is missing (MuJoCo's warning handler replaced by someone else) the time the
        state holds now (after MuJoCo's reset: within one step of the start, or 0)."""
        import mujoco

        bad = [(name, stat) for name, stat in self._unstable if stat.number]
        first = _MESSAGES[0].rstrip(".") if _MESSAGES else f"MuJoCo warning {bad[0][0]}"
        match = re.search(r"Time = (\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)", first)
        time_s = float(match.group(1)) if match else float(self._data.time)
        joint = ""
        name, stat = bad[0]
        if name != "mjWARN_BADCTRL" and 0 <= int(stat.lastinfo) < self._model.nv:
            jid = int(self._model.dof_jntid[int(stat.lastinfo)])
            joint = mujoco.mj_id2name(self._model, mujoco.mjtObj.mjOBJ_JOINT, jid) or ""
        _MESSAGES.clear()
        first = re.sub(r"\.? ?Time = [0-9.eE+-]+$", "", first)
        where = f", joint {joint!r}" if joint else ""
        reset = "" if name == "mjWARN_BADCTRL" else "; it reset the state"
        raise instability_error("MuJoCo", self._part_names, time_s,
                                f"MuJoCo: {first}{where}{reset}", self._hints)

    @property
    def time_s(self) -> float:
        """Simulated time since the last reset, in seconds."""
        self._require()
        return float(self._data.time)

    @property
    def timestep_s(self) -> float:
        """Physics step in seconds."""
        return self._timestep_s

    # -- joints and controls -------------------------------------------------------------------

    def joint_names(self) -> tuple[str, ...]:
        """Names of all named joints, in model order."""
        self._require()
        return self._joint_names

    def _indices(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        cached = self._state_index.get(names)
        if cached is None:
            missing = [n for n in names if n not in self._joint_qadr]
            if missing:
                raise SimulationError(f"unknown joint(s) {', '.join(map(repr, missing))}",
                                      hint=f"known joints: {', '.join(self._joint_names)}")
            cached = (np.array([self._joint_qadr[n] for n in names], dtype=np.intp),
                      np.array([self._joint_dadr[n] for n in names], dtype=np.intp))
            self._state_index[names] = cached
        return cached

    def joint_state(self, names: Sequence[str] | None = None) -> JointState:
        """Positions (rad or m) and velocities of the named joints (all named if ``None``)."""
        self._require()
        key = self._joint_names if names is None else tuple(names)
        qadr, dadr = self._indices(key)
        return JointState(key, self._data.qpos[qadr], self._data.qvel[dadr])

    def set_joint_positions(self, positions: Mapping[str, float]) -> None:
        """Teleport hinge/slide joints with zero velocity, then ``mj_forward``."""
        import mujoco

        self._require()
        for name, value in positions.items():
            if name not in self._joint_qadr:
                raise SimulationError(f"unknown joint {name!r}",
                                      hint=f"known joints: {', '.join(self._joint_names)}")
            if not self._joint_scalar[name]:
                raise SimulationError(f"joint {name!r} is a free or ball joint; it has no single "
                                      "position to set", hint="use native (model, data) for it")
            self._data.qpos[self._joint_qadr[name]] = float(value)
            self._data.qvel[self._joint_dadr[name]] = 0.0
        mujoco.mj_forward(self._model, self._data)

    def set_controls(self, controls: Mapping[str, float]) -> None:
        """Set ``data.ctrl`` by actuator name; an unknown name raises :class:`SimulationError`."""
        if self._data is None:
            self._require()
        try:  # every control period of a World: the loop runs in C (map), in the mapping's order
            _CONSUME(map(self._store_control, map(self._actuator_id.__getitem__, controls),
                         controls.values()))
        except (KeyError, TypeError, ValueError, OverflowError):
            # an unknown name, or a value only numpy converts (a string of a number): name by
            # name with numpy's rules, as before (the same values; the same error)
            self._set_controls_one_by_one(controls)

    def _set_controls_one_by_one(self, controls: Mapping[str, float]) -> None:
        """:meth:`set_controls` by numpy's item assignment, one name at a time."""
        ctrl = self._ctrl
        ids = self._actuator_id
        for name, value in controls.items():
            index = ids.get(name)
            if index is None:
                raise SimulationError(f"unknown actuator {name!r}",
                                      hint=f"known actuators: {', '.join(ids) or 'none'}")
            ctrl[index] = value

    # -- contacts and bodies -------------------------------------------------------------------

    def _normal_forces(self, geom_mask: np.ndarray | None = None) -> np.ndarray:
        """Normal force (N) of each active contact, vectorised (same as ``mj_contactForce``);
        with ``geom_mask``, only contacts with a masked geom."""
        d = self._data
        ncon = int(d.ncon)
        if ncon == 0:
            return np.zeros(0)
        contact = d.contact
        addr = np.asarray(contact.efc_address[:ncon])
        dim = np.asarray(contact.dim[:ncon])
        valid = addr >= 0
        if geom_mask is not None:
            valid &= geom_mask[np.asarray(contact.geom1[:ncon])] | \
                geom_mask[np.asarray(contact.geom2[:ncon])]
        addr, dim = addr[valid], dim[valid]
        if addr.size == 0:
            return np.zeros(0)
        force = d.efc_force
        if not self._pyramidal:
            return force[addr].copy()
        rows = np.where(dim == 1, 1, 2 * (dim - 1))
        cumulative = np.concatenate(([0.0], np.cumsum(force)))
        return cumulative[addr + rows] - cumulative[addr]

    def _geom_mask(self, bodies: Collection[str]) -> np.ndarray:
        key = frozenset(bodies)
        mask = self._geom_masks.get(key)
        if mask is None:
            missing = sorted(b for b in key if b not in self._body_id)
            if missing:
                raise SimulationError(f"unknown body(ies) {', '.join(map(repr, missing))}",
                                      hint=f"known bodies: {', '.join(self._body_names)}")
            ids = np.array([self._body_id[b] for b in key], dtype=int)
            mask = np.isin(np.asarray(self._model.geom_bodyid), ids)
            self._geom_masks[key] = mask
        return mask

    def max_contact_force_n(self, bodies: Collection[str] | None = None) -> float:
        """Largest normal contact force now (N), without building :class:`Contact` objects.

        ``bodies`` keeps only contacts that touch one of the named bodies, e.g. the
        instrument's.
        """
        d = self._data
        if d is None:
            self._require()
        ncon = d.ncon
        if ncon == 0:
            return 0.0
        if ncon == 1 and bodies is None:  # a World step's usual contact: the loop below, once
            self._mj_contact_force(self._model, d, 0, self._wrench)
            value = self._wrench_memory[0]  # wrench[0] as a Python float, the same number
            return value if value > 0.0 else 0.0
        if bodies is not None:
            forces = self._normal_forces(self._geom_mask(bodies))
            return float(forces.max()) if forces.size else 0.0
        if ncon > _SCALAR_CONTACTS:
            forces = self._normal_forces()
            return float(forces.max()) if forces.size else 0.0
        # few contacts (the usual case, every physics step of a World): MuJoCo's own
        # mj_contactForce per contact, whose normal is the sum of a pyramidal contact's edge
        # forces in row order (or an elliptic contact's first row), zero for an excluded one
        model, wrench, contact_force = self._model, self._wrench, self._mj_contact_force
        normal = self._wrench_memory
        best = 0.0
        for i in range(ncon):
            contact_force(model, d, i, wrench)
            value = normal[0]
            if value > best:
                best = value
        return float(best)

    def contacts(self) -> list[Contact]:
        """Active contacts: body names, position (m) and normal force (N, ``mj_contactForce``)."""
        import mujoco

        self._require()
        m, d = self._model, self._data
        out: list[Contact] = []
        wrench = np.zeros(6)
        names = self._body_names
        for i in range(int(d.ncon)):
            c = d.contact[i]
            if c.efc_address < 0:
                continue
            mujoco.mj_contactForce(m, d, i, wrench)
            body_a = names[int(m.geom_bodyid[c.geom1])]
            body_b = names[int(m.geom_bodyid[c.geom2])]
            out.append(Contact(body_a, body_b, tuple(float(x) for x in c.pos), float(wrench[0])))
        return out

    def body_position(self, body: str) -> np.ndarray:
        """World position (m) of body ``body``'s frame (``data.xpos``)."""
        self._require()
        index = self._body_id.get(body)
        if index is None:
            raise SimulationError(f"unknown body {body!r}",
                                  hint=f"known bodies: {', '.join(self._body_names)}")
        return self._data.xpos[index].copy()

    def body_names(self) -> tuple[str, ...]:
        """Names of all bodies (``"world"`` first; unnamed bodies as ``body<i>``)."""
        self._require()
        return self._body_names

    def actuator_names(self) -> tuple[str, ...]:
        """Names of all named actuators."""
        self._require()
        return tuple(self._actuator_id)

    @property
    def xml(self) -> str:
        """The merged MJCF document of the last :meth:`load`."""
        return self._xml

    @property
    def native(self) -> Any:
        """``(mujoco.MjModel, mujoco.MjData)``."""
        self._require()
        return self._model, self._data

    def close(self) -> None:
        """Drop the model and data. Safe to call more than once."""
        self._model = None
        self._data = None
        self._closed = True
