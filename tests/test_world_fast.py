"""The World loop's fast paths against the plain computations they replace (issue 14 item 5: the
World loop's speed with identical results)."""

from __future__ import annotations

import numpy as np

from musician.world import SensorRecorder


def plain_sensors(readings: list[dict]) -> dict[str, np.ndarray]:
    """What the World recorded before: ``float(value)`` appended to a list per name."""
    lists: dict[str, list[float]] = {}
    for reading in readings:
        for name, value in reading.items():
            lists.setdefault(name, []).append(float(value))
    return {name: np.asarray(values) for name, values in lists.items()}


def test_sensor_recorder_equals_one_list_per_name_even_when_the_names_change():
    rng = np.random.default_rng(0)
    readings = []
    for step in range(40):
        reading = {"a": rng.normal(), "b": np.float32(rng.normal()), "c": int(step)}
        if 10 <= step < 20:  # a sensor that appears late and goes away, names in another order
            reading = {"d": bool(step % 2), **reading}
        if step >= 30:
            del reading["a"]
        readings.append(reading)
    recorder = SensorRecorder()
    for reading in readings:
        recorder.add(reading)
    fast, plain = recorder.arrays(), plain_sensors(readings)
    assert list(fast) == list(plain) == ["a", "b", "c", "d"]
    for name in plain:
        assert fast[name].dtype == plain[name].dtype == np.float64
        assert fast[name].tobytes() == plain[name].tobytes()
    assert SensorRecorder().arrays() == {}


def test_sensor_recorder_keeps_a_reading_the_actuator_later_changes():
    reading = {"x": 1.0}
    recorder = SensorRecorder()
    recorder.add(reading)
    reading["x"] = 2.0  # an actuator that reuses its dict
    recorder.add(reading)
    assert recorder.arrays()["x"].tolist() == [1.0, 2.0]


def test_fixed_sensor_names_record_what_the_readings_would():
    """An actuator's sense_values under its sensor_names (the World's path without a dict per
    control period) against the same readings as dicts."""
    import pytest

    from musician.errors import PluginError

    rng = np.random.default_rng(1)
    names = ("a", "b", "c")
    values = [tuple(rng.normal(size=3)) for _ in range(25)]
    fast = SensorRecorder()
    record = fast.values_recorder(names)
    for row in values:
        record(row)
    plain = plain_sensors([dict(zip(names, row)) for row in values])
    arrays = fast.arrays()
    assert list(arrays) == list(plain)
    assert all(arrays[n].tobytes() == plain[n].tobytes() for n in names)
    record((1.0, 2.0))  # one value short
    with pytest.raises(PluginError, match="sensor names"):
        fast.arrays()


def test_a_duck_typed_actuator_without_sensor_names_still_records_its_sense():
    """Actuators that do not subclass musician.Actuator (no sensor_names) keep the dict path."""
    from musician.world import World
    from musician_backends import MujocoBackend
    from musician_backends.test_scene import key_scene
    from musician.types import Audio

    class Part:
        sample_rate, control_period_s, safety_bodies = 8000, 0.01, None

        def __init__(self, scene):
            self.scene = scene

        def model(self):
            from musician.interfaces import ModelPart

            return key_scene() if self.scene else ModelPart("nothing", mjcf={})

        def reset(self, backend, rng):
            pass

        def listen(self, backend):
            return []

        def sound(self, excitations, duration_s, rng):
            return Audio(np.zeros(int(duration_s * 8000), np.float32), 8000)

        def truth(self):
            return {}

        def finish(self, backend):
            return []

        def command_duration_s(self, command):
            return 0.05

        def controls(self, command, elapsed_s, backend):
            return {}

        def idle_controls(self, backend):
            return {}

        def sense(self, backend):
            return {"t": backend.time_s}

        def close(self):
            pass

    world = World(MujocoBackend(), Part(True), Part(False), seed=0, timestep_s=0.002)
    take = world.perform([(0.0, None)], duration_s=0.1)
    assert np.allclose(take.sensors["t"], 0.01 * np.arange(10), atol=1e-12)  # every 10 ms
    world.close()
