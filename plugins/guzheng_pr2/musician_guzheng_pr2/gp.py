"""Gaussian processes of AVPE (IV-H) with fixed RBF length scales and incremental updates.

Both models are exact GP regressions with a squared-exponential kernel whose length scales are
fixed (trust regions must not depend on unstratified samples, IV-H). Adding a point extends the
Cholesky factor by one row, ``O(n^2)`` instead of the ``O(n^3)`` refit; :meth:`IncrementalGP.refit`
is the from-scratch baseline the benchmark compares against.

* :class:`LoudnessGP` (``D``): targets normalised to zero mean and unit variance.
* :class:`ValidityGP` (``V``): regression on the +-1 validity labels, then the probit of the
  posterior, ``V = Phi(mu / sigma)`` (the paper's ``1/2 + 1/2 erf(mu / (sigma sqrt 2))``).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import ndtr


class IncrementalGP:
    """GP regression, zero prior mean, RBF kernel with fixed ``length_scales``."""

    def __init__(self, length_scales: np.ndarray, signal_var: float = 1.0, noise_var: float = 0.1) -> None:
        self.length_scales = np.asarray(length_scales, float)
        self.signal_var = float(signal_var)
        self.noise_var = float(noise_var)
        d = len(self.length_scales)
        self.X = np.zeros((0, d))
        self.y = np.zeros(0)
        self._L = np.zeros((0, 0))

    def kernel(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Squared-exponential covariance between rows of ``A`` and ``B``."""
        a = np.asarray(A, float) / self.length_scales
        b = np.asarray(B, float) / self.length_scales
        d2 = np.sum(a * a, 1)[:, None] + np.sum(b * b, 1)[None, :] - 2.0 * a @ b.T
        return self.signal_var * np.exp(-0.5 * np.maximum(d2, 0.0))

    @property
    def n(self) -> int:
        """Number of observations."""
        return len(self.y)

    def add(self, x: np.ndarray, y: float) -> None:
        """Add one observation: the Cholesky factor grows by one row (O(n^2))."""
        x = np.asarray(x, float).reshape(1, -1)
        k = self.kernel(self.X, x)[:, 0] if self.n else np.zeros(0)
        kxx = self.signal_var + self.noise_var
        if self.n:
            l = solve_triangular(self._L, k, lower=True, check_finite=False)
            d = np.sqrt(max(kxx - float(l @ l), 1e-12))
            L = np.zeros((self.n + 1, self.n + 1))
            L[:-1, :-1] = self._L
            L[-1, :-1] = l
            L[-1, -1] = d
        else:
            L = np.array([[np.sqrt(kxx)]])
        self._L = L
        self.X = np.vstack([self.X, x])
        self.y = np.r_[self.y, float(y)]

    def refit(self) -> None:
        """Rebuild the Cholesky factor from scratch (O(n^3)); the benchmark's baseline."""
        K = self.kernel(self.X, self.X) + self.noise_var * np.eye(self.n)
        self._L = np.linalg.cholesky(K)

    def _targets(self) -> tuple[np.ndarray, float, float]:
        return self.y, 0.0, 1.0

    def predict(self, Xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and standard deviation of the latent function at ``Xs``."""
        Xs = np.asarray(Xs, float)
        if self.n == 0:
            return np.zeros(len(Xs)), np.full(len(Xs), np.sqrt(self.signal_var))
        y, offset, scale = self._targets()
        Ks = self.kernel(Xs, self.X)
        v = solve_triangular(self._L, Ks.T, lower=True, check_finite=False)
        alpha = solve_triangular(self._L, (y - offset) / scale, lower=True, check_finite=False)
        mean = v.T @ alpha
        var = np.maximum(self.signal_var - np.sum(v * v, axis=0), 1e-12)
        return offset + scale * mean, scale * np.sqrt(var)


class LoudnessGP(IncrementalGP):
    """``D``: loudness (dBA above the noise floor) with targets normalised by their statistics."""

    def _targets(self) -> tuple[np.ndarray, float, float]:
        if self.n < 2:
            return self.y, float(self.y.mean()) if self.n else 0.0, 1.0
        scale = float(self.y.std()) or 1.0
        return self.y, float(self.y.mean()), scale


class ValidityGP(IncrementalGP):
    """``V``: probability that a pluck is valid, the probit of a GP over the +-1 labels."""

    def validity(self, Xs: np.ndarray) -> np.ndarray:
        """``Phi(mu / sigma)`` at ``Xs``."""
        mean, std = self.predict(Xs)
        return ndtr(mean / std)
