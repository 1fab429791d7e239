"""guzheng_pr2's arm under the pluck's load: its links yield behind the encoders (an unsensed error
that grows with the load), and a guarded transit that meets a string before the start pose stops
there instead of pressing the plectrum into it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import one_string_guzheng_world

STRING = 12
"""F#4, the one explored string of the small world."""


@pytest.fixture(scope="module")
def plucking_world():
    config, world, truth = one_string_guzheng_world()
    yield config, world, truth
    world.close()


def _unsensed_error_mm(world, cmd, at_s: float) -> tuple[float, np.ndarray]:
    """``(sensed force N, true minus sensed plectrum position mm)`` at ``at_s`` into the pluck:
    the true tip less the finger springs' deflection, against the robot's own kinematics of its
    sensed joint angles."""
    from musician_guzheng_pr2.robot import FLEX_JOINTS, Kinematics, tool_orientation

    actuator = world.actuator
    world.reset(seed=7)
    take = world.perform([(0.0, cmd)], duration_s=at_s)
    q = np.array([take.sensors[f"q{i}"][-1] for i in range(7)])
    rot = tool_orientation(actuator.string_frame(STRING)[2])
    fy, fz, fx = np.asarray(world.backend.joint_state(FLEX_JOINTS).positions, float)
    kin = Kinematics(actuator)
    try:
        error = world.backend.body_position("plectrum") - rot @ np.array([fx, fy, fz]) - kin.tip_m(q)
    finally:
        kin.close()
    return float(take.sensors["pressure"][-1] - 1.0), 1000.0 * error


def test_the_arm_yields_under_the_pluck_load_and_its_sensors_do_not_see_it(plucking_world):
    """Pressing the string at about 7 N moves the plectrum over 1 mm away from where a rigid arm
    would hold it for the same sensed joint angles (measured 1.26 mm; 2.4 mm before the blade's
    sprung mount, which now takes the friction along the string); before the plectrum touches
    the string the two arms agree within 0.1 mm (the rest of the unsensed error, backlash, sag
    and encoder offsets, is the same for both)."""
    from musician_guzheng_pr2.robot import PluckCommand

    config, world, _ = plucking_world
    cmd = PluckCommand(STRING, 1, 0.5, 0.02, -0.002, 0.3, 0.0).array()
    errors = {}
    try:
        for compliance in (0.0, config.link_compliance_rad_per_nm):
            world.actuator.config = dataclasses.replace(config, link_compliance_rad_per_nm=compliance)
            _, unloaded = _unsensed_error_mm(world, cmd, 0.15)
            force, loaded = _unsensed_error_mm(world, cmd, 0.4)
            assert force > 5.0, force
            errors[compliance] = (unloaded, loaded)
    finally:
        world.actuator.config = config
    rigid, compliant = errors[0.0], errors[config.link_compliance_rad_per_nm]
    assert np.linalg.norm(compliant[0] - rigid[0]) < 0.1, errors
    assert np.linalg.norm(compliant[1] - rigid[1]) > 1.0, errors


def test_a_start_pose_inside_a_string_is_felt_on_arrival_and_not_plucked(plucking_world):
    """A belief of the string so wrong that the start pose lies in the string (dev seed 10's F#5
    pressed 16 N that way while the finger sensed 3 N): the guarded transit stops above, nothing
    is touched or sounded; unguarded, the same pluck presses the string beyond the guard."""
    from musician_guzheng_pr2.robot import PluckCommand

    config, world, truth = plucking_world
    actuator = world.actuator
    head, u, n, w, length = actuator.string_frame(STRING)
    guard = config.force_guard_share * config.max_string_force_n
    shift = 0.006 * n - 0.007 * w  # the path's start pose, 6 mm beside and 7 mm above, on the string
    actuator.set_string(STRING, head + shift, head + length * u + shift)
    peaks = {}
    try:
        for guard_n in (0.0, guard):
            cmd = PluckCommand(STRING, 1, 0.5, 0.01, 0.0, 0.3, guard_n).array()
            world.reset(seed=7)
            world.perform([(0.0, cmd)], duration_s=actuator.command_duration_s(cmd) + 0.2)
            peaks[guard_n] = (truth.last.max_contact_force_n, len(truth.last.excitations))
    finally:
        actuator.set_string(STRING, head, head + length * u)
    assert peaks[0.0][0] > guard, peaks
    assert peaks[guard] == (0.0, 0), peaks


def test_a_blocked_arrival_is_its_own_outcome_and_its_retry_goes_shallower(plucking_world):
    """The robot knows its guarded transit stopped: the take says so, the pluck is invalid as a
    blocked arrival (not as a pluck that missed the string), and IV-G's retry then moves the
    waypoint back and up, away from the string that is nearer than the model, where a missed
    pluck's retry goes deeper (verify s7 retried blocked arrivals 1 mm deeper)."""
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.percepts import GuzhengPercepts
    from musician_guzheng_pr2.robot import PluckCommand
    from musician_guzheng_pr2.validation import BLOCKED, validate

    config, world, _ = plucking_world
    actuator = world.actuator
    head, u, n, w, length = actuator.string_frame(STRING)
    guard = config.force_guard_share * config.max_string_force_n
    shift = 0.006 * n - 0.007 * w
    outcomes = {}
    try:
        for name, offset in (("blocked", shift), ("clear", 0.0 * shift)):
            actuator.set_string(STRING, head + offset, head + length * u + offset)
            cmd = PluckCommand(STRING, 1, 0.5, 0.01, 0.0, 0.3, guard).array()
            world.reset(seed=7)
            take = world.perform([(0.0, cmd)], duration_s=actuator.command_duration_s(cmd) + 0.2)
            outcomes[name] = validate(take, [], 66, config.tactile_threshold, config.onset_window_s)
    finally:
        actuator.set_string(STRING, head, head + length * u)
    assert outcomes["blocked"].reason == BLOCKED and outcomes["blocked"].valid < 0, outcomes
    assert outcomes["clear"].reason != BLOCKED, outcomes  # a played pluck (no onset given here)
    learner = GuzhengLearner(config, world.instrument, actuator, GuzhengPercepts(config))
    rec = {"string": STRING, "direction": 1, "eta": 0.5, "delta_y": 0.01, "delta_z": 0.0, "rho": 0.3}
    blocked = learner.retry({**rec, "reason": BLOCKED})
    missed = learner.retry({**rec, "reason": "no tactile pluck"})
    assert blocked.delta_y_m < 0.01 and blocked.delta_z_m > 0.0, blocked
    assert missed.delta_y_m > 0.01 and missed.delta_z_m < 0.0, missed


def test_a_blocked_arrivals_retry_moves_the_start_pose_and_escapes(plucking_world):
    """A retry that keeps the start pose is blocked again (verify s8 seed 3: 9 of 23 retries); the
    retry of a blocked arrival puts the start pose further beside and above the string, and
    within the configured retries the guarded transit clears the string and the pluck is
    played."""
    from musician_guzheng_pr2.learner import GuzhengLearner
    from musician_guzheng_pr2.percepts import GuzhengPercepts
    from musician_guzheng_pr2.robot import PluckCommand
    from musician_guzheng_pr2.validation import BLOCKED, validate

    config, world, _ = plucking_world
    actuator = world.actuator
    head, u, n, w, length = actuator.string_frame(STRING)
    guard = config.force_guard_share * config.max_string_force_n
    shift = 0.006 * n - 0.007 * w  # the model puts the start pose on the string
    learner = GuzhengLearner(config, world.instrument, actuator, GuzhengPercepts(config))

    def play(cmd: PluckCommand) -> str:
        a = cmd.array()
        world.reset(seed=7)
        take = world.perform([(0.0, a)], duration_s=actuator.command_duration_s(a) + 0.2)
        return validate(take, [], 66, config.tactile_threshold, config.onset_window_s).reason

    rec = {"string": STRING, "direction": 1, "eta": 0.5, "delta_y": 0.01, "delta_z": 0.0,
           "rho": 0.3, "reason": BLOCKED}
    reasons = []
    try:
        actuator.set_string(STRING, head + shift, head + length * u + shift)
        same_start = learner.retry(rec)
        assert play(dataclasses.replace(same_start, start_clearance_m=0.0, guard_n=guard)) == BLOCKED
        for _ in range(config.retries):
            cmd = dataclasses.replace(learner.retry(rec), guard_n=guard)
            reasons.append(play(cmd))
            rec = {**rec, "delta_y": cmd.delta_y_m, "delta_z": cmd.delta_z_m,
                   "start_clearance": cmd.start_clearance_m, "reason": reasons[-1]}
            if reasons[-1] != BLOCKED:
                break
    finally:
        actuator.set_string(STRING, head, head + length * u)
    assert reasons and reasons[-1] != BLOCKED, reasons
    assert rec["start_clearance"] > 0.0


def test_blocked_arrivals_inform_neither_validity_loudness_nor_force():
    """A blocked arrival was not played (no sound, the arm at rest above the string): it enters
    none of V, D and the force model; a played invalid pluck does enter V and the force model."""
    from musician_guzheng_pr2.config import GuzhengConfig
    from musician_guzheng_pr2.learner import force_model_from_records, new_gps, observe_pluck
    from musician_guzheng_pr2.validation import BLOCKED

    config = GuzhengConfig()
    base = {"phase": "geometry", "string": STRING, "direction": 1, "eta": 0.5, "delta_y": 0.006,
            "delta_z": -0.002, "rho": 0.3, "valid": -1.0, "loudness": None, "peak_force_n": 0.03}
    blocked = {**base, "reason": BLOCKED}
    missed = {**base, "reason": "no tactile pluck", "peak_force_n": 1.2}
    v, d = new_gps(config)
    observe_pluck(config, v, d, blocked)
    assert (v.n, d.n) == (0, 0)
    observe_pluck(config, v, d, missed)
    assert v.n == 1
    assert force_model_from_records(config, [blocked], (STRING, 1)).gp.n == 0
    assert force_model_from_records(config, [blocked, missed], (STRING, 1)).gp.n == 1
