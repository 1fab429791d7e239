"""The typed interfaces every plugin component implements.

A plugin supplies classes; the runner builds each from the plugin's resolved configuration
(``Component(config)``) and wires them as ``docs/design.md`` describes:

1. ``world = World(backend, instrument, actuator, seed, timestep_s)``: the physics scene.
2. ``experience = learner.explore(world, target, context)`` (a :class:`RunContext`).
3. ``learner.fit(experience, context)``; ``learner.save(directory)``.
4. ``target.percepts = (learner.extractor() or extractor).extract(target.audio)``, or the notes
   of the score for a plugin whose default target is a score alone.
5. ``plan = learner.plan(target)``; ``performance = learner.perform(world, plan, context)``.
6. ``metrics = evaluator.evaluate(EvaluationInputs(...))``; ``evaluator.plot(...)``.

The core knows no instrument: nothing here names a key, a string or a bar.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from musician.types import (
    Audio,
    Contact,
    Excitation,
    GroundTruth,
    JointState,
    MetricSpec,
    NoteEvent,
    SafetyLimits,
    Score,
    Take,
    Target,
    note_name,
)

if TYPE_CHECKING:  # pragma: no cover
    import gymnasium

    from musician.progress import Progress
    from musician.world import World


# --------------------------------------------------------------------------------------------
# Physical models
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class JointSpring:
    """A passive spring-damper on a joint: torque = -stiffness (q - rest) - damping q'."""

    stiffness: float
    """N m/rad (hinge) or N/m (slide)."""
    damping: float = 0.0
    """N m s/rad or N s/m."""
    rest_position: float = 0.0
    """rad or m."""


@dataclass(frozen=True)
class ModelPart:
    """One part of a scene (an instrument, a robot), in the formats of the engines that load it.

    Attributes
    ----------
    name:
        The part's name, for messages.
    mjcf:
        MuJoCo: XML fragments by MJCF section, e.g. ``{"worldbody": "<body>...</body>",
        "tendon": "...", "actuator": "...", "default": "...", "asset": "...", "contact": "..."}``.
        The MuJoCo backend merges the fragments of all parts into one ``<mujoco>`` document
        with ``<compiler angle="radian" autolimits="true"/>``: every angle is in radians.
    pybullet:
        PyBullet: a function ``build(client_id) -> None`` that creates the part's bodies in a
        connected client (``loadURDF``, ``createMultiBody``, constraints).
    joint_springs:
        Passive springs by joint name, applied by backends whose engine has none (PyBullet);
        MuJoCo parts should use the joint's own ``stiffness``/``damping`` attributes instead.
    position_motors:
        Joint names driven by position control where the engine needs to be told (PyBullet),
        mapped to the maximum motor force or torque (N or N m).
    instability_hints:
        Config keys that usually make this part's simulation blow up (a stiffness or a gain too
        large for the timestep): a backend that detects an unstable simulation names them in
        its :class:`~musician.errors.SimulationError`.
    """

    name: str
    mjcf: Mapping[str, str] = field(default_factory=dict)
    pybullet: Callable[[int], None] | None = None
    joint_springs: Mapping[str, JointSpring] = field(default_factory=dict)
    position_motors: Mapping[str, float] = field(default_factory=dict)
    instability_hints: tuple[str, ...] = ()


class PhysicsBackend(abc.ABC):
    """A headless physics engine behind one interface.

    Implementations live in the ``backends`` plugin (``mujoco``, ``pybullet``); an instrument plugin
    names the one it needs. Controls are set by actuator name (MuJoCo ``<actuator>`` names;
    PyBullet joint names of :attr:`ModelPart.position_motors`, whose value is a target position,
    or of other joints, whose value is a torque).
    """

    name: str = ""
    """Registered name, e.g. ``"mujoco"``."""
    requires: tuple[str, ...] = ()
    """Modules the engine imports (e.g. ``("mujoco",)``); a plugin on this backend is listed as
    needing the extra that provides a missing one (:mod:`musician.extras`)."""

    @abc.abstractmethod
    def load(self, parts: Sequence[ModelPart], timestep_s: float = 0.001,
             gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81)) -> None:
        """Build the scene from its parts. Raises :class:`~musician.errors.SimulationError`."""

    @abc.abstractmethod
    def reset(self, seed: int) -> None:
        """Return to the initial state. ``seed`` seeds any randomness of the engine."""

    @abc.abstractmethod
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps of :attr:`timestep_s`."""

    @property
    @abc.abstractmethod
    def time_s(self) -> float:
        """Simulated time since the last reset, in seconds."""

    @property
    @abc.abstractmethod
    def timestep_s(self) -> float:
        """Physics step in seconds."""

    @abc.abstractmethod
    def joint_names(self) -> tuple[str, ...]:
        """Names of all joints in the scene."""

    @abc.abstractmethod
    def joint_state(self, names: Sequence[str] | None = None) -> JointState:
        """Positions and velocities of the named joints (all if ``None``)."""

    @abc.abstractmethod
    def set_joint_positions(self, positions: Mapping[str, float]) -> None:
        """Teleport joints to positions (rad or m) with zero velocity (for resets)."""

    @abc.abstractmethod
    def set_controls(self, controls: Mapping[str, float]) -> None:
        """Set control values by actuator name; they hold until changed."""

    @abc.abstractmethod
    def contacts(self) -> list[Contact]:
        """Active contacts with their normal forces in newtons."""

    @abc.abstractmethod
    def body_position(self, body: str) -> np.ndarray:
        """World position (m) of a body's (or link's) origin."""

    @property
    @abc.abstractmethod
    def native(self) -> Any:
        """The engine's own handle, for plugin code that needs engine features
        (MuJoCo: ``(model, data)``; PyBullet: the client id)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the engine. Safe to call more than once."""

    def max_contact_force_n(self, bodies: Sequence[str] | None = None) -> float:
        """Largest normal contact force now, in newtons (0 without contacts), over the contacts
        that touch one of ``bodies`` (all contacts if ``None``). Impact forces depend on the
        engine and the timestep (an impulse divided by a step), so limits are engine-specific."""
        wanted = None if bodies is None else set(bodies)
        return max((c.normal_force_n for c in self.contacts()
                    if wanted is None or c.body_a in wanted or c.body_b in wanted), default=0.0)


# --------------------------------------------------------------------------------------------
# Instrument and robot
# --------------------------------------------------------------------------------------------


class Instrument(abc.ABC):
    """A musical instrument: its notes, its physical model, its audio model and its limits.

    Subclasses are built as ``Instrument(config)`` with the plugin's resolved config.
    """

    sample_rate: int = 44100
    """Rate of :meth:`sound` output, in Hz."""

    @property
    @abc.abstractmethod
    def notes(self) -> tuple[int, ...]:
        """MIDI numbers of the notes it can sound, ascending."""

    @property
    def note_names(self) -> tuple[str, ...]:
        """Names of :attr:`notes`, e.g. ``("C3", "D3")``."""
        return tuple(note_name(n) for n in self.notes)

    def playable(self, pitch: int) -> bool:
        """Whether a score or heard note of MIDI ``pitch`` can be played (the runner refuses a
        target with notes that cannot be, before any exploration). Default: one of :attr:`notes`."""
        return int(pitch) in self.notes

    @property
    @abc.abstractmethod
    def safety(self) -> SafetyLimits:
        """Limits that must never be exceeded."""

    @abc.abstractmethod
    def model(self) -> ModelPart:
        """The instrument's physical model for a backend."""

    @property
    def safety_bodies(self) -> tuple[str, ...] | None:
        """Bodies whose contact forces :attr:`safety` limits (``None``: every contact)."""
        return None

    def reset(self, backend: PhysicsBackend, rng: np.random.Generator) -> None:
        """Called after each backend reset (forget sounding state, randomise what is seeded)."""

    @abc.abstractmethod
    def listen(self, backend: PhysicsBackend) -> Sequence[Excitation]:
        """Watch the simulation after one physics step; return the excitations that just happened
        (key passed its threshold, string slipped free, mallet hit). Called every step."""

    def finish(self, backend: PhysicsBackend) -> Sequence[Excitation]:
        """Called once at the end of a take: excitations still in progress (a strike whose
        contact has not ended yet). Default: none."""
        return ()

    @abc.abstractmethod
    def sound(self, excitations: Sequence[Excitation], duration_s: float,
              rng: np.random.Generator) -> Audio:
        """The audio model: what the simulation did, to ``duration_s`` seconds of audio at
        :attr:`sample_rate` Hz (float32 mono)."""

    @abc.abstractmethod
    def nominal_excitation(self, note: NoteEvent) -> Excitation:
        """A typical excitation that sounds ``note`` (for reference renders and conformance)."""

    def truth(self) -> Mapping[str, Any]:
        """Plugin-specific ground truth after a take (true geometry, impact velocities, ...), stored
        in :attr:`GroundTruth.extra`. Only evaluators see it."""
        return {}

    def render(self, score: Score, rng: np.random.Generator, tail_s: float = 1.0) -> Audio:
        """Audio of a score through the audio model alone (no physics): for tests and references."""
        excitations = [self.nominal_excitation(n) for n in score]
        return self.sound(excitations, score.end_s + tail_s, rng)

    def close(self) -> None:
        """Release resources. Safe to call more than once."""


class Actuator(abc.ABC):
    """The robot: what commands it takes, how a command becomes controls, its physical model.

    Built as ``Actuator(config)``. A *command* is one element of :attr:`action_space`; a *plan* is a
    sequence of ``(start_s, command)`` pairs that :class:`~musician.world.World` plays.
    """

    control_period_s: float = 0.01
    """How often :meth:`controls` is asked for new controls, in seconds."""

    @property
    @abc.abstractmethod
    def action_space(self) -> "gymnasium.spaces.Space":
        """The commands it accepts (a gymnasium space)."""

    @abc.abstractmethod
    def model(self) -> ModelPart:
        """The robot's physical model for a backend."""

    def reset(self, backend: PhysicsBackend, rng: np.random.Generator) -> None:
        """Called after each backend reset."""

    @abc.abstractmethod
    def command_duration_s(self, command: Any) -> float:
        """How long a command takes to execute, in seconds."""

    @abc.abstractmethod
    def controls(self, command: Any, elapsed_s: float, backend: PhysicsBackend) -> Mapping[str, float]:
        """Controls (by actuator name) ``elapsed_s`` seconds into executing ``command``. It may
        read proprioception from ``backend`` (joint states) but not the instrument's truth."""

    def idle_controls(self, backend: PhysicsBackend) -> Mapping[str, float]:
        """Controls while no command runs (default: none changed)."""
        return {}

    def sense(self, backend: PhysicsBackend) -> Mapping[str, float]:
        """The robot's own sensor readings now (e.g. fingertip pressure); recorded every control
        period into :attr:`Take.sensors`."""
        return {}

    sensor_names: tuple[str, ...] | None = None
    """Optional: the names of :meth:`sense`'s readings, in order, where they are the same at
    every control period. With them, the World records :meth:`sense_values` instead of
    :meth:`sense` (no dict built per control period; the same :attr:`Take.sensors`). A subclass
    that overrides :meth:`sense` must override :meth:`sense_values` too, or set this to None.
    The conformance kit reads both in one state and compares them, so :meth:`sense` must then
    be a side-effect-free read."""

    def sense_values(self, backend: PhysicsBackend) -> Sequence[float]:
        """:meth:`sense`'s values in the order of :attr:`sensor_names` (override it together
        with them, to skip building the dict). Return a new sequence of plain floats each call,
        never a view of the simulation's arrays or a reused list: the World keeps what it is
        given until the take ends."""
        return tuple(map(float, self.sense(backend).values()))

    def close(self) -> None:
        """Release resources. Safe to call more than once."""


# --------------------------------------------------------------------------------------------
# Hearing, learning, judging
# --------------------------------------------------------------------------------------------


class PerceptExtractor(abc.ABC):
    """Audio to percepts: note events with onset (s), pitch (MIDI) and intensity or loudness.

    Built as ``PerceptExtractor(config)``. It may need training (the piano hand learns to hear
    from its own babbling): then the learner fits it and hands it back through
    :meth:`Learner.extractor`.
    """

    @abc.abstractmethod
    def extract(self, audio: Audio) -> list[NoteEvent]:
        """Note events heard in ``audio``, sorted by onset. Raises
        :class:`~musician.errors.AudioInputError` for unusable audio (silent, empty)."""

    def hears_target(self, audio: Audio) -> bool:
        """Whether these ears hear the target recording ``audio`` (default: yes). ``False``: the
        core's transcriber (:func:`musician.hearing.transcribe`, any monophonic instrument)
        hears it, once, before exploring; the runner then refuses unplayable notes before any
        exploration. Ears that hear the target themselves and need training (they raise
        :class:`~musician.errors.PluginError` until trained) are checked after fitting. May
        raise :class:`~musician.errors.AudioInputError` for a target nobody can hear (too short
        for the core's transcriber): the run is refused before exploring."""
        return True


@dataclass
class RunContext:
    """What a learner gets from the runner besides the world.

    Attributes
    ----------
    seed:
        The run's seed.
    rng:
        A generator derived from the seed for this stage (explore, fit and perform get
        independent streams).
    progress:
        Progress reporting for long stages.
    workdir:
        A directory in the run directory that survives an interrupted run (``experience/``):
        learners that can resume (an append-only pluck database) keep their state here.
    """

    seed: int
    rng: np.random.Generator
    progress: "Progress"
    workdir: Path


class Learner(abc.ABC):
    """Gathers experience, fits a model, saves and loads it, and turns a target into a plan.

    Built as ``Learner(config, instrument, actuator, extractor)``.
    """

    @abc.abstractmethod
    def explore(self, world: "World", target: Target, context: RunContext) -> Any:
        """Gather experience in ``world`` (babbling, exploration, RL rollouts). ``target`` is
        given for learners whose reward depends on it (its ``percepts`` are empty at this point);
        others ignore it. The world holds no ground truth: ``world.truth_log`` and
        ``world.last_truth`` raise :class:`~musician.errors.TruthAccessError`. Returns the
        experience, which :meth:`fit` receives. A rerun into the same run directory resumes
        from the experience kept in ``context.workdir`` whenever the plugin, version, resolved
        config, seed and learner are the same (``experience/manifest.json``); the target is not
        part of that check, so a learner whose experience depends on the target must key what
        it keeps on the target itself (xylophone_psyonic's PPO checkpoints hash its samples)."""

    @abc.abstractmethod
    def fit(self, experience: Any, context: RunContext) -> None:
        """Fit the model from experience."""

    @abc.abstractmethod
    def save(self, directory: Path) -> None:
        """Write the fitted model into ``directory`` (created by the caller)."""

    @abc.abstractmethod
    def load(self, directory: Path) -> None:
        """Read a model written by :meth:`save`; raises PluginError for a foreign or bad file.
        Must not unpickle arbitrary objects."""

    @abc.abstractmethod
    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """Commands that reproduce ``target``: a list of ``(start_s, command)`` pairs (tuples or
        lists of two; ``start_s`` a finite number of seconds, Python or numpy), deterministic; the
        runner refuses anything else (:func:`musician.contracts.checked_plan`).
        A target it cannot play (no notes, a pitch outside the instrument's notes, an unpitched
        note for a pitched instrument) raises :class:`~musician.errors.TargetError` (see
        :func:`musician.targets.require_playable`)."""

    def perform(self, world: "World", plan: list[tuple[float, Any]], context: RunContext) -> Take:
        """Play the plan in the world and return the performance take (default: one reset take)."""
        return world.perform(plan, reset=True)

    def extractor(self) -> PerceptExtractor | None:
        """The percept extractor this learner trained, if it trains one (used to hear the target)."""
        return None

    def report(self) -> dict[str, Any]:
        """Figures about learning (cross-validated accuracy, episodes, ...) for the evaluator."""
        return {}

    def artifacts(self) -> Mapping[str, Audio]:
        """Extra audio to keep in the run directory as ``audio/<name>.wav``."""
        return {}


@dataclass(frozen=True)
class EvaluationInputs:
    """Everything an evaluator may use.

    ``truth`` is the ground truth of the performance take(s) and ``learner_report`` the learner's
    own figures; ``score`` is the true score (``--score``) or ``None``.
    """

    target: Target
    performance: Take
    truth: GroundTruth
    score: Score | None
    performance_percepts: tuple[NoteEvent, ...] = ()
    learner_report: Mapping[str, Any] = field(default_factory=dict)
    truth_log: tuple[GroundTruth, ...] = ()
    """Ground truth of every take of the run (exploration included), in order."""
    earlier_truth_log: tuple[GroundTruth | None, ...] = ()
    """Ground truth of the takes of earlier sessions into the same run directory (a resumed run),
    in order, without ``extra``, None for a take whose line was lost
    (:class:`~musician.truth.TruthLog`); ``truth_log`` holds this
    session's. A take's index in the run is its index in ``earlier_truth_log + truth_log``
    (:attr:`musician.world.World.takes_in_run` before it)."""
    earlier_world_seeds: tuple[int | None, ...] = ()
    """The seed the world was reset with before each take of ``earlier_truth_log`` (None where
    not recorded): a learner's record of an earlier take that kept its world seed matches its
    truth only where the two agree (experience copied into another run directory does not)."""


class Evaluator(abc.ABC):
    """Target versus performance to a flat, JSON-serialisable metrics dict.

    Built as ``Evaluator(config, instrument)``. Every key it returns is documented in
    :attr:`metric_specs` with unit and direction.
    """

    @property
    @abc.abstractmethod
    def metric_specs(self) -> Mapping[str, MetricSpec]:
        """Documentation of every metric :meth:`evaluate` returns."""

    @abc.abstractmethod
    def evaluate(self, inputs: EvaluationInputs) -> dict[str, float | int | bool | None]:
        """The metrics. Must be deterministic for the same inputs."""

    def plot(self, inputs: EvaluationInputs, metrics: Mapping[str, Any], plots_dir: Path) -> list[Path]:
        """Write figures (PNG) into ``plots_dir``; returns their paths."""
        return []
