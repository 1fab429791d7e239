"""The MuJoCo backend's fast paths against the plain computations they replace (issue 14 item 5:
the World loop's speed with identical results)."""

from __future__ import annotations

import numpy as np
import pytest

from musician.interfaces import ModelPart
from musician_backends import MujocoBackend


def _plain_max_force(backend: MujocoBackend) -> float:
    """The scalar path as it was: each contact's rows of efc_force summed in Python."""
    model, data = backend.native
    pyramidal = int(model.opt.cone) == 0
    force = data.efc_force.tolist()
    best = 0.0
    for i in range(int(data.ncon)):
        a, dim = int(data.contact.efc_address[i]), int(data.contact.dim[i])
        if a < 0:
            continue
        value = force[a] if (dim == 1 or not pyramidal) else sum(force[a:a + 2 * (dim - 1)])
        best = max(best, value)
    return float(best)


@pytest.mark.parametrize("cone,condim", [("pyramidal", 1), ("pyramidal", 3), ("pyramidal", 4),
                                         ("elliptic", 3)])
def test_few_contacts_force_is_bit_for_bit_the_sum_of_their_rows(cone, condim):
    """Up to 8 contacts (mj_contactForce per contact) while two boxes settle and bounce."""
    boxes = "".join(f"<body name='box{i}' pos='{0.3 * i} 0 0.08' euler='0.1 0.2 0'><freejoint/>"
                    f"<geom type='box' size='0.05 0.05 0.05' mass='{1 + i}' condim='{condim}'/>"
                    "</body>" for i in range(2))
    floor = f"<geom name='floor' type='plane' size='2 2 0.1' condim='{condim}'/>"
    backend = MujocoBackend()
    backend.load([ModelPart("boxes", mjcf={"worldbody": floor + boxes,
                                           "option": f'cone="{cone}"'})])
    seen = set()
    for _ in range(300):
        backend.step(1)
        ncon = int(backend.native[1].ncon)
        assert ncon <= 8
        seen.add(ncon)
        assert backend.max_contact_force_n() == _plain_max_force(backend)
    assert len(seen - {0}) >= 3  # several contact counts were checked, not only an empty scene
    backend.close()


def test_step_still_raises_at_the_first_unstable_step_and_not_after_a_reset():
    from musician.errors import SimulationError

    part = ModelPart("ball", mjcf={"worldbody": "<body name='ball'><joint name='j' type='slide'/>"
                                                "<geom size='0.1' mass='1'/></body>"})
    backend = MujocoBackend()
    backend.load([part])
    backend.step(10)
    backend.native[1].qvel[0] = np.inf
    with pytest.raises(SimulationError, match="(?i)unstable|BADQ|mujoco"):
        backend.step(1)
    backend.reset(0)
    backend.step(10)  # the counters were reset with the state: no false alarm
    backend.close()
    with pytest.raises(SimulationError, match="closed"):
        backend.step(1)
    with pytest.raises(SimulationError, match="no model"):
        MujocoBackend().step(1)


def test_blow_up_names_the_time_the_unstable_step_started():
    """The time of a one-step blow-up comes from MuJoCo's text: the same 4 decimals as the
    simulated time before the step (which the step no longer reads)."""
    from musician.errors import SimulationError

    part = ModelPart("ball", mjcf={"worldbody": "<body name='ball'><joint name='j' type='slide'/>"
                                                "<geom size='0.1' mass='1'/></body>"})
    backend = MujocoBackend()
    backend.load([part], timestep_s=0.0013)
    backend.step(7)
    before = backend.time_s
    backend.native[1].qvel[0] = np.inf
    with pytest.raises(SimulationError, match=f"unstable at t = {before:.4f} s"):
        backend.step(1)
    backend.close()


def test_controls_are_stored_as_numpy_would_store_them():
    """set_controls writes through a memoryview of data.ctrl: the same doubles as numpy's item
    assignment for floats, ints, numpy scalars and numeric strings; numpy's error otherwise."""
    from musician.errors import SimulationError

    motors = "".join(f"<motor name='m{i}' joint='j'/>" for i in range(5))
    part = ModelPart("ball", mjcf={"worldbody": "<body name='ball'><joint name='j' type='slide'/>"
                                                "<geom size='0.1' mass='1'/></body>",
                                   "actuator": motors})
    backend = MujocoBackend()
    backend.load([part])
    values = [0.1 + 1e-17, 3, np.float32(0.3), np.float64(-2.5e-300), "0.25"]
    backend.set_controls({f"m{i}": v for i, v in enumerate(values)})
    expected = np.zeros(5)
    for i, v in enumerate(values):
        expected[i] = v
    assert backend.native[1].ctrl.tobytes() == expected.tobytes()
    with pytest.raises(ValueError):
        backend.set_controls({"m0": "loud"})
    with pytest.raises(SimulationError, match="unknown actuator"):
        backend.set_controls({"m9": 1.0})
    backend.close()
