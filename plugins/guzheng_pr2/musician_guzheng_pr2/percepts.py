"""Hearing plucks (IV-A): CQT onsets, the note of each onset, and its loudness in dBA.

* Constant-Q transform from D2 over 84 semitones (the Guzheng's D2-D6 plus two octaves of
  harmonics and more), hop 512 at 44.1 kHz (12 ms).
* Onsets: maxima of the spectral flux of the CQT in dB (bins floored just above the noise), at
  at least 150 ms apart, refined to the sample envelope.
* Note: CREPE's weights cannot be loaded offline, so each onset's note is the instrument note with
  the largest weighted CQT harmonic sum (partials 1-4) over the 60 ms after the onset. Plucks near
  the string ends, whose fundamental is weak, can be named an octave or a fifth too high, as the
  paper reports for CREPE.
* Loudness: peak CQT level of the fundamental, A-weighted, in dB above the A-weighted noise floor
  of the contact microphone (calibrated once from a silent recording).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musician import dsp
from musician.errors import AudioInputError
from musician.interfaces import PerceptExtractor
from musician.types import Audio, NoteEvent, midi_to_hz

from musician_guzheng_pr2.config import GuzhengConfig

D2_HZ = midi_to_hz(38)
"""Lowest CQT bin."""
INSTRUMENT_NOTES = (38, 40, 42, 45, 47, 50, 52, 54, 57, 59, 62, 64, 66, 69, 71, 74, 76, 78, 81, 83, 86)
"""The 21 strings' MIDI numbers."""
HARMONICS = ((0, 1.0), (12, 0.5), (19, 0.33), (24, 0.25))
"""(CQT bin offset in semitones, weight) of partials 1-4."""
FLUX_THRESHOLD_DB = 25.0
"""Smallest summed positive CQT flux (dB) of an onset."""
MIN_SEPARATION_S = 0.15
"""Onsets are flux maxima within this distance; the long low CQT filters rise late."""
RISE_DB = 9.0
"""Smallest rise (dB) of the second most rising CQT bin across an onset: ripples of a decaying note
do not count, a new note on top of a ringing one does."""


@dataclass(frozen=True)
class Onset:
    """One heard note onset."""

    time_s: float
    midi: int
    loudness_db: float
    """dBA above the noise floor."""
    confidence: float
    """Share of the winning note in the harmonic sums of all candidates."""


def cqt_magnitude(y: np.ndarray, sr: int, config: GuzhengConfig) -> np.ndarray:
    """|CQT| (bins x frames) from D2, ``config.cqt_bins`` semitones, hop ``config.hop_length``."""
    import librosa

    return np.abs(librosa.cqt(np.asarray(y, np.float32), sr=sr, hop_length=config.hop_length,
                              fmin=D2_HZ, n_bins=config.cqt_bins, bins_per_octave=12))


def a_weights_db(n_bins: int) -> np.ndarray:
    """A-weighting at each CQT bin's centre frequency."""
    return dsp.a_weighting_db(D2_HZ * 2.0 ** (np.arange(n_bins) / 12.0))


@dataclass
class NoiseFloor:
    """The microphone's noise: per-bin CQT level (dB) and the A-weighted reference (dBA)."""

    bin_db: np.ndarray
    reference_dba: float

    @classmethod
    def measure(cls, y: np.ndarray, sr: int, config: GuzhengConfig) -> "NoiseFloor":
        """From a recording without plucks."""
        C = cqt_magnitude(y, sr, config)
        # the median: a room event during the silent recording must not raise the floor
        bin_db = 20.0 * np.log10(np.median(C[:, 2:-2], axis=1) + 1e-12)
        reference = float(np.mean(bin_db + a_weights_db(len(bin_db))))
        return cls(bin_db, reference)

    def to_dict(self) -> dict:
        """Plain JSON values."""
        return {"bin_db": self.bin_db.tolist(), "reference_dba": self.reference_dba}

    @classmethod
    def from_dict(cls, data: dict) -> "NoiseFloor":
        """Inverse of :meth:`to_dict`."""
        return cls(np.asarray(data["bin_db"], float), float(data["reference_dba"]))


def analyse(y: np.ndarray, sr: int, config: GuzhengConfig, noise: NoiseFloor | None = None,
            notes: tuple[int, ...] = INSTRUMENT_NOTES) -> list[Onset]:
    """Onsets, notes and loudness of a recording."""
    C = cqt_magnitude(y, sr, config)
    n_bins, n_frames = C.shape
    Cdb = 20.0 * np.log10(C + 1e-12)
    if noise is None:
        floor = np.percentile(Cdb, 10, axis=1)
        noise = NoiseFloor(floor, float(np.mean(floor + a_weights_db(n_bins))))
    floored = np.maximum(Cdb, noise.bin_db[:, None] + 12.0)
    flux = np.r_[0.0, np.sum(np.maximum(0.0, np.diff(floored, axis=1)), axis=0)]
    hop = config.hop_length
    onsets: list[Onset] = []
    wait = max(1, int(round(MIN_SEPARATION_S * sr / hop)))
    candidates = [k - 38 for k in notes if 0 <= k - 38 < n_bins]
    weights = a_weights_db(n_bins)
    last = -10 * wait
    frame = 2
    edge = int(np.ceil(0.1 * sr / hop))  # the zero padding after the end makes edge artefacts
    while frame < n_frames - edge:
        lo, hi = max(0, frame - wait), min(n_frames, frame + wait + 1)
        after = floored[:, frame:frame + 3].max(axis=1)
        strong = np.maximum(floored[:, max(0, frame - 3):frame].min(axis=1), after.max() - 30.0)
        rise = np.sort(after - strong)[-2]
        if (flux[frame] >= FLUX_THRESHOLD_DB and flux[frame] == flux[lo:hi].max()
                and frame - last >= wait and rise >= RISE_DB):
            last = frame
            seg = C[:, frame:min(n_frames, frame + 6)]
            before = C[:, max(0, frame - 4):frame - 1].mean(axis=1)
            spectrum = np.maximum(0.0, seg.mean(axis=1) - before)  # the new note, not the ringing
            scores = np.array([sum(w * spectrum[k + off] for off, w in HARMONICS if k + off < n_bins)
                               for k in candidates])
            best = int(np.argmax(scores))
            k = candidates[best]
            level = 20.0 * np.log10(seg[k].max() + 1e-12) + weights[k]
            onsets.append(Onset(_refine(y, sr, frame * hop / sr, hop), k + 38,
                                float(level - noise.reference_dba),
                                float(scores[best] / (scores.sum() + 1e-12))))
        frame += 1
    # the long low-frequency CQT filters smear a loud onset backwards: drop such pre-echoes
    return [o for o in onsets if not any(0.0 < p.time_s - o.time_s < 0.3 and p.loudness_db - o.loudness_db > 25.0
                                         for p in onsets)]


def _refine(y: np.ndarray, sr: int, t_s: float, hop: int) -> float:
    """The onset time from the sample envelope near a CQT frame time."""
    a = max(0, int(t_s * sr) - 2 * hop)
    b = min(len(y), int(t_s * sr) + hop)
    if b - a < 64:
        return t_s
    env = np.abs(np.asarray(y[a:b], float))
    win = max(1, sr // 1000)
    env = np.convolve(env, np.ones(win) / win, mode="same")
    base = float(np.median(np.abs(y[max(0, a - 4 * hop):a]))) if a > 0 else float(env.min())
    peak = float(env.max())
    if peak <= 3.0 * base:
        return t_s
    idx = int(np.argmax(env >= base + 0.3 * (peak - base)))
    return (a + idx) / sr


def loudness_to_velocity(loudness_db: float) -> float:
    """A MIDI velocity for a loudness (dBA above the noise floor): 10 dB -> 1, 70 dB -> 127."""
    return float(np.clip(1.0 + (loudness_db - 10.0) * 126.0 / 60.0, 1.0, 127.0))


class GuzhengPercepts(PerceptExtractor):
    """Note events (onset, pitch, loudness in dBA above the noise floor) of Guzheng audio."""

    def __init__(self, config: GuzhengConfig, noise: NoiseFloor | None = None) -> None:
        self.config = config
        self.noise = noise

    def hears_target(self, audio: Audio) -> bool:
        """No: a target recording, of any instrument, is heard by the core's transcriber (these
        ears name only the guzheng's 21 strings); these ears hear the robot's own plucks."""
        return False

    def onsets(self, audio: Audio) -> list[Onset]:
        """Every onset in ``audio``."""
        return analyse(audio.samples, audio.sample_rate, self.config, self.noise)

    def extract(self, audio: Audio) -> list[NoteEvent]:
        """Note events heard in ``audio``; AudioInputError for empty or silent audio."""
        if len(audio.samples) == 0:
            raise AudioInputError("the audio is empty (0 samples)", hint="give a recording of plucks")
        if dsp.is_silent(audio.samples, -80.0):
            raise AudioInputError("the audio is silent (peak below -80 dBFS)",
                                  hint="give a recording of plucks")
        events = []
        for o in self.onsets(audio):
            events.append(NoteEvent(o.time_s, o.midi, loudness_to_velocity(o.loudness_db), 0.0,
                                    None, o.loudness_db))
        return events
