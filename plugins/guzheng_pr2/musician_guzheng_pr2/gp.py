"""Gaussian processes of AVPE (IV-H) with fixed RBF length scales and incremental updates.

Both models are exact GP regressions with a squared-exponential kernel whose length scales are
fixed (trust regions must not depend on unstratified samples, IV-H). The model keeps the inverse
of the Cholesky factor, ``W = L^-1`` (lower triangular), and the whitened targets ``W y`` and
``W 1`` in buffers that grow by doubling. Adding a point appends one row to each, ``O(n^2)``
(two matrix-vector products, no copy of the factor); a prediction at ``m`` candidates is one
blocked triangular matrix product ``W K*^T`` (``~0.6 n^2 m`` multiply-adds, the same order as the
triangular solve it replaces, but on the buffer in place). :func:`direct_posterior` is the
from-scratch Cholesky solve the test and the benchmark compare against.

* :class:`LoudnessGP` (``D``): targets normalised to zero mean and unit variance.
* :class:`ValidityGP` (``V``): regression on the +-1 validity labels, then the probit of the
  posterior, ``V = Phi(mu / sigma)`` (the paper's ``1/2 + 1/2 erf(mu / (sigma sqrt 2))``).
"""

from __future__ import annotations

import numpy as np

# scipy.linalg and scipy.special are imported where they are used (about 0.8 s), not when
# `musician plugins` imports the plugin

BLOCK_ROWS = 512
"""Rows of ``W`` per block of the candidate product: block ``j`` needs only ``W``'s first
``(j + 1) * BLOCK_ROWS`` columns, which skips most of the zero upper triangle."""


def rbf_kernel(A: np.ndarray, B: np.ndarray, length_scales: np.ndarray, signal_var: float) -> np.ndarray:
    """Squared-exponential covariance between rows of ``A`` and ``B``."""
    a = np.asarray(A, float) / length_scales
    b = np.asarray(B, float) / length_scales
    d2 = np.sum(a * a, 1)[:, None] + np.sum(b * b, 1)[None, :] - 2.0 * a @ b.T
    return signal_var * np.exp(-0.5 * np.maximum(d2, 0.0))


def direct_posterior(X: np.ndarray, y: np.ndarray, Xs: np.ndarray, length_scales: np.ndarray,
                     signal_var: float, noise_var: float) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and variance of a zero-mean GP at ``Xs``, by a full Cholesky factorisation
    and triangular solves (``O(n^3 + n^2 m)``): the reference the incremental model must match."""
    K = rbf_kernel(X, X, length_scales, signal_var) + noise_var * np.eye(len(X))
    L = np.linalg.cholesky(K)
    from scipy.linalg import solve_triangular

    v = solve_triangular(L, rbf_kernel(Xs, X, length_scales, signal_var).T, lower=True, check_finite=False)
    z = solve_triangular(L, np.asarray(y, float), lower=True, check_finite=False)
    return v.T @ z, np.maximum(signal_var - np.sum(v * v, axis=0), 1e-12)


class IncrementalGP:
    """GP regression, zero prior mean, RBF kernel with fixed ``length_scales``."""

    def __init__(self, length_scales: np.ndarray, signal_var: float = 1.0, noise_var: float = 0.1) -> None:
        self.length_scales = np.asarray(length_scales, float)
        self.signal_var = float(signal_var)
        self.noise_var = float(noise_var)
        self._n = 0
        self._grow(64)

    def _grow(self, capacity: int) -> None:
        """Reallocate the buffers for ``capacity`` observations, keeping the first ``n``."""
        n, d = self._n, len(self.length_scales)
        X, y, W = np.zeros((capacity, d)), np.zeros(capacity), np.zeros((capacity, capacity))
        zy, z1 = np.zeros(capacity), np.zeros(capacity)
        if n:
            X[:n], y[:n], W[:n, :n], zy[:n], z1[:n] = self._X[:n], self._y[:n], self._W[:n, :n], \
                self._zy[:n], self._z1[:n]
        self._X, self._y, self._W, self._zy, self._z1 = X, y, W, zy, z1

    def kernel(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Squared-exponential covariance between rows of ``A`` and ``B``."""
        return rbf_kernel(A, B, self.length_scales, self.signal_var)

    @property
    def n(self) -> int:
        """Number of observations."""
        return self._n

    def add(self, x: np.ndarray, y: float) -> None:
        """Add one observation: ``W``, ``W y`` and ``W 1`` grow by one row (O(n^2))."""
        n = self._n
        if n == len(self._y):
            self._grow(2 * n)
        x = np.asarray(x, float).reshape(-1)
        kxx = self.signal_var + self.noise_var
        W = self._W[:n, :n]
        if n:
            l = W @ self.kernel(self._X[:n], x[None, :])[:, 0]  # L^-1 k
            d = np.sqrt(max(kxx - float(l @ l), 1e-12))
            self._W[n, :n] = (l @ W) / -d
            self._zy[n] = (float(y) - float(l @ self._zy[:n])) / d
            self._z1[n] = (1.0 - float(l @ self._z1[:n])) / d
        else:
            d = np.sqrt(kxx)
            self._zy[0], self._z1[0] = float(y) / d, 1.0 / d
        self._W[n, n] = 1.0 / d
        self._X[n], self._y[n] = x, float(y)
        self._n = n + 1

    def refit(self) -> None:
        """Rebuild ``W`` and the whitened targets from scratch (O(n^3))."""
        n = self._n
        K = self.kernel(self._X[:n], self._X[:n]) + self.noise_var * np.eye(n)
        from scipy.linalg import solve_triangular

        W = solve_triangular(np.linalg.cholesky(K), np.eye(n), lower=True, check_finite=False)
        self._W[:n, :n] = W
        self._zy[:n], self._z1[:n] = W @ self._y[:n], W @ np.ones(n)

    def _offset_scale(self) -> tuple[float, float]:
        """Target normalisation ``(offset, scale)``: none for the plain model."""
        return 0.0, 1.0

    def predict(self, Xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and standard deviation of the latent function at ``Xs``."""
        Xs = np.asarray(Xs, float)
        n = self._n
        if n == 0:
            return np.zeros(len(Xs)), np.full(len(Xs), np.sqrt(self.signal_var))
        offset, scale = self._offset_scale()
        Ks_t = self.kernel(self._X[:n], Xs)  # n x m
        z = self._zy[:n] - offset * self._z1[:n]  # L^-1 (y - offset)
        mean = np.zeros(len(Xs))
        sq = np.zeros(len(Xs))
        for start in range(0, n, BLOCK_ROWS):
            stop = min(start + BLOCK_ROWS, n)
            v = self._W[start:stop, :stop] @ Ks_t[:stop]  # rows start:stop of L^-1 K*^T
            mean += z[start:stop] @ v
            sq += np.einsum("ij,ij->j", v, v)
        var = np.maximum(self.signal_var - sq, 1e-12)
        return offset + mean, scale * np.sqrt(var)


class LoudnessGP(IncrementalGP):
    """``D``: loudness (dBA above the noise floor) with targets normalised by their statistics."""

    def _offset_scale(self) -> tuple[float, float]:
        y = self._y[:self._n]
        if self._n < 2:
            return (float(y.mean()) if self._n else 0.0), 1.0
        return float(y.mean()), float(y.std()) or 1.0


class ValidityGP(IncrementalGP):
    """``V``: probability that a pluck is valid, the probit of a GP over the +-1 labels."""

    def validity(self, Xs: np.ndarray) -> np.ndarray:
        """``Phi(mu / sigma)`` at ``Xs``."""
        mean, std = self.predict(Xs)
        from scipy.special import ndtr

        return ndtr(mean / std)
