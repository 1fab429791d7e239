"""The xylophone's audio model: modal synthesis of struck bars, calibrated on the real recordings.

Each bar rings as a few exponentially decaying partials (a uniform free-free bar: the recordings'
partials lie at 1 : 2.70 : 4.38 : 5.06 : 5.23 of the fundamental, measured by
``scripts/calibrate.py``). Partial ``k`` of an impact at speed ``v`` starts with amplitude

    a_k = gain * v * phi_k * H(f_k * tau(v)),    H(x) = 1 / (1 + (2 x)^2)

where ``tau(v)`` is the Hertz contact duration of mallet head and bar,

    tau = 2.87 * (m^2 / (R * E*^2 * v))^(1/5),

and ``H`` the envelope of the spectrum of the half-sine contact force: a faster strike is shorter
and therefore brighter. Partials decay at frequency-dependent rates ``sigma(f)`` (1/s, measured on
the recordings); a mallet resting on the bar adds ``rest_damping_per_s`` to every rate.

:class:`BarSynth` renders audio segment by segment as the simulation runs (the environment
rewards every 30 Hz step), and :func:`render` renders a whole take from excitations with the same
code, so that both paths give identical audio.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from musician.modal import subsample_onset

DATA_DIR = Path(__file__).parent / "data"
CALIBRATION_FILE = DATA_DIR / "calibration.json"

MALLET_HEAD_MASS_KG = 0.02
MALLET_HEAD_RADIUS_M = 0.0125
REFERENCE_SPEED_M_S = 2.6
"""The calibration's reference impact speed (``scripts/calibrate.py``)."""


@dataclass(frozen=True)
class ModalCalibration:
    """The calibrated modal model of the recorded bar (key B)."""

    fundamental_hz: float
    ratios: tuple[float, ...]
    """Partial frequencies over the fundamental."""
    decay_per_s: tuple[float, ...]
    """Amplitude decay rate sigma of each partial of the recorded bar (1/s)."""
    phi: tuple[float, ...]
    """Relative excitation of each partial (before the Hertz brightness factor)."""
    gain: float
    """Output amplitude per m/s of impact speed."""


@lru_cache(maxsize=1)
def load_calibration(path: str = str(CALIBRATION_FILE)) -> ModalCalibration:
    """The calibration written by ``scripts/calibrate.py`` (package data)."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    model = data["model"]
    return ModalCalibration(float(model["fundamental_hz"]), tuple(model["ratios"]),
                            tuple(model["decay_per_s"]), tuple(model["phi"]), float(model["gain"]))


def hertz_contact_s(speed_m_s: float, modulus_pa: float, mass_kg: float = MALLET_HEAD_MASS_KG,
                    radius_m: float = MALLET_HEAD_RADIUS_M) -> float:
    """Hertz contact duration (s) of a sphere of ``mass_kg`` and ``radius_m`` hitting a flat bar."""
    v = max(float(speed_m_s), 1e-3)
    return 2.87 * (mass_kg ** 2 / (radius_m * modulus_pa ** 2 * v)) ** 0.2


def brightness(freq_hz: np.ndarray, contact_s: float) -> np.ndarray:
    """Spectral envelope ``H(f tau)`` of a half-sine contact force of duration ``contact_s``."""
    x = np.asarray(freq_hz, float) * contact_s
    return 1.0 / (1.0 + (2.0 * x) ** 2)


class BarModes:
    """Frequencies, decay rates and excitation of the partials of every bar."""

    def __init__(self, notes: Sequence[int], tuning_a4_hz: float, modulus_pa: float,
                 calibration: ModalCalibration | None = None, gain_scale: float = 1.0) -> None:
        cal = calibration or load_calibration()
        self.calibration = cal
        self.notes = tuple(int(n) for n in notes)
        self.modulus_pa = float(modulus_pa)
        ratios = np.asarray(cal.ratios, float)
        f1 = np.array([tuning_a4_hz * 2.0 ** ((n - 69) / 12.0) for n in self.notes])
        self.freqs_hz = f1[:, None] * ratios[None, :]
        """(bars, partials) frequencies in Hz."""
        ref_f = cal.fundamental_hz * ratios
        log_f = np.log(ref_f)
        order = np.argsort(log_f)
        sigma = np.interp(np.log(self.freqs_hz), log_f[order], np.asarray(cal.decay_per_s)[order])
        self.decay_per_s = sigma
        """(bars, partials) amplitude decay rates in 1/s (interpolated in log frequency)."""
        self.phi = np.asarray(cal.phi, float)
        self.gain = cal.gain * float(gain_scale)
        """Output amplitude per m/s: the human-recording calibration's, times ``gain_scale``
        (the real robot's sound chain, ``strike_gain``)."""
        self.index = {n: i for i, n in enumerate(self.notes)}
        # every bar is as loud as the recorded one at the reference speed (summed partials)
        tau_ref = hertz_contact_s(REFERENCE_SPEED_M_S, self.modulus_pa)
        recorded = np.sum(self.phi * brightness(ref_f, tau_ref))
        self.bar_scale = np.array([recorded / np.sum(self.phi * brightness(f, tau_ref))
                                   for f in self.freqs_hz])

    def amplitudes(self, note: int, speed_m_s: float) -> np.ndarray:
        """Initial amplitude of each partial of bar ``note`` struck at ``speed_m_s``."""
        i = self.index[note]
        tau = hertz_contact_s(speed_m_s, self.modulus_pa)
        return (self.gain * self.bar_scale[i] * float(speed_m_s) * self.phi
                * brightness(self.freqs_hz[i], tau))


class BarSynth:
    """Incremental modal synthesis: call :meth:`advance` once per segment of simulated time.

    Impacts are ``(time_s, note, speed_m_s)``; rests are ``(note, start_s, end_s)`` intervals in
    which a mallet lies on the bar and damps it. Times are absolute seconds from the start of the
    take; each call renders ``[self.time_s, end_s)``.
    """

    def __init__(self, modes: BarModes, sample_rate: int, rest_damping_per_s: float,
                 subsample_onsets: bool = False) -> None:
        self.modes = modes
        self.sample_rate = int(sample_rate)
        self.rest_damping_per_s = float(rest_damping_per_s)
        self.subsample_onsets = bool(subsample_onsets)
        """Start each impact at its exact (continuous) time: its partials enter the first sample
        after it with the phase and decay they have run since (:func:`musician.modal.
        subsample_onset`). ``False``: zero phase on the nearest whole sample (before session 20),
        which makes each bar's sampled peak a fixed fraction of its true peak (B6 0.945, the other
        bars 0.970-0.997: B sounded 3-6 % softer than the others for the same strike)."""
        n_bars, n_partials = modes.freqs_hz.shape
        self.omega = 2.0 * np.pi * modes.freqs_hz / self.sample_rate
        self.sigma = modes.decay_per_s / self.sample_rate
        self.state = np.zeros((n_bars, n_partials), complex)
        self.active = np.zeros(n_bars, bool)
        self.sample = 0
        self._tables: dict[tuple[int, int], np.ndarray] = {}

    def reset(self) -> None:
        """Silence every bar and return to time 0."""
        self.state[:] = 0.0
        self.active[:] = False
        self.sample = 0

    @property
    def time_s(self) -> float:
        """Time of the next sample to render, in seconds."""
        return self.sample / self.sample_rate

    def _phase(self, bar: int, count: int, rests: Iterable[tuple[int, int]]) -> np.ndarray:
        """``P[k, n] = exp(-L_k[n] + i omega_k n)`` for n = 0..count, ``L`` the cumulative decay
        (the bar's own, plus ``rest_damping_per_s`` over the samples in ``rests``). Without a rest
        the table depends only on the bar and ``count`` and is computed once."""
        rests = list(rests)
        sigma = self.sigma[bar][:, None]
        omega = self.omega[bar][:, None]
        if not rests:
            key = (int(bar), int(count))
            table = self._tables.get(key)
            if table is None:
                k = np.arange(count + 1, dtype=float)[None, :]
                table = np.exp((-sigma + 1j * omega) * k)
                self._tables[key] = table
            return table
        decay = np.broadcast_to(sigma, (len(sigma), count)).copy()
        for a, b in rests:
            decay[:, a:b] += self.rest_damping_per_s / self.sample_rate
        log_decay = np.concatenate((np.zeros((len(sigma), 1)), np.cumsum(decay, axis=1)), axis=1)
        k = np.arange(count + 1, dtype=float)[None, :]
        return np.exp(-log_decay + 1j * omega * k)

    def _onset(self, time_s: float, n0: int, count: int) -> tuple[int, float]:
        """(first sample of the impact within the segment, its delay in samples)."""
        if not self.subsample_onsets:
            return max(0, min(count - 1, int(round(time_s * self.sample_rate)) - n0)), 0.0
        start, _ = subsample_onset(time_s, self.sample_rate, n0)
        start = max(0, min(count, start))
        return start, start + n0 - float(time_s) * self.sample_rate

    def advance(self, end_s: float, impacts: Iterable[tuple[float, int, float]] = (),
                rests: Iterable[tuple[int, float, float]] = ()) -> np.ndarray:
        """Render samples up to ``end_s``; ``impacts`` and ``rests`` are those that fall in it."""
        n0 = self.sample
        n1 = max(n0, int(round(end_s * self.sample_rate)))
        count = n1 - n0
        out = np.zeros(count)
        if count == 0:
            return out
        index = self.modes.index
        impact_list = [self._onset(t, n0, count) + (index[n], v) for t, n, v in impacts]
        for _, _, bar, _ in impact_list:
            self.active[bar] = True
        rest_by_bar: dict[int, list[tuple[int, int]]] = {}
        for note, start, end in rests:
            a = max(0, int(round(start * self.sample_rate)) - n0)
            b = min(count, int(round(end * self.sample_rate)) - n0)
            if b > a:
                rest_by_bar.setdefault(index[note], []).append((a, b))
        for bar in np.flatnonzero(self.active):
            phase = self._phase(bar, count, rest_by_bar.get(bar, ()))
            # the ringing partials: Im(state_k * P_k[n]); an impact at sample s adds
            # amp * exp(-(L[n] - L[s])) * sin(omega (n - s)) = Im(amp / P[s] * P[n]) for n >= s
            out += np.imag(self.state[bar] @ phase[:, :count])
            end_state = self.state[bar] * phase[:, count]
            for start, delay, b_index, speed in impact_list:
                if b_index != bar:
                    continue
                amp = self.modes.amplitudes(self.modes.notes[bar], speed)
                if delay:  # the partials have run `delay` samples since the impact
                    amp = amp * np.exp((-self.sigma[bar] + 1j * self.omega[bar]) * delay)
                coefficient = amp / phase[:, start]
                out[start:] += np.imag(coefficient @ phase[:, start:count])
                end_state = end_state + coefficient * phase[:, count]
            self.state[bar] = end_state
            if np.max(np.abs(self.state[bar])) < 1e-6:
                self.active[bar] = False
                self.state[bar] = 0.0
        self.sample = n1
        return out


def render(modes: BarModes, impacts: Sequence[tuple[float, int, float]],
           rests: Sequence[tuple[int, float, float]], duration_s: float, sample_rate: int,
           rest_damping_per_s: float, segment_s: float = 1.0 / 30.0,
           subsample_onsets: bool = False) -> np.ndarray:
    """Audio (float64) of a whole take, through :class:`BarSynth` segment by segment."""
    synth = BarSynth(modes, sample_rate, rest_damping_per_s, subsample_onsets)
    pieces = []
    n_segments = int(np.ceil(duration_s / segment_s - 1e-9))
    for i in range(n_segments):
        t0, t1 = i * segment_s, min(duration_s, (i + 1) * segment_s)
        seg_impacts = [imp for imp in impacts if t0 <= imp[0] < t1]
        seg_rests = [r for r in rests if r[1] < t1 and r[2] > t0]
        pieces.append(synth.advance(t1, seg_impacts, seg_rests))
    total = int(round(duration_s * sample_rate))
    y = np.concatenate(pieces) if pieces else np.zeros(0)
    return y[:total] if len(y) >= total else np.pad(y, (0, total - len(y)))


def noise(rng: np.random.Generator, n: int, level_db: float) -> np.ndarray:
    """White recording noise of RMS ``level_db`` dB re full scale."""
    if not np.isfinite(level_db):
        return np.zeros(n)
    return rng.standard_normal(n) * 10.0 ** (level_db / 20.0)
