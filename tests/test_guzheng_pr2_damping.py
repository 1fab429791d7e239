"""guzheng_pr2's damping touch (robot.py): the plectrum comes down on a ringing string and stops
it, without plucking it or its neighbours, as a player stops the last note before the next."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")


def test_a_damping_touch_stops_a_ringing_string_without_plucking():
    from musician import runner
    from musician.registry import PluginRegistry
    from musician.truth import TruthLog
    from musician.world import World
    from musician_guzheng_pr2.robot import PluckCommand

    registry = PluginRegistry()
    info = registry.get("guzheng_pr2")
    config = runner.resolve_config(info, {"bridge_displacement_m": 0.0})  # belief = strings
    parts = runner.build_components(registry, info, config, None)
    try:
        truth = TruthLog()
        world = World(parts.backend, parts.instrument, parts.actuator, seed=0,
                      timestep_s=config.timestep_s, truth=truth)
        actuator, sr = parts.actuator, parts.instrument.sample_rate
        pluck = PluckCommand(12, 1, 0.5, 0.006, -0.002, 0.9, 7.0)  # F#4
        touch = PluckCommand(12, 1, 0.5, 0.0, 0.0, 0.0, 1.0, touch=True)
        pluck_s, touch_s = actuator.command_duration_s(pluck.array()), actuator.command_duration_s(touch.array())
        at = pluck_s + 0.3
        end = at + touch_s + 0.6

        def level_db(take, t0, t1):
            y = np.asarray(take.audio.samples, float)[int(t0 * sr):int(t1 * sr)]
            return 20.0 * np.log10(np.sqrt(np.mean(y ** 2)))

        rings = world.perform([(0.0, pluck.array())], duration_s=end, reset=True)
        stopped = world.perform([(0.0, pluck.array()), (at, touch.array())], duration_s=end, reset=True)
        excitations = truth.last.excitations
        assert [e.element for e in excitations] == [66]  # the pluck only: the touch plucked nothing
        assert truth.last.max_contact_force_n < config.max_string_force_n
        later = (at + touch_s + 0.2, end - 0.05)
        assert level_db(rings, *later) > level_db(stopped, *later) + 15.0  # stopped, not ringing
        assert level_db(stopped, 0.35, at) > level_db(stopped, *later) + 15.0  # it rang before
    finally:
        parts.close()
