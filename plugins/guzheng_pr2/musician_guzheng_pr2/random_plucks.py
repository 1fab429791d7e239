"""The random-exploration baseline of Fig. 7 as a learner of its own (``--learner random``).

The same pipeline as :class:`~musician_guzheng_pr2.learner.GuzhengLearner` (noise floor, geometry
exploration, the same V and D models, the same playing), except that every exploration pluck of
the ``avpe`` and ``focus`` stages is drawn uniformly at random (position, deflection, waypoint height and angle, exactly as
the learner's internal ``baseline`` stage draws them, and blind to the force model) instead of where D is most uncertain. Its
``iou_at_70`` and ``loudness_mae_db_at_50`` are then the paper's "random" curve, run on the same
seeds and through the same sweep as AVPE.
"""

from __future__ import annotations

import numpy as np

from musician_guzheng_pr2.gp import LoudnessGP, ValidityGP
from musician_guzheng_pr2.learner import GuzhengLearner, random_pluck


class RandomPlucks(GuzhengLearner):
    """Pluck and Play with uniformly random exploration plucks instead of AVPE."""

    def guards(self, phase: str) -> bool:
        """No force guard on the random exploration plucks (nor the baseline and test ones)."""
        return phase not in ("avpe", "focus", "baseline", "test")

    def next_pluck(self, v: ValidityGP, d: LoudnessGP, rng: np.random.Generator
                   ) -> tuple[float, float, float, float]:
        """A uniformly random pluck; V, D and the force model are ignored."""
        return random_pluck(self.config, rng)
