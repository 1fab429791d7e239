"""Less per-call overhead in PPO's small networks, with the same numbers.

PPO's update (Table III: 20 epochs x 10 minibatches of 100 per 1000 steps) and every rollout
step build torch ``Categorical`` distributions over the discrete moves. By default torch checks
each distribution's arguments (that the logits are finite, that an action lies in the support)
on every construction and every ``log_prob``; with a 64x64 network these checks cost about as
much as the arithmetic. :func:`unchecked_distributions` turns the checks off for the duration of
training: they only raise on bad input and compute nothing the learner uses, so the same seed
gives the same weights and the same metrics (tested). Measured on one core: one update 1.67 s
with the checks, 0.43-0.99 s without, on the shared 2-core machine (load 2-5).
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator


@contextmanager
def unchecked_distributions() -> Iterator[None]:
    """Within the block, torch distributions skip their argument checks; after it they check
    again (torch's default, ``__debug__``)."""
    from torch.distributions import Distribution

    Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        Distribution.set_default_validate_args(__debug__)  # torch's own default
