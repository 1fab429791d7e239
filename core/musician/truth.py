"""Ground truth out of a learner's reach.

A :class:`~musician.world.World` writes the :class:`~musician.types.GroundTruth` of every take
into a :class:`TruthLog` that whoever built the world holds (the runner, an evaluator, a test);
the world itself exposes none of it, so a learner that explores and performs in the world cannot
read what the simulation knows (true excitations, contact forces, geometry). The runner hands the
log only to the evaluator, as :attr:`EvaluationInputs.truth` and :attr:`EvaluationInputs.truth_log`.

A log given a ``path`` (the runner's ``truth.jsonl`` in the run directory) also appends each take's
truth there as one JSON line, as it happens (numeric ``params`` only), and loads the lines of earlier sessions into the same
run directory (a resumed run) as :attr:`TruthLog.earlier`: so an evaluator can judge the takes of
the experience a learner resumed from as a fresh run's evaluator judges them. A line keeps the
excitations, the largest contact force and the duration; :attr:`GroundTruth.extra` (true geometry,
the same for every take) is not kept, so the earlier takes have an empty ``extra``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Iterator

from musician.errors import SimulationError, TruthAccessError
from musician.store import RecordStore
from musician.types import Excitation, GroundTruth

log = logging.getLogger(__name__)


class TruthLog:
    """The ground truth of every take of one world, in order.

    ``path``: a JSON-lines file (:class:`~musician.store.RecordStore`) that keeps each take's
    truth (without ``extra``) as it is recorded; the takes already in it, from earlier sessions
    into the same run directory, are :attr:`earlier`. ``None``: in memory only."""

    def __init__(self, path: str | Path | None = None) -> None:
        self._takes: list[GroundTruth] = []
        self._store = RecordStore(path, check=_check_line) if path is not None else None
        self._earlier: tuple[GroundTruth | None, ...] = ()
        self._earlier_seeds: tuple[int | None, ...] = ()
        if self._store is not None:
            lines, _problems = self._store.load(repair=True)
            # by each line's take index: a bad line skipped on loading (and dropped from the file
            # by the repair) leaves its take None rather than moving the takes after it. Take
            # indices only grow in the file; a line whose index does not (a damaged one) is
            # skipped, so a take number is never handed out twice.
            by_take: dict[int, dict[str, Any]] = {}
            last = -1
            for line in lines:
                take = int(line["take"])
                if take <= last:
                    log.warning("%s: skipped a truth line whose take %d does not follow take %d",
                                self._store.path, take, last)
                    continue
                by_take[take] = line
                last = take
            found = [by_take.get(k) for k in range(last + 1)]
            self._earlier = tuple(None if line is None else truth_from_line(line) for line in found)
            self._earlier_seeds = tuple(None if line is None or line.get("world_seed") is None
                                        else int(line["world_seed"]) for line in found)

    def record(self, truth: GroundTruth, world_seed: int | None = None) -> None:
        """Append the truth of one take (called by the world after each take); also to the file,
        if the log has one. ``world_seed``: the seed the world was last reset with, kept in the
        file so that a learner's record of the take can be matched to it after a resume."""
        self._takes.append(truth)
        if self._store is not None:
            self._store.append(truth_line(truth, len(self._earlier) + len(self._takes) - 1,
                                          world_seed))

    @property
    def earlier_world_seeds(self) -> tuple[int | None, ...]:
        """The world seed recorded with each of :attr:`earlier` (None: not recorded or lost)."""
        return self._earlier_seeds

    @property
    def earlier(self) -> tuple[GroundTruth | None, ...]:
        """The takes of earlier sessions into the same run directory (loaded from the file),
        oldest first, indexed by take (None for a take whose line was lost); not in
        :attr:`takes`. Empty for a log without a file or a fresh run."""
        return self._earlier

    @property
    def takes_in_run(self) -> int:
        """How many takes the run directory has seen: the earlier sessions' and this one's."""
        return len(self._earlier) + len(self._takes)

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


MAX_TAKES = 10_000_000
"""The largest take index a truth line may hold (a damaged line's absurd index is refused)."""


def truth_line(truth: GroundTruth, index: int, world_seed: int | None = None) -> dict[str, Any]:
    """One take's truth as a JSON-able line (``extra`` left out); ``index``: its take in the run;
    ``world_seed``: the seed the world was reset with before it (None: not known)."""
    return {"take": int(index), "world_seed": None if world_seed is None else int(world_seed),
            "max_contact_force_n": float(truth.max_contact_force_n),
            "duration_s": float(truth.duration_s),
            "excitations": [[float(e.time_s), int(e.element), float(e.strength),
                             None if e.release_s is None else float(e.release_s),
                             {str(k): float(v) for k, v in dict(e.params).items()
                              if isinstance(v, (int, float))}]
                            for e in truth.excitations]}


def truth_from_line(line: dict[str, Any]) -> GroundTruth:
    """The :class:`GroundTruth` of a line written by :func:`truth_line` (with an empty ``extra``)."""
    return GroundTruth(tuple(Excitation(float(t), int(el), float(st), None if rel is None else float(rel),
                                        dict(params)) for t, el, st, rel, params in line["excitations"]),
                       float(line["max_contact_force_n"]), float(line["duration_s"]), {})


def _check_line(line: dict) -> str | None:
    """Why a loaded truth line is unusable, or ``None``."""
    try:
        if not 0 <= int(line["take"]) <= MAX_TAKES:
            raise ValueError("take out of range")
        if line.get("world_seed") is not None:
            int(line["world_seed"])
        truth_from_line(line)
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        return f"not a take's truth ({type(exc).__name__})"
    return None


def truth_access_error(name: str) -> TruthAccessError:
    """The error a world raises when ``name`` (``truth_log``, ``last_truth``) is read from it."""
    return TruthAccessError(
        f"world.{name} was read: the world a learner explores and performs in holds no ground "
        "truth (true excitations, contact forces); only the evaluator receives it",
        hint="learn from what the robot perceives (Take.audio, Take.sensors); judge with the "
             "truth in Evaluator.evaluate(inputs.truth, inputs.truth_log)")

