"""Steps per second of the two backends on the shared key scene, against the raw engines.

Run: ``.venv/bin/python benchmarks/bench_backends.py [--steps N]``

For each engine, in the same run and on the same loaded model:

- ``raw``: the engine's own step in a Python loop (``mujoco.mj_step(model, data)``;
  ``pybullet.stepSimulation``; for PyBullet also ``raw+spring``: the key's spring applied by hand
  with ``getJointState``/``setJointMotorControl2``, which the backend does for you);
- ``backend.step(1)``: one backend call per step (how :class:`musician.world.World` steps);
- ``backend.step(N)``: one call for all steps;
- ``world-like``: ``step(1)`` + ``max_contact_force_n()`` + ``joint_state(["key_hinge"])`` per step,
  the per-step work of the World loop and a key instrument's ``listen``.

Ratios are backend steps/s over the raw baseline (1.0 = no overhead).
"""

from __future__ import annotations

import argparse
import time
from typing import Callable

from musician_backends import MujocoBackend, PybulletBackend
from musician_backends.test_scene import key_scene


REPEATS = 9
"""Rounds per measurement; the best round counts."""


def rates(runs: list[tuple[str, Callable[[int], None]]], steps: int) -> list[tuple[str, float]]:
    """Best steps/s of each ``run(steps)`` over :data:`REPEATS` rounds, the runs interleaved
    within each round so that a busy machine slows baseline and backend alike."""
    best = {label: 0.0 for label, _ in runs}
    for _ in range(REPEATS):
        for label, run in runs:
            start = time.perf_counter()
            run(steps)
            best[label] = max(best[label], steps / (time.perf_counter() - start))
    return [(label, best[label]) for label, _ in runs]


def backend_workloads(backend) -> tuple:
    """The three backend workloads timed on both engines: ``step(1)`` n times, one ``step(n)``,
    and the per-step work of World (step, largest contact force, one joint state)."""

    def one_by_one(n: int) -> None:
        backend.reset(0)
        for _ in range(n):
            backend.step(1)

    def batched(n: int) -> None:
        backend.reset(0)
        backend.step(n)

    def world_like(n: int) -> None:
        backend.reset(0)
        names = ["key_hinge"]
        for _ in range(n):
            backend.step(1)
            backend.max_contact_force_n()
            backend.joint_state(names)

    return one_by_one, batched, world_like


def bench_mujoco(steps: int) -> list[tuple[str, float]]:
    import mujoco

    backend = MujocoBackend()
    backend.load([key_scene()])
    model, data = backend.native

    def raw(n: int) -> None:
        mujoco.mj_resetData(model, data)
        step = mujoco.mj_step
        for _ in range(n):
            step(model, data)

    one_by_one, batched, world_like = backend_workloads(backend)

    rows = rates([("raw mj_step", raw), ("backend.step(1)", one_by_one),
                  ("backend.step(N)", batched), ("world-like", world_like)], steps)
    backend.close()
    return rows


def bench_pybullet(steps: int) -> list[tuple[str, float]]:
    from musician_backends.pybullet_backend import import_pybullet
    from musician_backends.test_scene import spring_rest_rad

    p = import_pybullet()

    backend = PybulletBackend()
    backend.load([key_scene()])
    client = backend.native
    key_uid = [i for i in range(p.getNumBodies(physicsClientId=client))
               if p.getNumJoints(i, physicsClientId=client) and
               p.getJointInfo(i, 0, physicsClientId=client)[1] == b"key_hinge"][0]
    rest = spring_rest_rad(10.0)

    def raw(n: int) -> None:
        backend.reset(0)
        for _ in range(n):
            p.stepSimulation(physicsClientId=client)

    def raw_spring(n: int) -> None:
        backend.reset(0)
        for _ in range(n):
            q, qd = p.getJointState(key_uid, 0, physicsClientId=client)[:2]
            torque = -10.0 * (q - rest) - 0.01 * qd
            p.setJointMotorControl2(key_uid, 0, p.TORQUE_CONTROL, force=torque,
                                    physicsClientId=client)
            p.stepSimulation(physicsClientId=client)

    one_by_one, batched, world_like = backend_workloads(backend)

    rows = rates([("raw stepSimulation", raw), ("raw+spring", raw_spring),
                  ("backend.step(1)", one_by_one), ("backend.step(N)", batched),
                  ("world-like", world_like)], steps)
    backend.close()
    return rows


def agreement() -> None:
    """Key travel and timing of the shared scene on both engines (the figures the tests bound)."""
    from musician_backends.test_scene import strike

    print("agreement on the key scene (mujoco vs pybullet)")
    for drop_m, duration_s in ((0.01, 0.15), (0.03, 0.2), (0.1, 0.3), (0.3, 0.35)):
        results = []
        for cls in (MujocoBackend, PybulletBackend):
            backend = cls()
            backend.load([key_scene(drop_height_m=drop_m)])
            results.append(strike(backend, duration_s))
            backend.close()
        mj, pb = results
        mean_rad = 0.5 * (mj.max_angle_rad + pb.max_angle_rad)
        travel = abs(mj.max_angle_rad - pb.max_angle_rad) / mean_rad
        print(f"  drop {drop_m:4.2f} m: contact {mj.first_contact_s * 1e3:6.1f} / "
              f"{pb.first_contact_s * 1e3:6.1f} ms, travel {mj.max_angle_rad:.4f} / "
              f"{pb.max_angle_rad:.4f} rad ({travel * 100:4.1f} %), peak at "
              f"{mj.max_angle_time_s * 1e3:6.1f} / {pb.max_angle_time_s * 1e3:6.1f} ms, "
              f"peak contact force {mj.max_force_n:6.2f} / {pb.max_force_n:6.2f} N")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="steps per measurement")
    args = parser.parse_args()
    for engine, bench in (("mujoco", bench_mujoco), ("pybullet", bench_pybullet)):
        rows = bench(args.steps)
        baseline = rows[0][1]
        print(f"{engine} (key scene, timestep 1 ms, {args.steps} steps, best of {REPEATS})")
        for label, value in rows:
            print(f"  {label:20s} {value:12,.0f} steps/s   "
                  f"ratio to {rows[0][0]}: {value / baseline:5.2f}")
        if engine == "pybullet":
            spring = rows[1][1]
            print(f"  backend.step(1) / raw+spring: {rows[2][1] / spring:5.2f}")
    agreement()


if __name__ == "__main__":
    main()
