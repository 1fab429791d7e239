"""A modal sound model for struck and plucked objects: a sum of exponentially decaying partials.

An object (a membrane, a bar, a glass, a string) rings at its partials: frequencies
``f_k = ratio_k * f0`` with amplitudes ``weight_k`` and 1/e decay times ``decay_k`` (s). A plugin
parameterises the object (:class:`ModalModel`); :func:`modal_sound` renders excitations through it.

One excitation of strength ``s`` (the instrument's unit, e.g. impact velocity in m/s) gives::

    a       = (s / full_scale_strength) ** velocity_exponent
    x(t)    = a * sum_k weight_k * a ** (brightness * (ratio_k - 1)) * sin(2 pi f_k t) * exp(-t / decay_k)
              + a * click_level * noise(t) * exp(-t / click_s)

``brightness`` > 0 makes a harder strike brighter (the upper partials grow faster than the
fundamental); 0 keeps the spectrum the same at every strength. The click is the contact's noise
burst, drawn from the generator the caller gives, so a seed fixes the audio. Each excitation rings
for ``ring_decays`` times its longest decay time (or to the end of the audio).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from musician.types import DEFAULT_SAMPLE_RATE, Audio, Excitation


@dataclass(frozen=True)
class ModalModel:
    """The partials of one sounding object and how a strike excites them.

    Attributes
    ----------
    fundamental_hz:
        ``f0``, Hz.
    ratios:
        Partial frequencies over ``f0`` (1.0 first for a pitched object).
    weights:
        Amplitude of each partial at full scale (linear, full scale = 1).
    decays_s:
        1/e decay time of each partial, in seconds.
    full_scale_strength:
        The excitation strength that gives amplitude 1 (instrument's unit).
    velocity_exponent:
        Amplitude grows as ``(s / full_scale_strength) ** velocity_exponent``.
    brightness:
        How much faster the upper partials grow with strength (0: the same spectrum always).
    click_level:
        Amplitude of the contact's noise burst relative to the partials (0: none).
    click_s:
        1/e decay time of the noise burst, in seconds.
    ring_decays:
        How many longest decay times each excitation is rendered for.
    """

    fundamental_hz: float
    ratios: Sequence[float]
    weights: Sequence[float]
    decays_s: Sequence[float]
    full_scale_strength: float = 1.0
    velocity_exponent: float = 1.0
    brightness: float = 0.0
    click_level: float = 0.0
    click_s: float = 0.002
    ring_decays: float = 5.0

    def __post_init__(self) -> None:
        n = len(self.ratios)
        if n == 0 or len(self.weights) != n or len(self.decays_s) != n:
            raise ValueError("ratios, weights and decays_s must be non-empty and of equal length")
        if self.fundamental_hz <= 0 or min(self.decays_s) <= 0 or self.full_scale_strength <= 0:
            raise ValueError("fundamental_hz, decays_s and full_scale_strength must be positive")

    @classmethod
    def scaled_decays(cls, fundamental_hz: float, ratios: Sequence[float], weights: Sequence[float],
                      fundamental_decay_s: float, **kwargs: float) -> "ModalModel":
        """A model whose partial ``k`` decays in ``fundamental_decay_s / ratio_k`` (higher partials
        die sooner, as in most struck objects)."""
        decays = [fundamental_decay_s / r for r in ratios]
        return cls(fundamental_hz, tuple(ratios), tuple(weights), tuple(decays), **kwargs)

    def amplitude(self, strength: float) -> float:
        """Overall linear amplitude of an excitation of ``strength``."""
        return (max(float(strength), 0.0) / self.full_scale_strength) ** self.velocity_exponent

    def strike(self, strength: float, n_samples: int, sample_rate: int,
               rng: np.random.Generator) -> np.ndarray:
        """``n_samples`` samples (float64) of one excitation of ``strength`` starting at sample 0."""
        t = np.arange(n_samples) / sample_rate
        ratios = np.asarray(self.ratios, float)[:, None]
        decays = np.asarray(self.decays_s, float)[:, None]
        a = self.amplitude(strength)
        weights = np.asarray(self.weights, float)
        if self.brightness:
            weights = weights * max(a, 1e-12) ** (self.brightness * (np.asarray(self.ratios) - 1.0))
        partials = np.sin(2 * np.pi * self.fundamental_hz * ratios * t) * np.exp(-t / decays)
        out = weights @ partials
        if self.click_level:
            out = out + rng.standard_normal(n_samples) * np.exp(-t / self.click_s) * self.click_level
        return a * out

    @property
    def ring_s(self) -> float:
        """How long one excitation is rendered, in seconds."""
        return self.ring_decays * max(self.decays_s)


def subsample_onset(time_s: float, sample_rate: int, first_sample: int = 0) -> tuple[int, float]:
    """Where an onset at ``time_s`` (s, continuous) falls on the sample grid.

    Returns ``(start, delay)``: ``start`` the index (counted from ``first_sample``) of the first
    sample at or after the onset, and ``delay`` = ``start + first_sample - time_s * sample_rate``
    in samples, in [0, 1). A partial ``exp((-sigma + i omega) n)`` started at the onset has at
    sample ``start`` already run ``delay`` samples: a synthesiser that multiplies its initial
    state by ``exp((-sigma + i omega) delay)`` samples the continuous sound exactly, rather than
    one started at zero phase on a whole sample (whose sampled peak depends on the partials'
    frequencies: a bias between objects of different pitch).
    """
    position = float(time_s) * int(sample_rate) - int(first_sample)
    start = int(np.ceil(position - 1e-9))
    return start, float(max(0.0, start - position))


def modal_sound(excitations: Sequence[Excitation], duration_s: float, rng: np.random.Generator,
                model: ModalModel | Callable[[Excitation], ModalModel],
                sample_rate: int = DEFAULT_SAMPLE_RATE) -> Audio:
    """``duration_s`` seconds of audio of ``excitations`` (float32 mono at ``sample_rate`` Hz).

    ``model`` is one :class:`ModalModel` for every excitation, or a function choosing one per
    excitation (e.g. by its ``element``, the MIDI note of the glass or bar struck). Excitations
    are rendered in the order given, each drawing its click noise from ``rng``.
    """
    out = np.zeros(int(round(duration_s * sample_rate)), np.float64)
    for e in excitations:
        m = model if isinstance(model, ModalModel) else model(e)
        start = int(round(e.time_s * sample_rate))
        n = min(len(out) - start, int(m.ring_s * sample_rate))
        if n <= 0 or start < 0:
            continue
        out[start:start + n] += m.strike(e.strength, n, sample_rate, rng)
    return Audio(out.astype(np.float32), sample_rate)
