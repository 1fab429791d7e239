"""Both engines symmetric: a part missing its model for one engine is named; per-command motor
force (PyBullet) and PD torques (every engine)."""

from __future__ import annotations

import numpy as np
import pytest

from musician import JointState, ModelPart, SimulationError
from musician.control import pd_torques
from musician_backends import MujocoBackend, PybulletBackend
from musician_backends.test_scene import key_scene


def test_a_part_without_a_model_for_the_engine_is_named():
    with pytest.raises(SimulationError, match="part 'glass' has no MJCF model"):
        MujocoBackend().load([ModelPart("glass", pybullet=lambda client: None)])
    with pytest.raises(SimulationError, match="part 'pad' has no PyBullet model"):
        PybulletBackend().load([ModelPart("pad", mjcf={"worldbody": "<body/>"})])
    for engine in (MujocoBackend, PybulletBackend):  # an empty part is fine in both
        backend = engine()
        backend.load([ModelPart("nothing")])
        backend.close()


def slide_after(backend: PybulletBackend, force_n: float | None, steps: int = 40) -> float:
    backend.reset(0)
    start = backend.joint_state(("striker_slide",)).positions[0]
    backend.set_controls({"striker_slide": start - 0.2})
    if force_n is not None:
        backend.set_motor_forces({"striker_slide": force_n})
    backend.step(steps)
    return float(start - backend.joint_state(("striker_slide",)).positions[0])


def test_pybullet_motor_force_can_change_per_command_and_reset_restores_it():
    backend = PybulletBackend()
    backend.load([key_scene(drop_height_m=0.2, driven=True)])
    default = slide_after(backend, None)
    weak, strong = slide_after(backend, 0.5), slide_after(backend, 20.0)
    assert strong > 2 * weak > 0
    assert slide_after(backend, None) == pytest.approx(default)  # reset restored the force
    with pytest.raises(SimulationError, match="not a position motor"):
        backend.set_motor_forces({"key_hinge": 1.0})
    backend.close()


def test_pd_torques_follow_the_law_and_clip():
    state = JointState(("a", "b"), np.array([0.0, 1.0]), np.array([0.0, 2.0]))
    tau = pd_torques(state, {"a": 0.5, "b": 1.0}, kp=10.0, kd={"a": 1.0, "b": 0.5})
    assert tau == pytest.approx({"a": 5.0, "b": -1.0})
    assert pd_torques(state, {"a": 0.5}, kp=10.0, kd=0.0, max_torque=2.0) == {"a": 2.0}


def test_pd_torques_drive_a_pybullet_torque_joint_to_its_target():
    backend = PybulletBackend()
    backend.load([key_scene(drop_height_m=0.2)], gravity_m_s2=(0.0, 0.0, 0.0))
    backend.reset(0)
    start = backend.joint_state(("striker_slide",)).positions[0]
    goal = {"striker_slide": start - 0.05}
    for _ in range(1500):
        backend.set_controls(pd_torques(backend.joint_state(("striker_slide",)), goal,
                                        kp=20.0, kd=2.0, max_torque=5.0))
        backend.step(1)
    assert backend.joint_state(("striker_slide",)).positions[0] == pytest.approx(goal["striker_slide"], abs=2e-3)
    backend.close()
