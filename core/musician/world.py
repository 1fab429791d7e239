"""The world: one instrument played by one actuator inside one physics backend, seeded.

:meth:`World.perform` plays a plan (``(start_s, command)`` pairs) in the simulation. Every physics
step the instrument listens for excitations; every control period the actuator turns the running
command into controls and its sensors are read; the largest contact force is tracked against the
instrument's safety limit. Afterwards the instrument's audio model turns the excitations into
audio. The robot gets a :class:`~musician.types.Take`; the simulation's
:class:`~musician.types.GroundTruth` goes to the :class:`~musician.truth.TruthLog` handed to the
world by whoever built it (the runner), never to the world's users: reading ``world.truth_log`` or
``world.last_truth`` raises :class:`~musician.errors.TruthAccessError`.
"""

from __future__ import annotations

import logging
from typing import Any, Mapping, Sequence

import numpy as np

from musician.contracts import checked_audio
from musician.errors import PluginError, SimulationError
from musician.interfaces import Actuator, Instrument, PhysicsBackend
from musician.truth import TruthLog, truth_access_error
from musician.types import Excitation, GroundTruth, Take

log = logging.getLogger(__name__)


class World:
    """A seeded scene of ``instrument`` and ``actuator`` in ``backend``.

    Parameters
    ----------
    backend, instrument, actuator:
        The components; the backend is loaded here with both models.
    seed:
        Seeds the world's random generator (audio noise, engine randomness).
    timestep_s:
        Physics step in seconds.
    truth:
        Where the ground truth of each take is recorded; the caller keeps it (the world exposes
        none). ``None``: a log nobody reads.
    """

    def __init__(self, backend: PhysicsBackend, instrument: Instrument, actuator: Actuator,
                 seed: int = 0, timestep_s: float = 0.001, truth: TruthLog | None = None) -> None:
        self.backend = backend
        self.instrument = instrument
        self.actuator = actuator
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self._truth = truth if truth is not None else TruthLog()
        backend.load([instrument.model(), actuator.model()], timestep_s=timestep_s)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Reset the backend, instrument and actuator. ``seed`` reseeds the world's generator."""
        if seed is not None:
            self.seed = int(seed)
            self.rng = np.random.default_rng(self.seed)
        self.backend.reset(int(self.rng.integers(2**31 - 1)))
        self.instrument.reset(self.backend, self.rng)
        self.actuator.reset(self.backend, self.rng)

    def perform(self, plan: Sequence[tuple[float, Any]], duration_s: float | None = None,
                reset: bool = False) -> Take:
        """Play ``plan`` from the current state and return what the robot perceived.

        ``duration_s`` defaults to the end of the last command plus one second. Commands run one
        at a time; a command that starts while another runs replaces it. The ground truth is
        recorded in the world's :class:`~musician.truth.TruthLog`.
        """
        if reset:
            self.reset()
        plan = sorted(((float(t), c) for t, c in plan), key=lambda tc: tc[0])
        if duration_s is None:
            end = max((t + self.actuator.command_duration_s(c) for t, c in plan), default=0.0)
            duration_s = end + 1.0
        backend, instrument, actuator = self.backend, self.instrument, self.actuator
        dt = backend.timestep_s
        steps_per_control = max(1, int(round(actuator.control_period_s / dt)))
        n_steps = int(round(duration_s / dt))
        t0 = backend.time_s
        excitations: list[Excitation] = []
        sensors = SensorRecorder()
        max_force = 0.0
        safety_bodies = instrument.safety_bodies
        next_index = 0
        current: tuple[float, Any] | None = None
        current_duration_s = 0.0  # of the running command, asked once when it starts
        # bound once: the loop runs every physics step
        step_physics, listen, contact_force = backend.step, instrument.listen, backend.max_contact_force_n
        set_controls, sense, record = backend.set_controls, actuator.sense, sensors.add
        fixed_names = getattr(actuator, "sensor_names", None)  # duck-typed actuators lack it
        if fixed_names is not None:  # fixed names: their values only
            sense, record = actuator.sense_values, sensors.values_recorder(fixed_names)
        n_plan = len(plan)
        for step in range(n_steps):
            if step % steps_per_control == 0:
                now = step * dt
                while next_index < n_plan and plan[next_index][0] <= now + 1e-12:
                    current = plan[next_index]
                    current_duration_s = actuator.command_duration_s(current[1])
                    next_index += 1
                if current is not None and now - current[0] > current_duration_s:
                    current = None
                if current is None:
                    controls = actuator.idle_controls(backend)
                else:
                    controls = actuator.controls(current[1], now - current[0], backend)
                if controls:
                    set_controls(controls)
                record(sense(backend))
            step_physics(1)
            for excitation in listen(backend):
                excitations.append(_shift(excitation, -t0))
            force = contact_force(safety_bodies)
            if force > max_force:
                max_force = force
        sensor_arrays = sensors.arrays()
        for excitation in instrument.finish(backend):
            excitations.append(_shift(excitation, -t0))
        state = backend.joint_state()
        if not (np.all(np.isfinite(state.positions)) and np.all(np.isfinite(state.velocities))):
            raise SimulationError("the simulation produced NaN joint states",
                                  hint="reduce the timestep or the command strength")
        audio = checked_audio(instrument.sound(excitations, duration_s, self.rng), instrument)
        self._truth.record(GroundTruth(tuple(excitations), max_force, duration_s,
                                       dict(instrument.truth())), world_seed=self.seed)
        sensor_rate = 1.0 / (steps_per_control * dt)
        return Take(audio, sensor_arrays, sensor_rate, plan)

    @property
    def takes_in_run(self) -> int:
        """How many takes the run directory has seen so far, earlier sessions' included (those
        its truth log was loaded with): a count, no truth. The next take's index in the run."""
        return self._truth.takes_in_run

    @property
    def truth_log(self) -> list[GroundTruth]:
        """Not available: raises TruthAccessError (the truth is the world builder's TruthLog)."""
        raise truth_access_error("truth_log")

    @property
    def last_truth(self) -> GroundTruth:
        """Not available: raises TruthAccessError (the truth is the world builder's TruthLog)."""
        raise truth_access_error("last_truth")

    def close(self) -> None:
        """Close backend, instrument and actuator. Safe to call more than once."""
        self.backend.close()
        self.instrument.close()
        self.actuator.close()


class SensorRecorder:
    """The actuator's sensor readings of one take, one :meth:`add` per control period.

    :meth:`arrays` gives each name's readings as a float64 array in the order they came, a name
    that appears only in some readings getting only those (as appending ``float(value)`` to a list
    per name would). Readings with the same names in the same order as the previous one (the
    usual case) are kept as one tuple of floats per period and turned into arrays once, at the end.
    """

    def __init__(self) -> None:
        self._runs: list[tuple[tuple[str, ...], list[tuple[Any, ...]]]] = []
        self._names: tuple[str, ...] | None = None
        self._rows: list[tuple[Any, ...]] = []

    def add(self, readings: Mapping[str, float]) -> None:
        """Record one control period's readings (name -> value)."""
        names = tuple(readings)
        if names != self._names:
            self._names, self._rows = names, []
            self._runs.append((names, self._rows))
        self._rows.append(tuple(map(float, readings.values())))  # now: a view must not move on

    def values_recorder(self, names: Sequence[str]) -> Any:
        """A function that records one control period's values of ``names`` (in that order). It
        keeps the sequence it is given until :meth:`arrays`, so each period's must be a new one of
        plain floats, as :meth:`~musician.interfaces.Actuator.sense_values` promises."""
        rows: list[Sequence[Any]] = []
        self._names, self._rows = tuple(names), rows
        self._runs.append((self._names, rows))
        return rows.append

    def arrays(self) -> dict[str, np.ndarray]:
        """Each name's readings so far, as float64 arrays, names in order of first appearance."""
        lists: dict[str, list[float]] = {}
        for names, rows in self._runs:
            if set(map(len, rows)) - {len(names)}:
                raise PluginError(f"the actuator's sensor readings do not match its {len(names)} "
                                  f"sensor names", hint="sense_values must give one value per "
                                                        "name of sensor_names")
            for name, column in zip(names, zip(*rows)):
                lists.setdefault(name, []).extend(map(float, column))
        return {name: np.asarray(values) for name, values in lists.items()}


def _shift(excitation: Excitation, offset_s: float) -> Excitation:
    if offset_s == 0.0:
        return excitation
    release = None if excitation.release_s is None else excitation.release_s + offset_s
    return Excitation(excitation.time_s + offset_s, excitation.element, excitation.strength,
                      release, excitation.params)
