"""Joint control helpers that work in every engine.

:func:`pd_torques` turns joint targets into PD torques, ``tau = kp (q* - q) + kd (q'* - q')``,
clipped to ``max_torque``. Return it from an actuator's ``controls()`` for joints the backend
drives by torque: in PyBullet, joints not listed in :attr:`ModelPart.position_motors` (their
control value is a torque in N m, or a force in N for a slide joint); in MuJoCo, ``<motor>``
actuators named like the joints. The torque is held for one control period, so keep
``Actuator.control_period_s`` close to the physics step for stiff gains.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from musician.types import JointState


def _per_joint(value: float | Mapping[str, float], names: Sequence[str], what: str) -> np.ndarray:
    if isinstance(value, Mapping):
        missing = [n for n in names if n not in value]
        if missing:
            raise KeyError(f"{what} has no value for joint(s) {', '.join(missing)}")
        return np.array([float(value[n]) for n in names])
    return np.full(len(names), float(value))


def pd_torques(state: JointState, targets: Mapping[str, float],
               kp: float | Mapping[str, float], kd: float | Mapping[str, float],
               max_torque: float | Mapping[str, float] | None = None,
               target_velocities: Mapping[str, float] | None = None) -> dict[str, float]:
    """PD torques (N m, or N for slide joints) for the joints of ``targets``.

    Parameters
    ----------
    state:
        Current joint state (``backend.joint_state(names)``); must include every target joint.
    targets:
        Target position of each joint (rad or m).
    kp, kd:
        Gains, one for all joints or one per joint: N m/rad and N m s/rad (N/m, N s/m).
    max_torque:
        Symmetric limit on each torque (``None``: unlimited). A strike of variable strength can
        set it per command.
    target_velocities:
        Target velocities (rad/s or m/s); zero where not given.
    """
    names = list(targets)
    q = np.array([state.position(n) for n in names])
    v = np.array([state.velocity(n) for n in names])
    want_q = np.array([float(targets[n]) for n in names])
    want_v = np.array([float((target_velocities or {}).get(n, 0.0)) for n in names])
    tau = _per_joint(kp, names, "kp") * (want_q - q) + _per_joint(kd, names, "kd") * (want_v - v)
    if max_torque is not None:
        limit = _per_joint(max_torque, names, "max_torque")
        tau = np.clip(tau, -limit, limit)
    return {n: float(t) for n, t in zip(names, tau)}
