"""The robot's model of the string force a pluck will cause (the binding safety limit).

The robot senses the force on its finger (the pressure sensor, IV-B); the peak of each pluck is
stored with its record. Before AVPE or the player commits to a pluck, it predicts that peak:

* prior mean: the finger spring's stiffness times the commanded penetration past the string
  (``FLEX_STIFFNESS[0] * (delta_y + PENETRATION_OFFSET_M)``), which the robot knows from its own
  design. It is an upper bound where the string is stiff and overestimates elsewhere;
* a GP (fixed length scales, the same 4-D input as V and D) on the measured residuals.

A pluck is accepted when ``mean + 2 std`` stays below ``safety_margin * max_string_force_n``. Far
from measured plucks the prior alone decides (conservative); near them the residual lets AVPE
approach the limit. The random baseline ignores this model.
"""

from __future__ import annotations

import numpy as np

from musician_guzheng_pr2.gp import IncrementalGP
from musician_guzheng_pr2.robot import FLEX_STIFFNESS

PENETRATION_OFFSET_M = 0.004
"""The plectrum touches the string from about 4 mm before the waypoint's nominal crossing (the
dive starts 4.5 mm before the string; assumption from the primitive's geometry)."""
RESIDUAL_STD_N = 2.0
"""Prior standard deviation of the residual force (N; assumption, the spread seen in geometry
plucks at one deflection)."""
SENSOR_NOISE_N = 0.5
"""Standard deviation of one measured peak force about the model (N; assumption)."""


class ForceModel:
    """Predicted peak string force (N) of a pluck, from the robot's own sensed forces."""

    def __init__(self, length_scales: np.ndarray) -> None:
        self.gp = IncrementalGP(np.asarray(length_scales, float), RESIDUAL_STD_N ** 2, SENSOR_NOISE_N ** 2)

    @staticmethod
    def prior_n(delta_y_m: np.ndarray) -> np.ndarray:
        """Finger-stiffness bound of the force for commanded deflection offsets (m)."""
        return FLEX_STIFFNESS[0] * np.maximum(np.asarray(delta_y_m, float) + PENETRATION_OFFSET_M, 0.0)

    def add(self, x_unit: np.ndarray, delta_y_m: float, force_n: float) -> None:
        """One sensed peak force (N) at the normalised input ``x_unit``."""
        self.gp.add(x_unit, float(force_n) - float(self.prior_n(delta_y_m)))

    def upper_n(self, X_unit: np.ndarray, delta_y_m: np.ndarray) -> np.ndarray:
        """``mean + 2 std`` of the predicted peak force (N) at normalised inputs."""
        mean, std = self.gp.predict(np.asarray(X_unit, float))
        return self.prior_n(delta_y_m) + mean + 2.0 * std
