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
