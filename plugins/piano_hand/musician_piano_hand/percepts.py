"""Hearing: spectrogram, short-time energy, onsets and 200 ms percepts (paper 000, Eq. 8-11, Fig. 5).

* ``S = |STFT(x)|^2`` (Eq. 8-9, :func:`musician.dsp.stft_power`) and the short-time energy
  ``E(t) = integral S df`` between ``fmin_hz`` and ``fmax_hz`` (Eq. 10,
  :func:`musician.dsp.short_time_energy`).
* Onsets (Eq. 11, :func:`musician.dsp.pick_peaks`): ``onset_method = "energy"`` picks the peaks of
  E(t) in dB as the paper does. The default ``"flux"`` picks the peaks of the positive change of the
  log-compressed spectrogram (the energy of *new* sound), which still finds a soft note struck while
  a loud one rings, as happens in a legato melody on a real piano.
* A percept is the ``percept_s`` (200 ms) of spectrogram after an onset, band-limited to
  ``fmin_hz``..``fmax_hz`` and pooled into ``bands_per_semitone`` log-frequency bands, in dB. Two
  normalisations (both "divide by the maximum absolute value", on the log scale):
  :meth:`note_features` relative to the percept's own maximum (loudness-free, for the note CNN) and
  :func:`intensity_input` relative to the loudest percept of the recording (for the intensity
  MLP).

The extractor also holds what the learner learnt from babbling (the networks, each class's pitch,
the intensity of each class); until then :meth:`HandListener.extract` raises PluginError.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from musician import dsp, dsp_blocks
from musician.errors import AudioInputError, PluginError
from musician.interfaces import PerceptExtractor
from musician.threads import single_threaded_blas
from musician.types import Audio, NoteEvent, hz_to_midi, midi_to_hz

from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.percept_sizes import (HOP_PERCEPT, PITCH_FRAME, percept_frames,
                                              pitch_segment_s)

N_FFT_PERCEPT = 4096
"""STFT length of the percept spectrogram (10.8 Hz bins: a semitone at C3 is 7.8 Hz wide)."""

BRIGHTNESS_EDGES_HZ = (100.0, 400.0, 800.0, 1600.0, 3200.0, 6400.0, 16000.0)
"""Edges of the octave bands whose shares of a note's attack describe its brightness."""
BRIGHTNESS_S = 0.1
"""Length of the attack whose spectrum gives a note's brightness (s)."""
BRIGHTNESS_LEAD_S = 0.04
"""What rang this long before the onset is subtracted from the attack's spectrum (s)."""
BRIGHTNESS_FLOOR = 1e-6
"""An octave's share is floored at -60 dB. (Tried on the development set: -40 dB and a
four-frame mean of the ringing gave a mean intensity accuracy of 0.653 instead of 0.711.)"""

INTENSITY_VELOCITY = (40.0, 61.0, 86.0, 112.0)
"""Nominal MIDI velocity written for each heard intensity level (centres of the evaluator's bins)."""


@dataclass
class Spectra:
    """Everything hearing computes from one recording."""

    energy: np.ndarray
    """E(t) (Eq. 10), linear power."""
    energy_times_s: np.ndarray
    novelty: np.ndarray
    """Positive log-spectral change per frame (onset strength)."""
    onsets_s: np.ndarray
    bands_db: np.ndarray
    """Log-frequency band levels in dB (bands x frames) of the percept spectrogram."""
    band_times_s: np.ndarray
    octaves: np.ndarray | None = None
    """Power in each octave band of ``BRIGHTNESS_EDGES_HZ`` (6 x frames, at ``energy_times_s``)."""
    weak: np.ndarray | None = None
    """Which of ``onsets_s`` only the weak-onset rule found (:func:`_rising_weak_peaks`; a bool
    mask; ``None``: none): too weak for the flux threshold, they are heard on the scale the
    clearly struck notes set and do not set it (``learner.PerceptModels.hear``)."""


def band_matrix(freqs_hz: np.ndarray, config: PianoHandConfig) -> tuple[np.ndarray, np.ndarray]:
    """Triangular log-frequency filterbank (bands x bins) and its centre frequencies in Hz."""
    lo, hi = hz_to_midi(config.fmin_hz), hz_to_midi(config.fmax_hz)
    step = 1.0 / config.bands_per_semitone
    centres = np.arange(lo, hi + 1e-9, step)
    fm = np.array([hz_to_midi(max(f, 1e-3)) for f in freqs_hz])
    weights = np.maximum(0.0, 1.0 - np.abs(fm[None, :] - centres[:, None]) / step)
    # bins wider than a band fall between centres: give each band at least its nearest bin
    nearest = np.argmin(np.abs(fm[None, :] - centres[:, None]), axis=1)
    weights[np.arange(len(centres)), nearest] = np.maximum(weights[np.arange(len(centres)), nearest], 1.0)
    return weights.astype(np.float32), np.array([midi_to_hz(c) for c in centres])


def power_and_energy(audio: Audio, config: PianoHandConfig) -> tuple[np.ndarray, np.ndarray,
                                                                       np.ndarray, np.ndarray]:
    """``(S, frame times s, bin frequencies Hz, E(t))``: the power spectrogram and the short-time
    energy in ``fmin_hz``..``fmax_hz`` (Eq. 8-10)."""
    S, times, freqs = dsp.stft_power(audio.samples, audio.sample_rate, n_fft=config.n_fft,
                                     hop_length=config.hop_length)
    return S, times, freqs, dsp.short_time_energy(S, freqs, config.fmin_hz, config.fmax_hz)


def analyse(audio: Audio, config: PianoHandConfig) -> Spectra:
    """Spectrograms, E(t), onset strength and onsets of a recording.

    Both spectrograms are reduced a block of frames at a time (:mod:`musician.dsp_blocks`: the
    same numbers as the whole-recording :func:`power_and_energy` and
    :func:`musician.dsp.stft_power`, without holding two minutes of spectrogram at once). BLAS
    is limited to one thread first, for the rest of the process (:func:`import_hearing`,
    :func:`musician.threads.single_threaded_blas`)."""
    import_hearing()
    y, sr = audio.samples, audio.sample_rate
    times, freqs, energy, flux_band, octaves = _reduced_spectrogram(y, sr, config)
    log_s = np.log10(1.0 + flux_band / (np.max(flux_band) * 1e-5 + 1e-20))
    novelty = np.concatenate(([0.0], np.maximum(0.0, np.diff(log_s, axis=1)).sum(axis=0)))
    if config.onset_method == "energy":
        e_db = 10.0 * np.log10(energy + 1e-20)
        onsets = dsp.pick_peaks(e_db, times, config.onset_min_separation_s,
                                threshold=float(e_db.max()) + config.onset_threshold_db,
                                prominence=config.onset_prominence_db)
        weak = None
    else:
        onsets, weak = _flux_onsets(novelty, energy, times, config, flux_band)
    bands_db, ptimes = _band_levels_db(y, sr, config)
    return Spectra(energy, times, novelty, onsets, bands_db.astype(np.float32), ptimes, octaves,
                   weak)


def import_hearing() -> None:
    """Import what :func:`analyse` uses (librosa's STFT and the utilities it loads on its first
    call, its frame axes, scipy's filters: 1.5-2 CPU s in a fresh process), so that a process
    forked afterwards to hear a recording has them; and limits BLAS to one thread
    (:func:`musician.threads.single_threaded_blas`), the libraries they load included."""
    import librosa
    import librosa.util.utils  # noqa: F401  (what stft calls: its numba functions, 0.3-0.5 CPU s)
    from scipy.ndimage import median_filter  # noqa: F401
    from scipy.signal import find_peaks  # noqa: F401

    for name in ("stft", "frames_to_time", "fft_frequencies"):  # librosa loads these lazily
        getattr(librosa, name)
    single_threaded_blas()


def prepare_hearing(audio: Audio | None, config: PianoHandConfig) -> Spectra | None:
    """:func:`import_hearing`, then ``analyse(audio, config)`` (None without ``audio``, or for a
    silent or empty one, which :meth:`HandListener.extract` refuses): what a process that will
    hear can do before it has the babbling
    (:meth:`musician_piano_hand.learner.PlayByEar.explore`)."""
    import_hearing()
    if audio is None or len(audio.samples) == 0 or dsp.is_silent(audio.samples):
        return None
    return analyse(audio, config)


def _frame_axes(n_samples: int, sr: int, n_fft: int, hop: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame times (s) and bin frequencies (Hz) of :func:`musician.dsp.stft_power`."""
    import librosa

    n = dsp_blocks.n_stft_frames(n_samples, hop)
    return (librosa.frames_to_time(np.arange(n), sr=sr, hop_length=hop),
            librosa.fft_frequencies(sr=sr, n_fft=n_fft))


def _reduced_spectrogram(y: np.ndarray, sr: int, config: PianoHandConfig) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What hearing needs of ``S`` (``n_fft``/``hop_length``): frame times (s), bin frequencies
    (Hz), E(t) (Eq. 10), the flux band's rows (``fmin_hz``..``flux_fmax_hz``) and the power of
    each octave band of ``BRIGHTNESS_EDGES_HZ`` (6 x frames)."""
    times, freqs = _frame_axes(len(y), sr, config.n_fft, config.hop_length)
    band = (freqs >= config.fmin_hz) & (freqs <= config.flux_fmax_hz)
    octave_rows = [(freqs >= lo) & (freqs < hi) for lo, hi in
                   zip(BRIGHTNESS_EDGES_HZ[:-1], BRIGHTNESS_EDGES_HZ[1:])]
    energy, flux, octaves = [], [], []
    for _, S in dsp_blocks.stft_power_blocks(y, config.n_fft, config.hop_length):
        energy.append(dsp.short_time_energy(S, freqs, config.fmin_hz, config.fmax_hz))
        flux.append(S[band])
        octaves.append(np.stack([S[rows].sum(axis=0) for rows in octave_rows]))
    return (times, freqs, np.concatenate(energy), np.concatenate(flux, axis=1),
            np.concatenate(octaves, axis=1))


def _band_levels_db(y: np.ndarray, sr: int, config: PianoHandConfig) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """Log-frequency band levels (dB, bands x frames) of the percept spectrogram and its frame
    times (s). Only the bins up to the filterbank's last non-zero weight are kept (the bins above
    add exact zeros at the end of each band's sum: the same numbers as ``W @ P``)."""
    ptimes, pfreqs = _frame_axes(len(y), sr, N_FFT_PERCEPT, HOP_PERCEPT)
    W, _ = band_matrix(pfreqs, config)
    used = int(np.flatnonzero(W.any(axis=0))[-1]) + 1
    P = np.concatenate([block[:used] for _, block in
                        dsp_blocks.stft_power_blocks(y, N_FFT_PERCEPT, HOP_PERCEPT)], axis=1)
    return 10.0 * np.log10(W[:, :used] @ P + 1e-12), ptimes


def brightness_features(spectra: Spectra, onsets_s: np.ndarray) -> np.ndarray:
    """The timbre of each note's attack, whatever the recording's gain: the share (dB) of each
    octave band in the power that is new in the ``BRIGHTNESS_S`` after the onset (the spectrum
    ``BRIGHTNESS_LEAD_S`` before it subtracted), floored at ``BRIGHTNESS_FLOOR``: (n, 6). A
    harder blow is brighter."""
    attack = attack_power(spectra, onsets_s)
    out = np.zeros(attack.shape, np.float32)
    for i, new in enumerate(attack):
        total = max(float(np.maximum(new, 0.0).sum()), 1e-30)
        out[i] = 10.0 * np.log10(np.maximum(new, BRIGHTNESS_FLOOR * total) / total)
    return out


def attack_power(spectra: Spectra, onsets_s: np.ndarray) -> np.ndarray:
    """The power (linear, the units of ``spectra.octaves``) of each octave band that is new in
    the ``BRIGHTNESS_S`` after each onset: the band's mean over the attack less its power
    ``BRIGHTNESS_LEAD_S`` before the onset (what was still ringing): (n, 6). Negative where the
    attack adds less than what rang before it."""
    P, times = spectra.octaves, spectra.energy_times_s
    out = np.zeros((len(onsets_s), P.shape[0]), P.dtype)
    width = max(1, int(round(BRIGHTNESS_S / float(times[1] - times[0]))))
    for i, t in enumerate(onsets_s):
        start = int(np.searchsorted(times, t - 1e-9))
        before = int(np.searchsorted(times, t - BRIGHTNESS_LEAD_S))
        out[i] = P[:, start:start + width].mean(axis=1) - (P[:, before] if before < start else 0.0)
    return out


NOISE_FLOOR_PERCENTILE = 10.0
"""Percentile of a recording's frames' power (the octave bands of ``BRIGHTNESS_EDGES_HZ``
summed) that :func:`attack_snr_db` takes as its noise floor: the quietest tenth of the frames,
the pauses between notes and phrases (room noise, hiss) rather than any note's ringing."""


ROOM_FLOOR_DB = -78.4
"""A recording whose quiet frames (the ``NOISE_FLOOR_PERCENTILE``-th percentile of its frames'
power) stand less than this far (dB) below its loud frames (``LOUD_FRAME_PERCENTILE``) while
ringing (:func:`reverberant`) is taken to be heard in a room. On the development renders a 1 s
room puts them at -63.5..-77.6 dB, the dry cases at -79.2 dB or lower (issue 14, session 18,
third round; a constant chosen there, the gap's middle). Not specific: the two-octave development
target ``dev_c3c5`` (the renders' usual short room, 0.4 s RT60 at -20 dB wet, which the all-soft,
all-loud and random cases also have) sits at -74.0 dB: only ``room_detector = "floor"`` uses this rule;
the default ``"decay"`` rule (:data:`ROOM_DECAY_DB_S`) does not flag it."""

LOUD_FRAME_PERCENTILE = 95.0
"""Percentile of a recording's frames' power taken as its loud frames (:func:`quiet_floor`)."""


def quiet_floor(spectra: Spectra) -> tuple[float, float]:
    """``(floor_db, tilt_db)``: how far the recording's quiet frames (the
    ``NOISE_FLOOR_PERCENTILE``-th percentile of its frames' power, the octave bands of
    ``BRIGHTNESS_EDGES_HZ`` summed) lie below its loud frames (``LOUD_FRAME_PERCENTILE``-th; dB,
    whatever the gain), and the slope (dB per octave band) of those quiet frames' mean octave
    spectrum: white noise rises (about +3 dB per octave), ringing strings fall."""
    power = spectra.octaves.sum(axis=0)
    e_db = 10.0 * np.log10(np.maximum(power, 1e-30))
    quiet_db = float(np.percentile(e_db, NOISE_FLOOR_PERCENTILE))
    floor_db = quiet_db - float(np.percentile(e_db, LOUD_FRAME_PERCENTILE))
    quiet = e_db <= quiet_db
    spectrum = 10.0 * np.log10(np.maximum(spectra.octaves[:, quiet].mean(axis=1), 1e-30))
    tilt_db = float(np.polyfit(np.arange(len(spectrum)), spectrum, 1)[0])
    return floor_db, tilt_db


ROOM_SILENCE_S = 1.0
"""An onset followed by at least this long (s) without another opens a silence in which
:func:`silence_decays` measures how the sound dies away."""
ROOM_SPAN_DB = 30.0
"""The fall (dB) over which a silence's decay rate is measured (:func:`silence_decays`)."""
ROOM_BELOW_PEAK_DB = 6.0
"""A silence's decay is measured only from this far (dB) under its note's peak on."""
ROOM_FLOOR_MARGIN_DB = 6.0
"""...and only down to this far (dB) above the recording's noise floor (the
``NOISE_FLOOR_PERCENTILE``-th percentile of its frames), so that hiss does not slow it."""
ROOM_PEAK_S = 0.3
"""A silence's peak is looked for this long (s) after its onset."""
ROOM_MIN_SILENCES = 3
"""At least this many measured silences before a recording is taken to be heard in a room."""
ROOM_DECAY_DB_S = 75.0
"""A recording none of whose measured silences dies away faster than this (dB/s) is heard in a
room (:func:`reverberant`): a room's tail cannot fall faster than 60 / RT60 dB/s once the
instrument's own sound is gone, so this is a reverberation time of 0.8 s. A dry piano's damper
falls faster (the renders' 0.12 s damper with the samples' own decay: 80-95 dB/s on the
development sets; a real piano's damper faster still); a 1 s room's tail at 60-66 dB/s (issue 14,
session 19; chosen on the development sets, between the two)."""


def silence_decays(spectra: Spectra) -> np.ndarray:
    """How fast (dB/s) the sound dies away in each silence of the recording (an onset followed
    by ``ROOM_SILENCE_S`` without another): the fastest fall by ``ROOM_SPAN_DB`` of the running
    minimum of its energy (the octave bands of ``BRIGHTNESS_EDGES_HZ`` summed, dB) from
    ``ROOM_BELOW_PEAK_DB`` under its peak down to ``ROOM_FLOOR_MARGIN_DB`` above the recording's
    noise floor; silences with no such fall (too short, too noisy) are left out. A dry note's
    damper shows its own rate; in a room the slowest of the damper and the room's tail."""
    if spectra.octaves is None or spectra.octaves.shape[1] < 2 or len(spectra.onsets_s) == 0:
        return np.zeros(0)
    times = spectra.energy_times_s
    e_db = 10.0 * np.log10(np.maximum(spectra.octaves.sum(axis=0), 1e-30))
    lowest = float(np.percentile(e_db, NOISE_FLOOR_PERCENTILE)) + ROOM_FLOOR_MARGIN_DB
    frame_s = float(times[1] - times[0])
    ends = np.append(spectra.onsets_s[1:], times[-1])
    rates = []
    for start_s, end_s in zip(spectra.onsets_s, ends):
        if end_s - start_s < ROOM_SILENCE_S:
            continue
        a, b = np.searchsorted(times, [start_s, end_s])
        seg = e_db[a:b]
        if len(seg) < 2:
            continue
        peak = int(np.argmax(seg[:max(1, int(round(ROOM_PEAK_S / frame_s)))]))
        fall = np.minimum.accumulate(seg[peak:])
        first = np.flatnonzero(fall <= fall[0] - ROOM_BELOW_PEAK_DB)
        first = first[fall[first] - ROOM_SPAN_DB >= lowest]
        if len(first) == 0:
            continue
        # frames until the running minimum (non-increasing) lies ROOM_SPAN_DB under each start
        reach = np.searchsorted(-fall, -(fall[first] - ROOM_SPAN_DB), side="left")
        ok = reach < len(fall)
        if not ok.any():
            continue
        frames = np.maximum(reach[ok] - first[ok], 1)
        rates.append(ROOM_SPAN_DB / (float(frames.min()) * frame_s))
    return np.asarray(rates, float)


def reverberant(spectra: Spectra, rule: str = "decay",
                decay_db_s: float = ROOM_DECAY_DB_S) -> bool:
    """Whether the recording sounds heard in a room. ``rule = "decay"`` (the default): at least
    ``ROOM_MIN_SILENCES`` of its silences were measured and none dies away faster than
    ``decay_db_s`` (dB/s; default ``ROOM_DECAY_DB_S``; :func:`silence_decays`). ``"floor"`` (session 18's rule): its quiet
    frames ring (their octave spectrum falls with frequency, unlike hiss) less than
    ``ROOM_FLOOR_DB`` below its loud frames (:func:`quiet_floor`); that rule also flags a dry
    recording whose notes are dense enough."""
    if spectra.octaves is None or spectra.octaves.shape[1] < 2:
        return False
    if rule == "decay":
        rates = silence_decays(spectra)
        return len(rates) >= ROOM_MIN_SILENCES and float(rates.max()) < decay_db_s
    if rule != "floor":
        raise ValueError(f"unknown room rule {rule!r}; rules: decay, floor")
    floor_db, tilt_db = quiet_floor(spectra)
    return floor_db > ROOM_FLOOR_DB and tilt_db < 0.0


def attack_snr_db(spectra: Spectra, onsets_s: np.ndarray) -> np.ndarray:
    """How far each note's attack stands above the recording's noise floor (dB, whatever the
    gain): the power new in its attack (:func:`attack_power`, all octave bands summed) over the
    ``NOISE_FLOOR_PERCENTILE``-th percentile of the recording's frames' power in the same bands.
    ``-inf`` where the attack adds no power (what still rang before it masks it, not noise)."""
    new = attack_power(spectra, onsets_s).sum(axis=1)
    floor = max(float(np.percentile(spectra.octaves.sum(axis=0), NOISE_FLOOR_PERCENTILE)), 1e-30)
    with np.errstate(divide="ignore"):
        return np.where(new > 0.0, 10.0 * np.log10(np.maximum(new, 1e-300) / floor), -np.inf)


def _flux_onsets(novelty: np.ndarray, energy: np.ndarray, times: np.ndarray,
                 config: PianoHandConfig, flux_band: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray | None]:
    """``(onsets s, weak)``: peaks of the onset strength that stand out of its running median,
    in loud enough frames; with the flux band's power (bins x frames) and ``weak_onset_bins`` >
    0, also the weaker peaks at which a new note rises (:func:`_rising_weak_peaks`: a soft note
    struck while louder ones ring), ``weak`` marking those (a bool mask over the onsets; None
    without the rule)."""
    rule = flux_band is not None and config.weak_onset_bins > 0
    from scipy.ndimage import median_filter

    frame_s = float(times[1] - times[0]) if len(times) > 1 else 1.0
    smooth = np.convolve(novelty, np.ones(3) / 3.0, mode="same")
    baseline = median_filter(smooth, size=max(3, int(round(0.5 / frame_s))), mode="nearest")
    strength = smooth - baseline
    if strength.max() <= 0:
        return np.zeros(0), (np.zeros(0, bool) if rule else None)
    peaks = dsp.pick_peaks(strength, times, config.onset_min_separation_s,
                           threshold=config.flux_threshold * float(strength.max()))
    e_db = 10.0 * np.log10(energy + 1e-20)
    loud = e_db >= e_db.max() + config.onset_threshold_db
    frames = np.clip(np.searchsorted(times, peaks), 0, len(times) - 1)
    # a note's energy peaks within a few frames of its onset
    win = max(1, int(round(0.03 / frame_s)))
    keep = [loud[max(0, f - 1):f + win].any() for f in frames]
    onsets = peaks[np.asarray(keep, bool)] if len(peaks) else peaks
    if not rule:
        return onsets, None
    found = _rising_weak_peaks(strength, flux_band, times, onsets, config)
    every = np.sort(np.concatenate([onsets, found]))
    return every, np.isin(every, found)


FLUX_FLOOR = 1e-5
"""The flux's log compression floor, relative to the recording's loudest flux-band bin (-50 dB)."""


def _rising_weak_peaks(strength: np.ndarray, flux_band: np.ndarray, times: np.ndarray,
                       onsets_s: np.ndarray, config: PianoHandConfig) -> np.ndarray:
    """Times (s) of the onset-strength peaks that ``onsets_s`` lacks (none within
    ``onset_min_separation_s`` of one) at which at least ``weak_onset_bins`` bins of the flux
    band, each above ``FLUX_FLOOR`` of its loudest bin, rise ``weak_onset_rise_db`` from the 3
    frames before the peak to the 3 after: a new note (fundamental and partials) too soft for
    ``flux_threshold`` or the energy gate. One bin rising alone is a room's tail or noise."""
    peaks = dsp.pick_peaks(strength, times, config.onset_min_separation_s, threshold=0.0)
    level_db = 10.0 * np.log10(flux_band + 1e-30)
    floor_db = float(level_db.max()) + 10.0 * np.log10(FLUX_FLOOR)
    out = []
    for t in peaks:
        f = int(np.searchsorted(times, t))
        if f < 3 or f + 4 > len(times) or \
                (len(onsets_s) and np.min(np.abs(onsets_s - t)) < config.onset_min_separation_s):
            continue
        after = level_db[:, f + 1:f + 4].mean(axis=1)
        rise = after - level_db[:, f - 3:f].mean(axis=1)
        if int(np.sum((after >= floor_db) & (rise >= config.weak_onset_rise_db))) >= config.weak_onset_bins:
            out.append(t)
    return np.asarray(out, float)


def percept_windows(spectra: Spectra, onsets_s: np.ndarray, config: PianoHandConfig,
                    subtract_background: bool = False) -> np.ndarray:
    """Band levels (dB) of ``percept_s`` after each onset: (n, bands, frames).

    With ``subtract_background`` (used for intensity) what was still ringing is removed first: the power of each band
    in two frames before the onset (``background_lead_s`` earlier and 35 ms before that) gives its
    exponential decay, which is extrapolated over the percept and subtracted, so that a percept
    holds the *new* note. The decay is taken at least ``background_min_decay_db_per_s`` (a note
    still held before the onset is usually damped just before a key is struck again).
    """
    frame_s = float(spectra.band_times_s[1] - spectra.band_times_s[0])
    n_frames = percept_frames(config.percept_s, frame_s)
    lead = max(1, int(round(config.background_lead_s / frame_s)))
    gap = max(1, int(round(0.035 / frame_s)))
    floor = float(spectra.bands_db.max()) - 160.0
    out = np.full((len(onsets_s), spectra.bands_db.shape[0], n_frames), floor, np.float32)
    steps = (lead + np.arange(n_frames))[None, :] / gap
    for i, t in enumerate(onsets_s):
        start = int(np.searchsorted(spectra.band_times_s, t - 1e-9))
        chunk = spectra.bands_db[:, start:start + n_frames]
        if subtract_background and start - lead - gap >= 0:
            b1 = spectra.bands_db[:, start - lead][:, None]
            b0 = spectra.bands_db[:, start - lead - gap][:, None]
            decay_db = np.minimum(b1 - b0, -config.background_min_decay_db_per_s * gap * frame_s)
            background_db = b1 + decay_db * steps[:, :chunk.shape[1]]
            power = np.maximum(10.0 ** (chunk / 10.0) - 10.0 ** (background_db / 10.0),
                               10.0 ** (floor / 10.0))
            chunk = 10.0 * np.log10(power)
        out[i, :, :chunk.shape[1]] = chunk
    return out


def chroma_db(windows_db: np.ndarray, bands_per_octave: int) -> np.ndarray:
    """Percepts folded onto one octave (pitch-class bands), in dB: (n, bands_per_octave, frames)."""
    n, bands, frames = windows_db.shape
    k = (bands // bands_per_octave) * bands_per_octave
    power = (10.0 ** (windows_db[:, :k] / 10.0)).reshape(n, k // bands_per_octave,
                                                          bands_per_octave, frames).sum(axis=1)
    return 10.0 * np.log10(power + 1e-30)


def note_features(windows_db: np.ndarray, floor_db: float) -> np.ndarray:
    """Each percept in [0, 1] relative to its own maximum (dB), floored ``floor_db`` below it."""
    peak = windows_db.max(axis=(1, 2), keepdims=True)
    return np.clip((windows_db - peak + floor_db) / floor_db, 0.0, 1.0).astype(np.float32)


def folds_octaves(config: PianoHandConfig) -> bool:
    """Whether the note CNN hears percepts folded onto one octave: yes while no two keys share
    a pitch class (the paper's four keys); a keyboard of more than an octave needs the octave
    the fold would lose, so its CNN hears the log-frequency bands as they are."""
    from musician_piano_hand.keyboard import parse_keys

    pitches = parse_keys(config.keys)
    return len({p % 12 for p in pitches}) == len(pitches)


def with_register(level_x: np.ndarray, classes: np.ndarray, config: PianoHandConfig) -> np.ndarray:
    """The intensity MLP's input with, on a keyboard of more than an octave (not
    :func:`folds_octaves`), each percept's register appended: its note class (key index,
    the babbled key or the CNN's) in octaves from the keyboard's middle. Loudness and
    brightness of one blow change with the register (a C5 has 3 partials below 2 kHz, a C3
    15), so the MLP needs to know where a note lies to judge how hard it was struck."""
    if folds_octaves(config):
        return level_x
    from musician_piano_hand.keyboard import parse_keys

    n = len(parse_keys(config.keys))
    register = (np.asarray(classes, float) - (n - 1) / 2.0) / 12.0
    return np.concatenate([level_x, register[:, None].astype(level_x.dtype)], axis=1)


def yin_fmax_hz(config: PianoHandConfig) -> float:
    """Upper limit of the YIN pitch search (Hz): 500, or above the highest key's fundamental."""
    from musician_piano_hand.keyboard import parse_keys

    return max(500.0, 1.2 * midi_to_hz(max(parse_keys(config.keys))))


def note_input(raw_db: np.ndarray, new_db: np.ndarray, config: PianoHandConfig) -> np.ndarray:
    """The CNN's input: pitch-class percepts as heard and with the ringing background removed,
    each normalised by its own maximum: (n, 2, 12 * bands_per_semitone, frames); without
    :func:`folds_octaves`, the bands themselves: (n, 2, bands, frames)."""
    if not folds_octaves(config):
        return np.stack([note_features(raw_db, config.note_floor_db),
                         note_features(new_db, config.note_floor_db)], axis=1)
    per_octave = 12 * config.bands_per_semitone
    return np.stack([note_features(chroma_db(raw_db, per_octave), config.note_floor_db),
                     note_features(chroma_db(new_db, per_octave), config.note_floor_db)], axis=1)


def percept_energy_db(windows_db: np.ndarray) -> np.ndarray:
    """E(t) of each percept (Eq. 10 over its bands), in dB: (n, frames)."""
    return 10.0 * np.log10((10.0 ** (windows_db / 10.0)).sum(axis=1) + 1e-30)


def intensity_input(new_db: np.ndarray, reference_db: float, config: PianoHandConfig) -> np.ndarray:
    """The MLP's input: E(t) over the percept (background removed), in [0, 1] relative to the
    recording's reference level (its loudest note), floored ``intensity_floor_db`` below it."""
    energy = percept_energy_db(new_db)
    floor = config.intensity_floor_db
    return np.clip((energy - reference_db + floor) / floor, 0.0, 1.0).astype(np.float32)


def loudest_note_db(new_db: np.ndarray) -> float:
    """Peak E(t) (dB) of the loudest percept of a recording: the reference of a heard melody."""
    return float(percept_energy_db(new_db).max()) if new_db.size else 0.0


def percept_pitch_hz(audio: Audio, onsets_s: np.ndarray, config: PianoHandConfig) -> np.ndarray:
    """YIN fundamental (Hz) of the ``percept_s`` after each onset (nan if too short)."""
    out = np.full(len(onsets_s), np.nan)
    for i, t in enumerate(onsets_s):
        seg = audio.segment(t, t + pitch_segment_s(config.percept_s)).samples
        out[i] = dsp.estimate_pitch_hz(seg, audio.sample_rate, 60.0, yin_fmax_hz(config),
                                       frame_length=PITCH_FRAME)
    return out


def percept_pitch_frames(audio: Audio, onsets_s: np.ndarray, config: PianoHandConfig) -> list[np.ndarray]:
    """YIN pitch (fractional MIDI) of each 2048-sample frame (hop 512) of the ``percept_s`` after
    each onset."""
    import librosa

    out = []
    for t in onsets_s:
        seg = audio.segment(t, t + pitch_segment_s(config.percept_s)).samples
        if len(seg) < PITCH_FRAME:
            out.append(np.zeros(0))
            continue
        f0 = librosa.yin(seg, fmin=60.0, fmax=yin_fmax_hz(config), sr=audio.sample_rate,
                         frame_length=PITCH_FRAME,
                         hop_length=512, center=False)
        out.append(np.array([hz_to_midi(f) for f in f0 if np.isfinite(f) and f > 0]))
    return out


def pitch_class_distance(a_midi: float, b_midi: float) -> float:
    """Distance in semitones between two pitches, ignoring octaves (0..6)."""
    d = abs(a_midi - b_midi) % 12.0
    return min(d, 12.0 - d)


class HandListener(PerceptExtractor):
    """Onsets from E/flux, notes from the CNN, intensities from the MLP; trained by the learner."""

    def __init__(self, config: PianoHandConfig) -> None:
        self.config = config
        self.models: Any = None
        """The fitted :class:`musician_piano_hand.learner.PerceptModels`, set by the learner."""
        self._kept: tuple[Audio, PianoHandConfig, Spectra] | None = None

    def hears_target(self, audio: Audio) -> bool:
        """A melody on the hand's keys is heard by its own CNN/MLP, anything else by the core's
        transcriber (ears.py)."""
        from musician_piano_hand.ears import own_ears_hear
        from musician_piano_hand.keyboard import parse_keys

        return own_ears_hear(audio, parse_keys(self.config.keys))

    @property
    def trained(self) -> bool:
        """True once the learner has fitted the networks."""
        return self.models is not None

    def keep_spectra(self, audio: Audio, config: PianoHandConfig, spectra: Spectra) -> None:
        """``spectra`` = ``analyse(audio, config)``, computed elsewhere (the learner's ear, while
        the babbling played): :meth:`extract` uses them for the same recording under the same
        config instead of analysing it again (:meth:`kept_spectra`)."""
        self._kept = (audio, config, spectra)

    def kept_spectra(self, audio: Audio) -> Spectra | None:
        """The kept spectra, if they are of ``audio`` (the same samples and rate) and of this
        listener's config; else None."""
        if self._kept is None:
            return None
        kept_audio, config, spectra = self._kept
        if config != self.config or kept_audio.sample_rate != audio.sample_rate:
            return None
        if kept_audio is audio or np.array_equal(kept_audio.samples, audio.samples):
            return spectra
        return None

    def extract(self, audio: Audio) -> list[NoteEvent]:
        """Note events heard in ``audio``: onset, pitch (None if never babbled), intensity 0-3."""
        if len(audio.samples) == 0 or dsp.is_silent(audio.samples):
            raise AudioInputError("the target audio is silent or empty",
                                  hint="give a recording of a melody on the hand's keys")
        if not self.trained:
            raise PluginError("the piano hand's listener is not trained yet",
                              hint="run the learner's explore and fit first")
        spectra = self.kept_spectra(audio)
        if spectra is None:
            spectra = analyse(audio, self.config)
        if len(spectra.onsets_s) == 0:
            raise AudioInputError("no note onsets found in the target audio",
                                  hint="is it a recording of a melody?")
        return self.models.hear(audio, spectra)
