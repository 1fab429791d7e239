"""A fast, bit-exact kernel of the string model's additive synthesis (``instrument._pluck``).

A plucked string is a sum of damped partials; each partial is the impulse response of a
two-pole resonator ``b = [0, c_k]``, ``a = [1, a1_k, a2_k]``. Filtering one impulse per partial
with ``scipy.signal.lfilter`` walks the whole tone once per partial, each walk bound by the
latency of its own recursion. :func:`partial_sum` runs all the partials' recursions in one pass
(compiled with numba, which librosa already requires), with exactly lfilter's arithmetic (the
transposed direct form II, in the same order, no fused multiply-adds), so the tone is the same
to the last bit; ``tests/test_guzheng_pr2.py`` checks this against lfilter.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable

import numpy as np


def partial_sum(numerators: np.ndarray, a1: np.ndarray, a2: np.ndarray, n_samples: int) -> np.ndarray:
    """``sum_k lfilter([0, numerators[k]], [1, a1[k], a2[k]], impulse)`` over ``n_samples``
    samples, the partials added in order ``k = 0, 1, ...`` (float64)."""
    c = np.ascontiguousarray(numerators, np.float64)
    if len(c) == 0:
        return np.zeros(int(n_samples))
    return _kernel()(c, np.ascontiguousarray(a1, np.float64), np.ascontiguousarray(a2, np.float64),
                     int(n_samples))


@lru_cache(maxsize=None)
def _kernel() -> Callable[..., np.ndarray]:
    """The compiled loop (built on first use, about 1 s, not at import)."""
    import numba

    @numba.njit(cache=False, fastmath=False)
    def run(c: np.ndarray, a1: np.ndarray, a2: np.ndarray, m: int) -> np.ndarray:  # pragma: no cover
        k_count = len(c)
        out = np.zeros(m)
        z0 = np.zeros(k_count)
        z1 = np.zeros(k_count)
        for n in range(m):
            x = 1.0 if n == 0 else 0.0
            total = 0.0
            for k in range(k_count):
                # lfilter's DOUBLE_filt with b = [0, c_k, 0] (b padded to len(a)), a0 = 1
                y = z0[k] + 0.0 * x
                z0[k] = z1[k] + x * c[k] - y * a1[k]
                z1[k] = x * 0.0 - y * a2[k]
                total = total + y
            out[n] = total
        return out

    return run
