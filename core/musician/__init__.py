"""musician: simulated robots that learn to play real instruments by ear.

The core knows no instrument. It defines the interfaces (:mod:`musician.interfaces`), the value
types (:mod:`musician.types`), the hook a plugin implements (:mod:`musician.hookspecs`), shared
signal processing (:mod:`musician.dsp`), the world loop (:mod:`musician.world`), the runner and the
``musician`` command line.
"""

from musician.errors import (
    AudioInputError,
    ConfigError,
    MusicianError,
    OutputError,
    PluginError,
    SimulationError,
    TargetError,
    TruthAccessError,
)
from musician.hookspecs import hookimpl
from musician.interfaces import (
    Actuator,
    EvaluationInputs,
    Evaluator,
    Instrument,
    JointSpring,
    Learner,
    ModelPart,
    PerceptExtractor,
    PhysicsBackend,
    RunContext,
)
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
)

__version__ = "0.1.0"

__all__ = [
    "__version__", "hookimpl",
    "MusicianError", "ConfigError", "PluginError", "AudioInputError", "SimulationError",
    "OutputError", "TargetError", "TruthAccessError",
    "Actuator", "Evaluator", "EvaluationInputs", "Instrument", "JointSpring", "Learner",
    "ModelPart", "PerceptExtractor", "PhysicsBackend", "RunContext",
    "Audio", "Contact", "Excitation", "GroundTruth", "JointState", "MetricSpec", "NoteEvent",
    "SafetyLimits", "Score", "Take", "Target",
]
