"""Tests of the ``backends`` plugin: MuJoCo and PyBullet behind :class:`musician.PhysicsBackend`.

The cross-engine test runs the shared key scene (:mod:`musician_backends.test_scene`) on both
engines. Its tolerances (engine differences, not measurement noise; measured values on the
default scene are in the comments):

- first key-striker contact: within ``CONTACT_TOL_S`` = 2 ms (measured: 0 ms),
- key travel (largest angle) in a free stroke: within ``TRAVEL_TOL_REL`` = 8 % of the mean
  (measured: 3.0 %),
- time of the largest angle: within ``PEAK_TOL_S`` = 8 ms (measured: 4 ms),
- against the bottom stop (hard strike): both within ``STOP_TOL_REL`` = 5 % of the stop angle
  (measured: +2.2 % MuJoCo, +3.5 % PyBullet).
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from musician.errors import SimulationError
from musician.interfaces import ModelPart, PhysicsBackend
from musician.registry import PluginRegistry
from musician_backends import MujocoBackend, PybulletBackend
from musician_backends.test_scene import (GRAVITY_M_S2, STRIKE_X_M, STRIKER_MASS_KG, key_scene,
                                           strike)

CONTACT_TOL_S = 0.002
TRAVEL_TOL_REL = 0.08
PEAK_TOL_S = 0.008
STOP_TOL_REL = 0.05

ENGINES = [MujocoBackend, PybulletBackend]


def loaded(cls: type[PhysicsBackend], part: ModelPart | None = None,
           timestep_s: float = 0.001) -> PhysicsBackend:
    backend = cls()
    backend.load([part if part is not None else key_scene()], timestep_s=timestep_s)
    return backend


@pytest.fixture(params=ENGINES, ids=lambda c: c.name)
def backend(request):
    b = loaded(request.param)
    yield b
    b.close()


def test_plugin_registers_both_backends_without_importing_engines():
    registry = PluginRegistry()
    info = registry.load("backends")
    assert info.status == "ok", info.reason
    assert registry.backend_class("mujoco") is MujocoBackend
    assert registry.backend_class("pybullet") is PybulletBackend
    code = ("import sys, musician_backends.plugin; "
            "print('mujoco' in sys.modules, 'pybullet' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_same_key_travel_and_timing_on_both_engines():
    results = {}
    for cls in ENGINES:
        b = loaded(cls, key_scene(drop_height_m=0.03))
        results[cls.name] = strike(b, duration_s=0.2)
        b.close()
    mj, pb = results["mujoco"], results["pybullet"]
    free_fall_s = math.sqrt(2 * 0.03 / 9.81)
    for r in (mj, pb):
        assert r.first_contact_s is not None
        assert abs(r.first_contact_s - free_fall_s) < 0.003
        assert 0.01 < r.max_angle_rad < 0.1  # a free stroke: moved, did not reach the stop
    assert abs(mj.first_contact_s - pb.first_contact_s) <= CONTACT_TOL_S
    mean_travel = 0.5 * (mj.max_angle_rad + pb.max_angle_rad)
    assert abs(mj.max_angle_rad - pb.max_angle_rad) <= TRAVEL_TOL_REL * mean_travel
    assert abs(mj.max_angle_time_s - pb.max_angle_time_s) <= PEAK_TOL_S
    # The key returns: the spring lifts it back well below its peak after the strike.
    for r in (mj, pb):
        assert r.angles_rad[-1] < 0.6 * r.max_angle_rad


def test_bottom_stop_holds_on_both_engines():
    stop = 0.1
    for cls in ENGINES:
        b = loaded(cls, key_scene(drop_height_m=0.3, stop_rad=stop))
        r = strike(b, duration_s=0.35)
        b.close()
        assert abs(r.max_angle_rad - stop) <= STOP_TOL_REL * stop, (cls.name, r.max_angle_rad)


def test_reset_is_deterministic(backend):
    first = strike(backend, duration_s=0.12, seed=3)
    backend.set_controls({"striker_slide": 0.3})
    backend.step(50)
    second = strike(backend, duration_s=0.12, seed=3)
    assert backend.time_s == pytest.approx(0.12)
    np.testing.assert_array_equal(first.angles_rad, second.angles_rad)


def test_reset_zeroes_time_and_restores_state(backend):
    start = backend.joint_state()
    backend.step(100)
    assert backend.time_s == pytest.approx(0.1)
    assert backend.joint_state().position("striker_slide") < -0.02
    backend.reset(0)
    assert backend.time_s == 0.0
    np.testing.assert_allclose(backend.joint_state().positions, start.positions, atol=1e-12)


def test_joint_names_state_and_teleport(backend):
    assert set(backend.joint_names()) == {"key_hinge", "striker_slide"}
    backend.set_joint_positions({"key_hinge": 0.05})
    state = backend.joint_state(["key_hinge", "striker_slide"])
    assert state.names == ("key_hinge", "striker_slide")
    assert state.position("key_hinge") == pytest.approx(0.05)
    assert state.velocity("key_hinge") == 0.0
    with pytest.raises(SimulationError):
        backend.joint_state(["no_such_joint"])
    with pytest.raises(SimulationError):
        backend.set_joint_positions({"no_such_joint": 0.0})


def test_body_positions(backend):
    np.testing.assert_allclose(backend.body_position("key"), [0.0, 0.0, 0.1], atol=1e-6)
    z0 = backend.body_position("striker")[2]
    assert z0 == pytest.approx(0.1 + 0.005 + 0.01 + 0.03, abs=1e-6)
    backend.step(50)
    assert backend.body_position("striker")[2] < z0 - 0.01
    with pytest.raises(SimulationError):
        backend.body_position("no_such_body")


def test_force_control_lifts_the_striker(backend):
    backend.set_controls({"striker_slide": 1.0})  # 1 N up against 0.49 N of weight
    backend.step(100)
    state = backend.joint_state(["striker_slide"])
    # a = (1.0 - 0.05 g) / 0.05 = 10.19 m/s^2 -> 0.051 m after 0.1 s
    assert state.positions[0] == pytest.approx(0.5 * (1.0 / 0.05 - 9.81) * 0.1 ** 2, rel=0.03)


@pytest.mark.parametrize("cls", ENGINES, ids=lambda c: c.name)
def test_position_control_reaches_its_target(cls):
    b = loaded(cls, key_scene(driven=True))
    b.set_controls({"striker_slide": 0.01})
    b.step(300)
    assert b.joint_state(["striker_slide"]).positions[0] == pytest.approx(0.01, abs=5e-4)
    b.close()


def test_set_controls_unknown_name_raises(backend):
    with pytest.raises(SimulationError, match="no_such_actuator"):
        backend.set_controls({"no_such_actuator": 1.0})


@pytest.mark.parametrize("cls", ENGINES, ids=lambda c: c.name)
def test_contacts_and_static_equilibrium(cls):
    """A well-damped key settles under the resting striker at the analytic angle and force."""
    b = loaded(cls, key_scene(damping_n_m_s_rad=0.2))
    assert b.contacts() == []
    assert b.max_contact_force_n() == 0.0
    b.step(400)
    contacts = b.contacts()
    assert contacts
    assert {contacts[0].body_a, contacts[0].body_b} == {"key", "striker"}
    largest = max(c.normal_force_n for c in contacts)
    assert b.max_contact_force_n() == pytest.approx(largest, rel=1e-9)
    assert b.max_contact_force_n(["key"]) == pytest.approx(largest, rel=1e-9)
    assert b.max_contact_force_n(["key_base" if cls is PybulletBackend else "world"]) == 0.0
    weight_n = STRIKER_MASS_KG * GRAVITY_M_S2
    assert sum(c.normal_force_n for c in contacts) == pytest.approx(weight_n, rel=0.03)
    static_rad = weight_n * STRIKE_X_M / 10.0  # torque / spring stiffness (the default 10 N m/rad)
    assert b.joint_state(["key_hinge"]).positions[0] == pytest.approx(static_rad, rel=0.03)
    b.close()


def test_close_twice_is_safe_and_later_use_raises():
    for cls in ENGINES:
        b = loaded(cls)
        b.close()
        b.close()
        with pytest.raises(SimulationError, match="closed"):
            b.step(1)
        cls().close()  # never loaded


def test_native_handles():
    mj = loaded(MujocoBackend)
    model, data = mj.native
    assert model.nq == 2 and data.qpos.shape == (2,)
    mj.close()
    pb = loaded(PybulletBackend)
    import pybullet

    assert pybullet.getNumBodies(physicsClientId=pb.native) == 2
    pb.close()


def test_two_pybullet_backends_are_independent():
    a, b = loaded(PybulletBackend), loaded(PybulletBackend)
    assert a.native != b.native
    a.step(100)
    assert b.joint_state().position("striker_slide") == 0.0
    a.close()
    b.step(10)  # b still works after a is closed
    b.close()


def test_broken_mjcf_raises_simulation_error():
    broken = ModelPart("broken", mjcf={"worldbody": "<body><geom type='sphere'></body>"})
    with pytest.raises(SimulationError) as info:
        MujocoBackend().load([broken])
    assert "broken" in info.value.message and "\n" not in info.value.one_line()
    unknown_joint = ModelPart("bad_actuator", mjcf={
        "worldbody": "<body><joint name='j'/><geom size='0.1'/></body>",
        "actuator": "<motor joint='missing'/>"})
    with pytest.raises(SimulationError):
        MujocoBackend().load([unknown_joint])
    with pytest.raises(SimulationError, match="unknown MJCF section"):
        MujocoBackend().load([ModelPart("odd", mjcf={"keyframe": "<key/>"})])
    with pytest.raises(SimulationError):
        MujocoBackend().load([ModelPart("odd", mjcf={"option": 'timestep="0.01"'})])


def test_pybullet_builder_failure_raises_simulation_error():
    def build(client_id: int) -> None:
        raise RuntimeError("boom")

    with pytest.raises(SimulationError, match="boom"):
        PybulletBackend().load([ModelPart("failing", pybullet=build)])
    with pytest.raises(SimulationError, match="no PyBullet model"):
        PybulletBackend().load([ModelPart("mjcf_only", mjcf={"worldbody": "<body/>"})])


def test_mujoco_merges_parts_and_options():
    part = key_scene()
    box = "<body name='box' pos='1 0 0'><geom size='0.1'/></body>"
    extra = ModelPart("extra", mjcf={"worldbody": box,
                                     "option": 'cone="elliptic"'})
    b = MujocoBackend()
    b.load([part, extra], timestep_s=0.002, gravity_m_s2=(0.0, 0.0, -1.0))
    model, _ = b.native
    assert b.timestep_s == 0.002 and model.opt.gravity[2] == -1.0
    assert "box" in b.body_names() and 'cone="elliptic"' in b.xml
    for _ in range(400):  # until the striker touches the key (elliptic cones)
        b.step(1)
        if b.contacts():
            break
    assert b.contacts() and b.time_s == pytest.approx(math.sqrt(2 * 0.03 / 1.0), abs=0.005)
    b.step(2)  # the vectorised forces still match mj_contactForce
    assert b.max_contact_force_n() == pytest.approx(max(c.normal_force_n for c in b.contacts()))
    b.close()


def test_world_runs_on_both_backends():
    """The core World loop drives each backend through an instrument and an actuator."""
    from musician_backends.test_scene import key_scene as scene
    from musician.truth import TruthLog
    from musician.world import World

    class Key:  # minimal duck-typed instrument/actuator pair for World
        sample_rate = 8000
        control_period_s = 0.01
        safety_bodies = None

        def __init__(self):
            self.pressed = False

        def model(self):
            return scene()

        def reset(self, backend, rng):
            self.pressed = False

        def listen(self, backend):
            from musician.types import Excitation

            angle = backend.joint_state(("key_hinge",)).positions[0]
            if angle > 0.02 and not self.pressed:
                self.pressed = True
                return [Excitation(backend.time_s, "key", float(angle))]
            return []

        def sound(self, excitations, duration_s, rng):
            from musician.types import Audio

            return Audio(np.zeros(int(duration_s * self.sample_rate), np.float32), self.sample_rate)

        def truth(self):
            return {}

        def finish(self, backend):
            return []

        def command_duration_s(self, command):
            return 0.1

        def controls(self, command, elapsed_s, backend):
            return {}

        def idle_controls(self, backend):
            return {}

        def sense(self, backend):
            return {}

        def close(self):
            pass

    class Nothing(Key):
        def model(self):
            return ModelPart("nothing")

    times = []
    for cls in ENGINES:
        log = TruthLog()
        world = World(cls(), Key(), Nothing(), seed=1, truth=log)
        world.perform([(0.0, None)], duration_s=0.2)
        truth = log.last
        assert len(truth.excitations) == 1 and truth.max_contact_force_n > 0.4
        times.append(truth.excitations[0].time_s)
        world.close()
        world.close()
    assert abs(times[0] - times[1]) <= PEAK_TOL_S


@pytest.mark.parametrize("cone,condim", [("pyramidal", 3), ("pyramidal", 1), ("pyramidal", 4),
                                         ("elliptic", 3), ("elliptic", 6)])
def test_mujoco_fast_contact_force_matches_mj_contact_force(cone, condim):
    """Both paths of max_contact_force_n (scalar for few contacts, vectorised for many) equal
    the largest mj_contactForce normal."""
    boxes = "".join(f"<body name='box{i}' pos='{0.3 * i} 0 0.049'><freejoint/>"
                    f"<geom type='box' size='0.05 0.05 0.05' mass='{1 + i}' condim='{condim}'/>"
                    "</body>"
                    for i in range(4))
    floor = f"<geom name='floor' type='plane' size='2 2 0.1' condim='{condim}'/>"
    part = ModelPart("boxes", mjcf={"worldbody": floor + boxes, "option": f'cone="{cone}"'})
    b = MujocoBackend()
    b.load([part])
    b.step(200)
    contacts = b.contacts()
    assert len(contacts) >= 16 and b.native[1].contact.dim[0] == condim
    assert {c.body_a for c in contacts} == {"world"}
    expected = max(c.normal_force_n for c in contacts)
    assert expected == pytest.approx(4 * 9.81 / 4, rel=0.3)  # heaviest box on its 4 corners
    assert b.max_contact_force_n() == pytest.approx(expected, rel=1e-9)
    light = max(c.normal_force_n for c in contacts if c.body_b == "box0")
    assert b.max_contact_force_n(["box0"]) == pytest.approx(light, rel=1e-9)
    assert b.max_contact_force_n(["box0", "box3"]) == pytest.approx(expected, rel=1e-9)
    with pytest.raises(SimulationError):
        b.max_contact_force_n(["no_such_body"])
    b.close()
