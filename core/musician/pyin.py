"""Probabilistic YIN (pYIN, Mauch & Dixon 2014) as librosa 0.11 computes it, in less time.

:func:`pyin` returns what ``librosa.pyin`` returns for a mono signal (``center=True``, zero
padding, unvoiced frames nan), computed the same way step by step, so the pitch track is the
same bit for bit (checked on the hearing fixtures and development renders; tests in
``tests/test_hearing_pyin.py``). Two steps differ in how, not in what:

* the trough probabilities of each frame (YIN's troughs under each of the thresholds, with the
  Boltzmann prior on their order) are found for all frames at once, with the prior read from a
  table of ``scipy.stats.boltzmann.pmf`` values, not by one scipy call per frame;
* the Viterbi decoder looks, for each state, only at the states that can lead to it (the
  transition matrix's nonzero entries: 42 of 500 at the hearing's settings), and at all states
  only where one of the others could still be the best (:func:`banded_viterbi`), not at all 500
  for every state and frame.

The transition matrix is built once per setting (:func:`pyin_transition`). Units: Hz, samples,
frames (``hop_length`` samples apart, centred).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable, NamedTuple

import numpy as np

# librosa and scipy are imported inside functions: importing librosa costs about a second.


def pyin(y: np.ndarray, *, fmin: float, fmax: float, sr: int, frame_length: int = 2048,
         hop_length: int | None = None, n_thresholds: int = 100,
         beta_parameters: tuple[float, float] = (2, 18), boltzmann_parameter: float = 2,
         resolution: float = 0.1, max_transition_rate: float = 35.92, switch_prob: float = 0.01,
         no_trough_prob: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(f0_hz, voiced, voiced_prob)`` per frame of the 1-D signal ``y`` (rate ``sr`` Hz), as
    ``librosa.pyin`` with the same arguments gives them (f0 is nan where unvoiced). ``fmin`` and
    ``fmax`` in Hz, ``frame_length`` and ``hop_length`` in samples, ``resolution`` in semitones,
    ``max_transition_rate`` in octaves per second."""
    import librosa
    import scipy.stats

    if y.ndim != 1:
        raise ValueError(f"pyin: a mono signal is needed, not shape {y.shape}")
    if not 0 < fmin < fmax <= sr / 2 or sr / fmin >= frame_length - 1:
        raise ValueError(f"pyin: fmin={fmin} and fmax={fmax} Hz do not fit sr={sr}, "
                         f"frame_length={frame_length}")
    hop_length = frame_length // 4 if hop_length is None else hop_length
    padded = np.pad(y, (frame_length // 2, frame_length // 2), mode="constant")
    y_frames = librosa.util.frame(padded, frame_length=frame_length, hop_length=hop_length)
    min_period = int(np.floor(sr / fmax))
    max_period = min(int(np.ceil(sr / fmin)), frame_length - 1)
    yin_frames = cumulative_mean_normalized_difference(y_frames, min_period, max_period)
    shifts = parabolic_shifts(yin_frames)
    thresholds = np.linspace(0, 1, n_thresholds + 1)
    beta_cdf = scipy.stats.beta.cdf(thresholds, beta_parameters[0], beta_parameters[1])
    beta_probs = np.diff(beta_cdf)
    n_bins_per_semitone = int(np.ceil(1.0 / resolution))
    n_pitch_bins = int(np.floor(12 * n_bins_per_semitone * np.log2(fmax / fmin))) + 1
    yin_probs = trough_probabilities(yin_frames, thresholds, beta_probs, boltzmann_parameter,
                                     no_trough_prob)
    observation, voiced_prob = observation_probabilities(
        yin_probs, shifts, sr, min_period, fmin, n_pitch_bins, n_bins_per_semitone)
    max_semitones_per_frame = round(max_transition_rate * 12 * hop_length / sr)
    transition_width = max_semitones_per_frame * n_bins_per_semitone + 1
    transition = pyin_transition(n_pitch_bins, transition_width, switch_prob)
    p_init = np.ones(2 * n_pitch_bins) / (2 * n_pitch_bins)
    states = banded_viterbi(observation, transition, p_init,
                            _pyin_band(n_pitch_bins, transition_width, switch_prob))
    freqs = fmin * 2 ** (np.arange(n_pitch_bins) / (12 * n_bins_per_semitone))
    f0 = freqs[states % n_pitch_bins]
    voiced = states < n_pitch_bins
    f0[~voiced] = np.nan
    return f0, voiced, voiced_prob[0]


def cumulative_mean_normalized_difference(y_frames: np.ndarray, min_period: int,
                                          max_period: int) -> np.ndarray:
    """YIN's cumulative mean normalised difference (de Cheveigné & Kawahara 2002, eq. 8) of each
    column of ``y_frames`` (samples x frames), for periods ``min_period`` to ``max_period``
    samples: shape (max_period - min_period + 1, frames). librosa's computation."""
    import librosa

    acf = librosa.autocorrelate(y_frames, max_size=max_period + 1, axis=-2)
    energy = np.square(y_frames)
    np.cumsum(energy, out=energy, axis=-2)
    k = slice(1, max_period + 1)
    energy[0, :] = 0
    energy[k, :] = 2 * (acf[0:1, :] - acf[k, :]) - energy[:k.stop - 1, :]
    numerator = energy[min_period:max_period + 1, :]
    k_range = np.r_[k][:, np.newaxis]
    cumulative_mean = np.cumsum(energy[k, :], axis=-2) / k_range
    denominator = cumulative_mean[min_period - 1:max_period, :]
    return numerator / (denominator + librosa.util.tiny(denominator))


def parabolic_shifts(x: np.ndarray) -> np.ndarray:
    """Per entry of ``x`` (periods x frames), the offset (in periods) of the optimum of the
    parabola through it and its two neighbours along axis 0; 0 where that offset would exceed
    one period, and on the first and last rows (librosa's ``_parabolic_interpolation``)."""
    shifts = np.zeros_like(x)
    left, centre, right = x[:-2], x[1:-1], x[2:]
    a = right + left - 2 * centre
    b = (right - left) / 2
    inside = ~(np.abs(b) >= np.abs(a))  # (a nan gives nan there, as librosa's stencil does)
    with np.errstate(invalid="ignore", divide="ignore"):
        np.divide(-b, a, out=shifts[1:-1], where=inside)
    return shifts


def trough_probabilities(yin_frames: np.ndarray, thresholds: np.ndarray, beta_probs: np.ndarray,
                         boltzmann_parameter: float, no_trough_prob: float,
                         chunk_frames: int = 512) -> np.ndarray:
    """Per period and frame of ``yin_frames`` (:func:`cumulative_mean_normalized_difference`),
    the probability that the frame's period is that one (nonzero at troughs only): for each of
    ``thresholds[1:]`` (weights ``beta_probs``), the troughs under it, the k-th of ``n`` taking
    the Boltzmann prior ``pmf(k, boltzmann_parameter, n)``; the deepest trough also takes
    ``no_trough_prob`` of the weight of the thresholds it is not under. librosa's
    ``__pyin_helper``, for ``chunk_frames`` frames at a time."""
    is_trough = _troughs(yin_frames)
    probs = np.zeros_like(yin_frames)
    n_frames = yin_frames.shape[1]
    pmf = _boltzmann_table(int(is_trough.sum(axis=0).max(initial=0)), boltzmann_parameter)
    below_sums = np.array([np.sum(beta_probs[:n]) for n in range(len(beta_probs) + 1)])
    for first in range(0, n_frames, chunk_frames):
        last = min(n_frames, first + chunk_frames)
        frame, period = np.nonzero(is_trough[:, first:last].T)  # frame-major, periods ascending
        if not len(frame):
            continue
        heights = yin_frames[period, first + frame]
        below = np.less.outer(heights, thresholds[1:])  # trough x threshold
        counts = np.cumsum(below, axis=0)
        starts = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]])
        ends = np.r_[starts[1:], len(frame)]
        base = np.zeros((len(starts), below.shape[1]), dtype=counts.dtype)
        base[1:] = counts[starts[1:] - 1]  # troughs under each threshold in the frames before
        group = np.repeat(np.arange(len(starts)), ends - starts)
        positions = counts - base[group] - 1  # the trough's rank among its frame's under it
        n_troughs = (counts[ends - 1] - base)[group]
        prior = np.where(below, pmf[np.maximum(positions, 0), n_troughs], 0.0)
        for lo, hi in zip(starts, ends):
            trough_probs = prior[lo:hi].dot(beta_probs)
            deepest = int(np.argmin(heights[lo:hi]))
            not_under = np.count_nonzero(~below[lo + deepest, :])
            trough_probs[deepest] += no_trough_prob * below_sums[not_under]
            probs[period[lo:hi], first + frame[lo]] = trough_probs
    return probs


def _troughs(yin_frames: np.ndarray) -> np.ndarray:
    """Where each column of ``yin_frames`` has a local minimum (``librosa.util.localmin`` along
    axis 0; the first row counts where it lies below the second)."""
    import librosa

    is_trough = librosa.util.localmin(yin_frames, axis=0)
    is_trough[0] = yin_frames[0] < yin_frames[1]
    return is_trough


def _boltzmann_table(most: int, boltzmann_parameter: float) -> np.ndarray:
    """``table[k, n] = scipy.stats.boltzmann.pmf(k, boltzmann_parameter, n)`` for 0 <= k < n <=
    ``most`` (0 elsewhere): one scipy call for all troughs' priors."""
    import scipy.stats

    k, n = np.meshgrid(np.arange(most + 1), np.arange(most + 1), indexing="ij")
    valid = k < n
    table = np.zeros((most + 1, most + 1))
    table[valid] = scipy.stats.boltzmann.pmf(k[valid], boltzmann_parameter, n[valid])
    return table


def observation_probabilities(yin_probs: np.ndarray, shifts: np.ndarray, sr: int, min_period: int,
                              fmin: float, n_pitch_bins: int, n_bins_per_semitone: int
                              ) -> tuple[np.ndarray, np.ndarray]:
    """``(observation, voiced_prob)``: per state (``n_pitch_bins`` voiced pitch bins from ``fmin``
    Hz, then as many unvoiced) and frame, the probability of the frame's YIN troughs
    (``yin_probs``, periods from ``min_period`` samples, refined by ``shifts``), shape
    (1, 2 n_pitch_bins, frames); and per frame the probability it is voiced, shape (1, frames).
    librosa's computation."""
    yin_period, frame_index = np.nonzero(yin_probs)
    period_candidates = min_period + yin_period
    period_candidates = period_candidates + shifts[yin_period, frame_index]
    f0_candidates = sr / period_candidates
    bin_index = 12 * n_bins_per_semitone * np.log2(f0_candidates / fmin)
    bin_index = np.clip(np.round(bin_index), 0, n_pitch_bins).astype(int)
    observation = np.zeros((2 * n_pitch_bins, yin_probs.shape[1]))
    observation[bin_index, frame_index] = yin_probs[yin_period, frame_index]
    voiced_prob = np.clip(np.sum(observation[:n_pitch_bins, :], axis=0, keepdims=True), 0, 1)
    observation[n_pitch_bins:, :] = (1 - voiced_prob) / n_pitch_bins
    return observation[np.newaxis], voiced_prob


@lru_cache(maxsize=8)
def pyin_transition(n_pitch_bins: int, transition_width: int, switch_prob: float) -> np.ndarray:
    """pYIN's transition matrix over ``2 n_pitch_bins`` states (voiced bins, then unvoiced): a
    triangle of ``transition_width`` bins within each voicing, ``switch_prob`` of switching
    (librosa's ``transition_local`` and ``transition_loop``). Cached; read-only."""
    import librosa

    local = librosa.sequence.transition_local(n_pitch_bins, transition_width, window="triangle",
                                              wrap=False)
    switch = librosa.sequence.transition_loop(2, 1 - switch_prob)
    transition = np.kron(switch, local)
    transition.setflags(write=False)
    return transition


@lru_cache(maxsize=8)
def _pyin_band(n_pitch_bins: int, transition_width: int, switch_prob: float) -> Band:
    """:func:`viterbi_band` of :func:`pyin_transition` (for float64 probabilities), cached."""
    import librosa

    return viterbi_band(pyin_transition(n_pitch_bins, transition_width, switch_prob),
                        librosa.util.tiny(np.float64(1.0)))


def banded_viterbi(prob: np.ndarray, transition: np.ndarray, p_init: np.ndarray,
                   band: Band | None = None) -> np.ndarray:
    """The most likely state per frame (``librosa.sequence.viterbi(prob, transition,
    p_init=p_init)`` for ``prob`` of shape (1, states, frames) or (states, frames); uint16), in
    log probabilities floored at the smallest float as librosa does.

    For each state the maximum over the previous frame is taken over the states whose transition
    to it is nonzero (ties to the lowest state, as ``np.argmax`` over all states does). Any other
    state has the log of the floor as its transition, so it can win only where the best of
    those lies at or under the previous frame's highest value plus that log; there, and only
    there, all states are compared (:func:`_viterbi_kernel`). ``band`` is
    :func:`viterbi_band` of ``transition`` (built here if not given)."""
    import librosa

    lp = prob[0] if prob.ndim == 3 else prob
    epsilon = librosa.util.tiny(prob)
    if band is None or band.epsilon != epsilon:
        band = viterbi_band(transition, epsilon)
    log_prob = np.ascontiguousarray(np.log(lp + epsilon).T)  # frames x states
    log_p_init = np.log(p_init + epsilon)
    return _viterbi_kernel()(log_prob, band.log_trans, log_p_init, band.predecessors,
                             band.weights, band.counts, band.off_band)


@lru_cache(maxsize=1)
def _viterbi_kernel() -> Callable:
    """The compiled loop of :func:`banded_viterbi` (numba, cached on disk as librosa's kernels
    are; compiled on first use, not at import)."""
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(log_prob, log_trans, log_p_init, predecessors, weights, counts, off_band):
        n_steps, n_states = log_prob.shape
        value = np.empty((n_steps, n_states))
        ptr = np.zeros((n_steps, n_states), dtype=np.uint16)
        value[0] = log_prob[0] + log_p_init
        for t in range(1, n_steps):
            limit = value[t - 1].max() + off_band
            for j in range(n_states):
                best = -np.inf
                came_from = 0
                for w in range(counts[j]):
                    here = value[t - 1, predecessors[j, w]] + weights[j, w]
                    if here > best:
                        best = here
                        came_from = predecessors[j, w]
                if not best > limit:  # an off-band state may win: compare all, as librosa does
                    best = value[t - 1, 0] + log_trans[0, j]
                    came_from = 0
                    for k in range(1, n_states):
                        here = value[t - 1, k] + log_trans[k, j]
                        if here > best:
                            best = here
                            came_from = k
                ptr[t, j] = came_from
                value[t, j] = log_prob[t, j] + best
        state = np.zeros(n_steps, dtype=np.uint16)
        state[-1] = np.argmax(value[-1])
        for t in range(n_steps - 2, -1, -1):
            state[t] = ptr[t + 1, state[t + 1]]
        return state

    return kernel


class Band(NamedTuple):
    """A transition matrix read for :func:`banded_viterbi`."""

    epsilon: float
    """The floor added to every probability before its log (librosa's ``tiny`` of their type)."""
    log_trans: np.ndarray
    """``log(transition + epsilon)``, states x states."""
    predecessors: np.ndarray
    """For each state (row), the states with a nonzero transition to it, ascending (padded)."""
    weights: np.ndarray
    """The log transitions from those (padding: -inf)."""
    counts: np.ndarray
    """How many predecessors each state has."""
    off_band: float
    """The highest log transition outside the band (-inf if there is none)."""


def viterbi_band(transition: np.ndarray, epsilon: float) -> Band:
    """The :class:`Band` of ``transition`` (states x states, rows: from) for floor ``epsilon``."""
    log_trans = np.log(transition + epsilon)
    columns = [np.flatnonzero(transition[:, j] > 0) for j in range(transition.shape[1])]
    width = max(len(c) for c in columns)
    predecessors = np.zeros((len(columns), width), dtype=np.int64)
    weights = np.full((len(columns), width), -np.inf)
    counts = np.array([len(c) for c in columns], dtype=np.int64)
    for j, c in enumerate(columns):
        predecessors[j, :len(c)] = c
        weights[j, :len(c)] = log_trans[c, j]
    off_band = float(log_trans[transition == 0].max()) if (transition == 0).any() else -np.inf
    for a in (log_trans, predecessors, weights, counts):
        a.setflags(write=False)
    return Band(epsilon, log_trans, predecessors, weights, counts, off_band)
