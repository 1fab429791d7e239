"""Ground truth out of a learner's reach.

A :class:`~musician.world.World` writes the :class:`~musician.types.GroundTruth` of every take
into a :class:`TruthLog` that whoever built the world holds (the runner, an evaluator, a test);
the world itself exposes none of it, so a learner that explores and performs in the world cannot
read what the simulation knows (true excitations, contact forces, geometry). The runner hands the
log only to the evaluator, as :attr:`EvaluationInputs.truth` and :attr:`EvaluationInputs.truth_log`.
"""

from __future__ import annotations

from typing import Iterator

from musician.errors import SimulationError, TruthAccessError
from musician.types import GroundTruth


class TruthLog:
    """The ground truth of every take of one world, in order."""

    def __init__(self) -> None:
        self._takes: list[GroundTruth] = []

    def record(self, truth: GroundTruth) -> None:
        """Append the truth of one take (called by the world after each take)."""
        self._takes.append(truth)

    @property
    def takes(self) -> tuple[GroundTruth, ...]:
        """Every take's truth, oldest first."""
        return tuple(self._takes)

    @property
    def last(self) -> GroundTruth:
        """The latest take's truth; SimulationError before the first take."""
        if not self._takes:
            raise SimulationError("no take has been performed yet")
        return self._takes[-1]

    def __len__(self) -> int:
        return len(self._takes)

    def __iter__(self) -> Iterator[GroundTruth]:
        return iter(tuple(self._takes))


def truth_access_error(name: str) -> TruthAccessError:
    """The error a world raises when ``name`` (``truth_log``, ``last_truth``) is read from it."""
    return TruthAccessError(
        f"world.{name} was read: the world a learner explores and performs in holds no ground "
        "truth (true excitations, contact forces); only the evaluator receives it",
        hint="learn from what the robot perceives (Take.audio, Take.sensors); judge with the "
             "truth in Evaluator.evaluate(inputs.truth, inputs.truth_log)")

