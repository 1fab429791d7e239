"""The one message of a simulation that blew up, for both backends.

An unstable simulation (a stiffness or gain too large for the timestep) is a user error: the
config asked for physics the engine cannot integrate. The message names the simulation (engine
and model parts), the simulated time and the config keys the parts declare as the usual causes
(:attr:`musician.ModelPart.instability_hints`); the core and the backends stay instrument-agnostic.
"""

from __future__ import annotations

from typing import Sequence

from musician.errors import SimulationError
from musician.interfaces import ModelPart


def hint_keys(parts: Sequence[ModelPart]) -> tuple[str, ...]:
    """The parts' instability hints in order, each once."""
    keys: list[str] = []
    for part in parts:
        for key in part.instability_hints:
            if key not in keys:
                keys.append(key)
    return tuple(keys)


def instability_error(engine: str, part_names: Sequence[str], time_s: float, detail: str,
                      keys: Sequence[str]) -> SimulationError:
    """``SimulationError``: the ``engine`` simulation of ``part_names`` became unstable at
    ``time_s`` seconds of simulated time; ``detail`` is the engine's own words (one line)."""
    what = ", ".join(part_names) or "the scene"
    message = (f"the {engine} simulation of {what} became unstable at t = {time_s:.4f} s "
               f"of simulated time ({detail})")
    if keys:
        hint = (f"this usually comes from {', '.join(keys)}: lower the stiffness or gain, or the "
                "timestep")
    else:
        hint = "lower the timestep or the stiffness and gains of the model"
    return SimulationError(" ".join(message.split()), hint=hint)
