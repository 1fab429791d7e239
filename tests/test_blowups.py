"""Physics blow-ups are caught where they happen: one SimulationError naming the simulation, the
simulated time and the config keys that usually cause it; never a NaN handed on, never a
MUJOCO_LOG.TXT in the current directory."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from musician.errors import SimulationError
from musician_backends import MujocoBackend, PybulletBackend
from musician_backends.test_scene import key_scene


def test_a_far_too_stiff_spring_stops_mujoco_at_the_first_unstable_step(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    part = dataclasses.replace(key_scene(spring_n_m_rad=1e12), instability_hints=("spring_n_m_rad",))
    backend = MujocoBackend()
    backend.load([part], timestep_s=0.005)
    steps = 0
    with pytest.raises(SimulationError) as caught:
        for steps in range(1, 201):
            backend.step(1)
    message = caught.value.one_line()
    # MuJoCo warns and resets the state; the run stops at that step instead of going on from rest
    assert f"MuJoCo simulation of key_scene became unstable at t = {(steps - 1) * 0.005:.4f} s" in message
    assert steps < 40 and "QACC" in message and "joint 'key_hinge'" in message and "spring_n_m_rad" in message
    backend.reset(0)  # a reset clears MuJoCo's warnings
    with pytest.raises(SimulationError) as many:
        backend.step(200)  # one C call: the time is still that of the first unstable step
    assert f"at t = {(steps - 1) * 0.005:.4f} s" in many.value.one_line()
    backend.close()
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_pybullet_refuses_a_state_gone_nan_within_ten_milliseconds():
    import pybullet

    part = dataclasses.replace(key_scene(), instability_hints=("spring_n_m_rad",))
    backend = PybulletBackend()
    backend.load([part], timestep_s=0.001)
    backend.step(20)
    key = pybullet.getBodyUniqueId(0, physicsClientId=backend.native)
    pybullet.resetJointState(key, 0, float("nan"), physicsClientId=backend.native)
    with pytest.raises(SimulationError) as caught:
        for _ in range(10):
            backend.step(1)
    message = caught.value.one_line()
    assert "PyBullet simulation of key_scene became unstable at t = 0.03" in message
    assert "spring_n_m_rad" in message
    backend.close()


def test_a_normal_scene_runs_without_a_false_alarm():
    for engine in (MujocoBackend, PybulletBackend):
        backend = engine()
        backend.load([key_scene()], timestep_s=0.001)
        backend.step(300)
        assert np.all(np.isfinite(backend.joint_state().positions))
        backend.close()


def test_piano_with_stiff_keys_fails_as_a_simulation_error_not_as_the_target(tmp_path):
    # 1e12 (the case) is now refused by the field's range; the stiffest key the range
    # allows still blows up at the coarsest timestep it allows, and must be caught as such
    done = subprocess.run([sys.executable, "-m", "musician.cli", "run", "--plugin", "piano_hand",
                           "--set", "key_stiffness_nm_per_rad=1000", "--set", "timestep_s=0.005",
                           "--out", str(tmp_path / "run"), "--quiet"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: SimulationError: the MuJoCo simulation")
    assert "key_stiffness_nm_per_rad" in lines[0] and "t = 0.0" in lines[0]  # within 0.1 s
    assert "never played" not in lines[0]
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "Nan, Inf" not in done.stdout  # MuJoCo's own printout is routed to the log


def test_xylophone_env_raises_instead_of_returning_nan_observations(monkeypatch):
    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import XylophoneEnv

    env = XylophoneEnv(config=XylophoneConfig(support_stiffness_n_m=1e12))
    with pytest.raises(SimulationError) as caught:
        env.reset(seed=0)
        for _ in range(45):
            env.step(env.action_space.sample())
    assert "joint 'bar_84_support'" in caught.value.one_line()
    assert "support_stiffness_n_m" in caught.value.one_line()
    env.close()
    # thumb_kp=1e12: the servo's torque limit keeps it stable; whatever happens, never a NaN
    env = XylophoneEnv(config=XylophoneConfig(thumb_kp=1e12))
    env.action_space.seed(0)
    for seed in range(2):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, reward, done, _, _ = env.step(env.action_space.sample())
            assert np.all(np.isfinite(obs)) and np.isfinite(reward)
    # a state gone NaN in any other way (engine without blow-up detection) is refused too
    monkeypatch.setattr(env.actuator, "joint_angles", lambda backend: (float("nan"), 0.0))
    with pytest.raises(SimulationError) as caught:
        env.reset(seed=0)
    assert "xylophone environment became unstable" in caught.value.one_line()
    assert "thumb_kp" in caught.value.one_line()
    env.close()


def test_a_nan_control_stops_mujoco_at_once():
    backend = MujocoBackend()
    backend.load([key_scene()], timestep_s=0.001)
    backend.step(10)
    backend.set_controls({"striker_slide": float("nan")})
    with pytest.raises(SimulationError, match=r"unstable at t = 0\.0100 s .*CTRL at ACTUATOR 0"):
        backend.step(1)
    backend.close()
