"""Play it by Ear: motor babbling, the inverse map psi = G . {CNN, MLP} . E, and replay (Eq. 3-7).

1. :meth:`PlayByEar.explore`: two minutes of babbling, 500 ms actions. One generator draws the
   order of (finger, profile) pairs (a shuffled block of all 16 pairs at a time, so every finger
   and every profile is tried equally often), the other the activation level in [75 %, 100 %].
2. :meth:`PlayByEar.fit`: hears its own babbling (onsets, percepts), labels each percept with what
   it *commanded* (finger -> note class, profile -> intensity class), trains the CNN and the MLP
   (5-fold cross-validated accuracy reported, then fitted on everything), learns each note class's
   pitch (median YIN f0 of its percepts) and each profile's latency from command start to the heard
   onset (median). It never reads the simulation's ground truth.
3. :meth:`PlayByEar.plan` (the generator G, Eq. 7): each heard note (onset, pitch, intensity) becomes
   the finger that sounded that pitch during babbling running the profile of that intensity at
   the middle babbled level, started one learnt latency early (and, with ``legato``, holding the
   key until shortly before the next heard note); all presses form one activation sequence A(t)
   for the four motors.
"""

from __future__ import annotations

import functools
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from musician.domains import narrow_seed
from musician.errors import AudioInputError, PluginError, TargetError
from musician.interfaces import Learner, RunContext
from musician.memory import no_transparent_huge_pages
from musician.threads import single_threaded_blas
from musician.types import Audio, NoteEvent, Target, hz_to_midi, midi_to_hz, note_name

from musician_piano_hand import networks, rail
from musician_piano_hand.keyboard import parse_keys
from musician_piano_hand.key_sensor import sensed_strikes
from musician_piano_hand.actuator import N_FINGERS, ActivationSequence, HandActuator, Press
from musician_piano_hand.config import PianoHandConfig
from musician_piano_hand.evaluator import VELOCITY_BIN_EDGES, velocity_level
from musician_piano_hand.levels import LevelMap, fit_level_map
from musician_piano_hand.takes import TakeArchive, take_digest
from musician_piano_hand.training_jobs import Awaiting, Pending, run_jobs
from musician_piano_hand.percepts import (
    BRIGHTNESS_FLOOR,
    INTENSITY_VELOCITY,
    HandListener,
    attack_snr_db,
    brightness_features,
    import_hearing,
    Spectra,
    analyse,
    intensity_input,
    loudest_note_db,
    note_input,
    percept_energy_db,
    percept_pitch_frames,
    percept_pitch_hz,
    percept_windows,
    pitch_class_distance,
    reverberant,
    prepare_hearing,
    with_register,
)

log = logging.getLogger(__name__)

N_PROFILES = 4
MODEL_FORMAT = "musician_piano_hand/percept-models/1"
BABBLING_DIR = "babbling"
"""Subdirectory of the run's ``experience/`` holding the babbling takes."""
TAKE_TAIL_S = 1.0
"""Recording after a take's last press (s): the ringing, added to the next take's start."""
PREHEARD_TARGET_SHARE = 0.5
"""The ear forked when the babbling starts analyses the target only if the target lasts at most
this share of ``babbling_s`` (so it is done before the babbling is: it waits for the babbling's
hearing; about 1 CPU s per 100 s of audio)."""


def fold_seed(seed: int) -> int:
    """The cross-validation folds' ``random_state`` for the run's ``seed`` (scikit-learn takes
    [0, 2^32)): the seed itself below 2^31, as before, above it a 32-bit number derived from it
    (:func:`musician.domains.narrow_seed`), so seeds ``s`` and ``s + 2^31`` do not share their folds."""
    return narrow_seed(seed, 2 ** 31, 0xF01D)


def cv_splits(x: np.ndarray, labels: np.ndarray, n_splits: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """scikit-learn's shuffled ``StratifiedKFold`` splits of ``x`` by ``labels`` (seeded by
    :func:`fold_seed`). A class with fewer members than folds (a short babbling) is said once in
    the log; scikit-learn's own UserWarning, which prints its file and line past ``--quiet``,
    is not shown. The splits are the same either way."""
    import warnings

    from sklearn.model_selection import StratifiedKFold

    counts = np.bincount(np.asarray(labels, int))
    fewest = int(counts[counts > 0].min()) if counts.size else 0
    most = int(counts.max()) if counts.size else 0
    if most < n_splits:  # scikit-learn cannot split: no class fills every fold
        notes = "heard note" if most == 1 else "heard notes"
        raise PluginError(f"the babbling gave at most {most} {notes} of any key, fewer than "
                          f"the {n_splits} cross-validation folds (cv_folds)",
                          hint="babble longer (babbling_s)"
                               + (f", or use cv_folds <= {most}" if most >= 2 else ""))
    if fewest < n_splits:
        log.warning("a class of the babbled percepts has only %d members, fewer than the %d "
                    "cross-validation folds: some folds hold none of it (a longer babbling_s, or "
                    "fewer cv_folds)", fewest, n_splits)
    folds = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=fold_seed(seed))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The least populated class", category=UserWarning)
        return list(folds.split(x, labels))


def _take_seed(seed: int, index: int) -> int:
    """Seed of the world before babbling take ``index`` (and after the last take)."""
    return int(np.random.SeedSequence([int(seed), 0xBABB1E, int(index)]).generate_state(1)[0])


@dataclass
class Babbling:
    """What babbling gave the robot: its own recording and what it commanded."""

    audio: Audio
    plan: list[tuple[float, Press]]
    strikes: np.ndarray | None = None
    """What the key sensors measured (key_sensor.py): rows (time s in ``audio``, key index,
    MIDI velocity); ``None``: not sensed."""


@dataclass
class BabblingData:
    """Percepts of the babbling recording, labelled with the commands that caused them."""

    windows_db: np.ndarray
    """Percepts as heard (n x bands x frames, dB)."""
    new_db: np.ndarray
    """Percepts with the ringing background removed."""
    onsets_s: np.ndarray
    finger: np.ndarray
    """The hand's finger (0-3, the actuator's motor) of the press that caused each percept."""
    profile: np.ndarray
    latency_s: np.ndarray
    reference_db: float
    """Peak E (``reference_percentile``) of the hand's loudest profile: the level a heard melody's
    loudest note is mapped to."""
    n_actions: int
    brightness: np.ndarray | None = None
    """Attack timbre of each percept (:func:`~musician_piano_hand.percepts.brightness_features`)."""
    level: np.ndarray | None = None
    """Commanded activation level of the press that caused each percept."""
    missed: np.ndarray | None = None
    """(finger, profile, level) of each babbled press that was not heard (m x 3)."""
    key: np.ndarray | None = None
    """The key (note class, index into the keys) each percept sounded; ``None``: ``finger``
    (the paper's hand, finger i over key i)."""
    velocity: np.ndarray | None = None
    """MIDI velocity the key sensors measured for the strike of each percept (nan: none
    sensed; key_sensor.py); ``None``: the keys were not sensed."""

    @property
    def note_class(self) -> np.ndarray:
        """The note-class label of each percept: its key index."""
        return self.finger if self.key is None else self.key


@dataclass
class TimbreLevel:
    """What the babbling taught about how loud a blow of a given brightness is: a linear map
    from the attack's octave shares (dB) to the percept's peak level (dB in the babbling
    recording), and the babbling's reference level. It places a heard melody on the babbling's
    level scale whatever the recording's gain (``intensity_reference = "timbre"``)."""

    weights: list[float]
    intercept: float
    reference_db: float
    mlp_brightness: bool
    measured_bands: list[bool] | None = None
    """Which octave bands of the brightness every babbled percept measured (its share above
    ``percepts.BRIGHTNESS_FLOOR``); ``None``: not recorded (a model saved before session 18)."""
    babbled_mean_db: float | None = None
    """The babbled percepts' mean peak level (dB in the babbling recording); ``None``: not
    recorded (a model saved before session 18's second round)."""
    calibration_slope: float | None = None
    """The least-squares slope of the map's predicted level on the babbled percepts' peak level
    (dB per dB; about the fit's R^2): how much the prediction is shrunk towards
    ``babbled_mean_db``; ``None``: not recorded."""
    room_weights: list[float] | None = None
    """The same ridge map refit without the babbling brightness's smallest principal direction
    (the one the babbling hardly varies, which a room colours; :func:`fit_timbre_level`): dB per
    dB of share; ``None``: not recorded (a model saved before session 18's third round)."""
    room_intercept: float | None = None
    """Its intercept (dB); ``None``: not recorded."""

    def reference_for(self, new_db: np.ndarray, brightness: np.ndarray,
                      clear: np.ndarray | None = None, measured_only: bool = False,
                      one_dynamic: bool = False, room: bool = False,
                      room_weight: float = 0.5, room_line: str = "off",
                      pivot_db: float | None = None) -> float:
        """The level of ``reference_db`` in a heard recording: the median difference between
        its notes' levels and the levels their brightness predicts, plus the reference. With
        ``clear`` (a mask, :func:`clear_of_noise`) the median is over those notes only; with
        ``measured_only``, over those of them :func:`measured_notes` keeps. With ``one_dynamic``
        (the recording was played at one dynamic, :func:`one_dynamic`) the predicted levels are
        the classical calibration estimates (:meth:`calibrated`). With ``room`` (the recording
        was heard in a room, :func:`~musician_piano_hand.percepts.reverberant`) and the room map
        recorded, the mean of this placement and the one ``room_weights`` give, the latter weighted
        ``room_weight`` (0.5: their plain mean; 1: the room map's placement alone). With ``room``,
        ``room_line`` other than ``"off"`` and ``pivot_db`` (dB in the babbling recording: the
        level the hand's keyboard sounds a blow of the spread's pivot velocity at,
        :meth:`PerceptModels.heard_reference_db`), each map's offsets are read at ``pivot_db`` on
        a line through them against the map's predicted levels (:func:`line_placement`,
        ``room_line`` its fit) instead of at their median."""
        levels = percept_energy_db(new_db).max(axis=1)
        predicted = brightness @ np.asarray(self.weights) + self.intercept
        if one_dynamic:
            predicted = self.calibrated(predicted)
        if measured_only and self.measured_bands is not None:
            clear = measured_notes(brightness, self.measured_bands, clear)
        line = room and room_line != "off" and pivot_db is not None
        ref = (self._line(levels, predicted, clear, room_line, pivot_db) if line
               else self._placement(levels - predicted, clear))
        if room and self.room_weights is not None and self.room_intercept is not None:
            room_pred = brightness @ np.asarray(self.room_weights) + self.room_intercept
            room_ref = (self._line(levels, room_pred, clear, room_line, pivot_db) if line
                        else self._placement(levels - room_pred, clear))
            ref = (0.5 * (ref + room_ref) if room_weight == 0.5
                   else (1.0 - room_weight) * ref + room_weight * room_ref)
        return ref

    def _placement(self, offsets: np.ndarray, clear: np.ndarray | None) -> float:
        """The median of ``offsets`` (dB; over ``clear`` if given) plus ``reference_db``."""
        return float(np.median(offsets if clear is None else offsets[clear])) + self.reference_db

    def _line(self, levels: np.ndarray, predicted: np.ndarray, clear: np.ndarray | None,
              fit: str, pivot_db: float | None) -> float:
        """:func:`line_placement` of the offsets ``levels - predicted`` (dB; over ``clear``) at
        ``pivot_db``, plus ``reference_db``; their median placement when the line cannot be fit."""
        sel = slice(None) if clear is None else np.asarray(clear, bool)
        at = line_placement(levels[sel] - predicted[sel], predicted[sel], float(pivot_db), fit)
        if at is None:
            return self._placement(levels - predicted, clear)
        return at + self.reference_db

    def calibrated(self, predicted_db: np.ndarray) -> np.ndarray:
        """The map's predicted levels (dB) moved from the regression's estimate to the classical
        calibration estimate, ``babbled_mean_db + (predicted - babbled_mean_db) /
        calibration_slope``: the level whose babbled blows the map predicts, on average, at that
        level. A least-squares prediction is shrunk towards the babbling's mean level; across a
        recording that spans the dynamics this cancels about its median note, but not when every
        note was played at one dynamic (an all-loud melody, at the hand's brightness ceiling, was
        placed 2-3 dB too soft; issue 14, session 18, second round). Unchanged when the two were
        not recorded or the slope is not in (0, 1]."""
        k, mean = self.calibration_slope, self.babbled_mean_db
        if k is None or mean is None or not 0.0 < k <= 1.0:
            return predicted_db
        return mean + (np.asarray(predicted_db, float) - mean) / k

    def to_json(self) -> dict[str, Any]:
        """The fit as plain JSON values."""
        out: dict[str, Any] = {"weights": list(self.weights), "intercept": self.intercept,
                               "reference_db": self.reference_db,
                               "mlp_brightness": self.mlp_brightness}
        if self.measured_bands is not None:
            out["measured_bands"] = [bool(b) for b in self.measured_bands]
        if self.babbled_mean_db is not None and self.calibration_slope is not None:
            out["babbled_mean_db"] = float(self.babbled_mean_db)
            out["calibration_slope"] = float(self.calibration_slope)
        if self.room_weights is not None and self.room_intercept is not None:
            out["room_weights"] = [float(v) for v in self.room_weights]
            out["room_intercept"] = float(self.room_intercept)
        return out


ROOM_LINE_FITS = ("off", "lstsq", "theilsen", "siegel")
"""The fits of config ``placement_room_line`` (``"off"``: the median placement)."""


def line_placement(offsets_db: np.ndarray, predicted_db: np.ndarray, pivot_db: float,
                   fit: str = "lstsq") -> float | None:
    """The offset (dB: a note's peak level less the level the brightness map predicts for it)
    that a line through ``offsets_db`` against ``predicted_db`` gives at ``pivot_db`` (dB, on
    the map's scale): ``fit`` ``"lstsq"`` least squares, ``"theilsen"`` / ``"siegel"`` the robust
    slopes of scipy. Notes whose offset or prediction is not finite are left out. ``None``: fewer
    than ``PLACEMENT_MIN_NOTES`` notes, or all predicted at one level.

    The median placement reads the recording at its median note. Where the offsets slope with
    the predicted level (a target whose brightness grows with the blow otherwise than the hand's
    keyboard's, or a room that colours soft and loud attacks differently), that reading moves with
    the melody's dynamics and keys; read at one fixed level, the spread's pivot, it does not (issue
    14, session 21: config ``placement_room_line``)."""
    off = np.asarray(offsets_db, float)
    pred = np.asarray(predicted_db, float)
    ok = np.isfinite(off) & np.isfinite(pred)
    off, pred = off[ok], pred[ok]
    if len(off) < PLACEMENT_MIN_NOTES or float(np.ptp(pred)) <= 0.0:
        return None
    if fit == "lstsq":
        slope, intercept = np.polyfit(pred, off, 1)
    elif fit == "theilsen":
        from scipy.stats import theilslopes

        slope, intercept = theilslopes(off, pred)[:2]
    elif fit == "siegel":
        from scipy.stats import siegelslopes

        slope, intercept = siegelslopes(off, pred)[:2]
    else:
        raise ValueError(f"unknown line fit {fit!r} (one of {ROOM_LINE_FITS[1:]})")
    return float(intercept + slope * pivot_db)


def floored_shares(brightness: np.ndarray) -> np.ndarray:
    """Which octave shares (dB, :func:`~musician_piano_hand.percepts.brightness_features`) lie at
    ``percepts.BRIGHTNESS_FLOOR``: the attack added no measurable power in that band (a bool
    array of ``brightness``'s shape)."""
    return np.asarray(brightness, float) <= 10.0 * np.log10(BRIGHTNESS_FLOOR) + 1e-3


def measured_notes(brightness: np.ndarray, bands: list[bool],
                   clear: np.ndarray | None = None) -> np.ndarray | None:
    """The notes that place a heard recording (:meth:`TimbreLevel.reference_for`) when only
    measured brightness may: of ``clear`` (a mask; ``None``: every note), those whose share is
    above the floor in every band of ``bands`` (``TimbreLevel.measured_bands``: the bands every
    babbled percept measured). ``clear`` itself when fewer than ``PLACEMENT_MIN_NOTES`` are left
    or none is dropped.

    The brightness-to-level map is fit on babbled blows, whose shares in those bands are never
    floored; a melody's note whose attack adds less power in such a band than what still rang
    there is floored at -60 dB, 30-56 dB below any babbled share, and the linear map turns that
    into an offset far from the other notes', which moved the median placement (issue 14,
    session 18: on the development sets 1 % of the all-loud notes, 3-11 % of the other cases', 17 %
    of random velocities')."""
    n = len(brightness)
    base = np.ones(n, bool) if clear is None else np.asarray(clear, bool)
    used = np.asarray(bands, bool)
    if not used.any() or n == 0:
        return clear
    keep = base & ~floored_shares(brightness)[:, used].any(axis=1)
    if int(keep.sum()) < PLACEMENT_MIN_NOTES or int(keep.sum()) == int(base.sum()):
        return clear
    return keep


@dataclass
class LoudnessLaw:
    """How loud the hand's own keyboard sounds a strike of a given velocity, learnt from
    babbling: heard peak level (dB re the babbling reference) = ``intercept_db +
    key_offsets_db[key] + slope * 20 log10(velocity)``, a least-squares fit through the babbled
    percepts' heard levels and the velocities the key sensors measured for them (one slope; with
    ``key_offsets_db``, each key's own intercept: a piano's keys are not equally loud to the
    ear at one velocity, since each pitch puts its partials in other bands). Inverted, it turns a
    heard note's level into the velocity that would sound it on this keyboard, and that
    velocity's dynamics bin into the note's intensity class (``intensity_hearing =
    "loudness"``). It is the robot's own instrument's law: the target's velocity law is never
    known."""

    intercept_db: float
    slope: float
    key_offsets_db: list[float] | None = None
    """Each key's intercept less ``intercept_db`` (dB; ``None``: one intercept for all keys)."""

    def velocity(self, heard_db: np.ndarray, key: np.ndarray | int | None = None,
                 clip: bool = True) -> np.ndarray:
        """The MIDI velocity (1-127) whose strike of ``key`` (index into the keys; ``None``:
        the keys' common intercept) this keyboard sounds at ``heard_db``. With ``clip=False``
        the law is extrapolated beyond its range (a level louder than the keyboard's velocity
        127 gives more than 127, a softer one than its velocity 1 less than 1), for
        :func:`narrowed_spread` to narrow before the one clip to MIDI."""
        intercept = self.intercept_db
        if key is not None and self.key_offsets_db is not None:
            intercept = intercept + np.asarray(self.key_offsets_db, float)[np.asarray(key, int)]
        v = 10.0 ** ((np.asarray(heard_db, float) - intercept) / (20.0 * self.slope))
        return np.clip(v, 1.0, 127.0) if clip else v

    def to_json(self) -> dict[str, Any]:
        """The fit as plain JSON values."""
        out: dict[str, Any] = {"intercept_db": self.intercept_db, "slope": self.slope}
        if self.key_offsets_db is not None:
            out["key_offsets_db"] = [float(v) for v in self.key_offsets_db]
        return out


PLACEMENT_MIN_NOTES = 8
"""Fewest notes clear of the noise floor for :func:`clear_of_noise` to place a recording by
them alone (fewer: by all its notes)."""


def clear_of_noise(snr_db: np.ndarray, min_snr_db: float) -> np.ndarray | None:
    """Which notes place a heard recording on the babbling's level scale
    (:meth:`TimbreLevel.reference_for`), from each attack's height above the recording's noise
    floor ``snr_db`` (dB, :func:`~musician_piano_hand.percepts.attack_snr_db`): those at
    ``min_snr_db`` or more, and those whose attack adds no power (``-inf``: masked by what still
    rang, not by noise; they are placed as before). ``None`` (all notes) when ``min_snr_db`` is
    0, when every note is clear, or when fewer than ``PLACEMENT_MIN_NOTES`` are.

    Broadband noise fills the high octaves of a soft note's attack: on the development melodies
    at 30 dB SNR the 6.4-16 kHz share of the softest quarter of the notes rose 10-21 dB and
    their peak level 2-3.5 dB, so the brightness predicted them too soft and, through the
    median, placed the whole recording 1-3 dB too soft (issue 14, session 15). The attacks of a
    clean development render stand 44 dB or more above its quietest frames (1 s of reverb:
    44-48 dB; dry: 56 dB or more), so there nothing changes; at 30 dB SNR 15-29 of the notes
    fall below 30 dB."""
    if min_snr_db <= 0.0:
        return None
    snr = np.asarray(snr_db, float)
    clear = (snr >= min_snr_db) | np.isneginf(snr)
    if clear.all() or int(clear.sum()) < PLACEMENT_MIN_NOTES:
        return None
    return clear


def clearly_struck(weak: np.ndarray | None) -> np.ndarray | None:
    """The notes whose onsets stand clear in the flux: the complement of ``weak`` (the mask of
    the notes only the weak-onset rule found, ``percepts.Spectra.weak``); None (every note) when
    there are none of those."""
    return None if weak is None or not np.any(weak) else ~np.asarray(weak, bool)


def placing_notes(weak: np.ndarray | None, snr_db: np.ndarray | None,
                  min_snr_db: float) -> np.ndarray | None:
    """Which notes of a heard recording place it (:meth:`PerceptModels.heard_reference_db`): the
    notes whose onsets stand clear in the flux (``weak``: the mask of those only the weak-onset
    rule found, ``percepts.Spectra.weak``; ``None``: none), and of them those
    :func:`clear_of_noise` keeps (``snr_db``: each note's attack SNR, dB; ``None``: no noise
    check). ``None``: every note.

    A soft note found only by the weak-onset rule is heard on the scale the clearly struck notes
    set; it does not move it. Through the median it otherwise did: on ``test_s16_dyn``'s random
    velocities (seed 0) five such pp notes placed the recording softer, and the forte notes
    heard forte fell 11 -> 2 of 28 (issue 14, session 16)."""
    strong = clearly_struck(weak)
    if snr_db is None:
        return strong
    snr = np.asarray(snr_db, float)
    if strong is None:
        return clear_of_noise(snr, min_snr_db)
    clear = clear_of_noise(snr[strong], min_snr_db)
    if clear is None:
        return strong
    out = np.zeros(len(snr), bool)
    out[np.flatnonzero(strong)[clear]] = True
    return out


SPREAD_PIVOT_VELOCITY = float(VELOCITY_BIN_EDGES[1])
"""MIDI velocity about which :func:`narrowed_spread` narrows heard velocities (74, the edge
between mp and mf: the middle of the four dynamics levels)."""


def narrowed_spread(velocity: np.ndarray, spread: float) -> np.ndarray:
    """Heard velocities ``velocity`` (MIDI; may lie beyond 1-127, ``LoudnessLaw.velocity``
    unclipped) with their spread in dB divided by ``spread`` about
    :data:`SPREAD_PIVOT_VELOCITY`, then clipped to 1-127 (``spread = 1``: only clipped). The hand
    hears a note's velocity through its own keyboard's loudness law; a target piano whose level
    rises faster with velocity is heard with its dynamics spread wider (config
    ``heard_velocity_spread``).

    The clip comes once, after the narrowing: a note louder than the keyboard's own velocity 127
    is heard as louder than it, and narrowed from there. Clipped first, the loudest note that
    spread ``s`` could hear was ``74 (127/74)^(1/s)``: under forte's 100 for every ``s`` above
    1.80, so a recording heard that wide had no forte at all (issue 14, session 16: the v^3 law
    of ``test_s15_dyn``, spread 1.96, heard all 35 of its forte notes mezzo-forte)."""
    v = np.asarray(velocity, float)
    if spread != 1.0:
        v = SPREAD_PIVOT_VELOCITY * (v / SPREAD_PIVOT_VELOCITY) ** (1.0 / spread)
    return np.clip(v, 1.0, 127.0)


def heard_velocities(law: LoudnessLaw, loudness_db: np.ndarray, keys: np.ndarray | None,
                     spread: float) -> np.ndarray:
    """The MIDI velocity (1-127) at which the hand hears each note of a recording: the velocity
    its own keyboard's ``law`` would strike ``keys`` (heard key indices) to sound ``loudness_db``
    (dB re the babbling reference), extrapolated beyond 1-127, narrowed by the recording's
    ``spread`` (:func:`narrowed_spread`) and only then clipped to MIDI."""
    return narrowed_spread(law.velocity(loudness_db, keys, clip=False), spread)


SPREAD_BRIGHTNESS_BAND = 4
"""Index of the octave band (3.2-6.4 kHz, ``percepts.BRIGHTNESS_EDGES_HZ``) whose attack share
:func:`recording_spread` reads: of the six it follows a melody's velocities most closely on every
development render (correlation 0.83-0.96 with the score's velocity in dB, whatever the loudness
law), the hammer's brightness."""

SPREAD_MIN_CORRELATION = 0.75
"""Least correlation, over a recording's heard notes, of their peak level with that band's share
for :func:`recording_spread` to trust its slope (below: all loud, or noise filling the band)."""

SPREAD_LIMITS = (0.6, 2.5)
"""The range of the recording's own spread estimate in :func:`recording_spread`."""

SPREAD_MIN_NOTES = 12
"""Fewest heard notes (with finite level and brightness) for :func:`recording_spread` to read a
recording's own slope. With unrelated level and brightness a shorter recording passes the
correlation check by chance too often (session 11's review: 13.7 % of 4-note draws, 1.3 % of
8-note ones, mostly moving the spread to its limit); the shipped melodies have 14-37 notes, the
development and test sets 48-96."""


SPREAD_MIN_NOTES_PER_KEY = 3
"""Fewest heard notes of a key for :func:`recording_spread` to compare that key's notes with
each other (``keys`` given); a key heard fewer times is left out of the slope."""


def recording_spread(level_db: np.ndarray, brightness: np.ndarray, spread: float, weight: float,
                     scale: float, flat_db: float = 0.0,
                     keys: np.ndarray | None = None, flat_per_key: bool = False,
                     gate_measured: bool = False) -> float:
    """The heard-velocity spread (:func:`narrowed_spread`) for one recording: the configured
    ``spread`` moved ``weight`` (0-1) of the way to the recording's own estimate, ``scale`` times
    the Theil-Sen slope of its notes' peak levels ``level_db`` (dB, any gain) on their attack
    share of the 3.2-6.4 kHz band (``brightness[:, SPREAD_BRIGHTNESS_BAND]``, dB). The brightness
    of a blow follows how hard the hammer struck, whatever the piano's loudness law, so a target
    whose level rises faster with velocity (a steeper law) shows a steeper level-on-brightness
    slope. With ``keys`` (the key index each note was heard on) the slope and the correlation
    compare each key's notes with each other only (each key's median level and median share
    taken off; keys heard fewer than ``SPREAD_MIN_NOTES_PER_KEY`` times left out): every key of a
    piano has its own share of that band at one blow (its partials; on the development renders
    the four keys' loud notes sit up to 4.6 dB apart, C3 at -36.4 dB, F3 at -41.0), which
    otherwise blurs the slope towards zero and the correlation below the gate (issue 14,
    session 14: the v^3 law of ``dev2``, whose spread was never estimated). Notes whose level
    or share is not finite are left out. Returns ``spread`` when ``weight`` is 0, fewer than
    ``SPREAD_MIN_NOTES`` notes are left, or level and brightness correlate less than
    ``SPREAD_MIN_CORRELATION``.

    A recording whose notes are all about equally bright (the band's share varies by less than
    ``flat_db`` dB, standard deviation; 0: never) was played at one dynamic: it holds no
    dynamics for a too-wide law to spread, and narrowing it about the fixed pivot
    (:func:`narrowed_spread`) would only move the whole melody towards mezzo-forte. It is heard
    with spread 1 (as the hand's own keyboard would sound it). This is checked before the
    correlation, which such a recording fails (issue 14, session 14: an all-loud melody, its
    brightness at the hammer's ceiling, share sd 1.8-1.9 dB, was heard a class too soft; every
    other dynamics case of the development melodies varies by 5.3-8.7 dB, all soft by 3.1-3.6).
    With ``keys`` and ``flat_per_key`` that sd is taken within keys (each key's median share
    off, as for the slope; pooled when fewer than ``SPREAD_MIN_NOTES`` notes lie in keys heard
    ``SPREAD_MIN_NOTES_PER_KEY`` times): pooled, each key's own share counts as dynamics, and an
    all-loud melody on C3-C5 (``dev_c3c5``, 17 keys) varies by 4.7 dB, within keys by 0.4
    (session 15; on the four keys of ``dev`` / ``dev2`` all loud 0.5, all soft 2.8 / 3.1, every
    other case 5.2-8.4, the same decisions as pooled).

    With ``gate_measured`` the correlation gate reads only the notes whose share is above its
    floor (``percepts.BRIGHTNESS_FLOOR``, -60 dB: the attack adds no measurable power in that
    band, masked by what still rang; within keys, each key's medians taken over those notes), when
    ``SPREAD_MIN_NOTES`` of them are left; the slope still reads every note. A floored share is no
    measurement of the blow, and such notes pulled the within-key correlation of ``dev2``'s and
    ``dev3``'s v^3 renders down from 0.87 / 0.89 to 0.80 / 0.83, near the 0.75 gate (session 15)."""
    level = np.asarray(level_db, float)
    band = np.asarray(brightness, float)[:, SPREAD_BRIGHTNESS_BAND]
    finite = np.isfinite(level) & np.isfinite(band)
    level, band = level[finite], band[finite]
    if weight <= 0.0 or len(level) < SPREAD_MIN_NOTES:
        return spread
    if keys is not None:
        level_k, band_k = _within_keys(level, band, np.asarray(keys, int)[finite])
    if one_dynamic(level_db, brightness, flat_db, keys, flat_per_key):
        return 1.0
    gate_level, gate_band = (level_k, band_k) if keys is not None else (level, band)
    if gate_measured:
        measured = band > 10.0 * np.log10(BRIGHTNESS_FLOOR) + 1e-3
        if int(measured.sum()) >= SPREAD_MIN_NOTES:
            own_level, own_band = level[measured], band[measured]
            if keys is not None:
                own_level, own_band = _within_keys(own_level, own_band,
                                                   np.asarray(keys, int)[finite][measured])
            if len(own_level) >= SPREAD_MIN_NOTES:
                gate_level, gate_band = own_level, own_band
    if keys is not None:
        level, band = level_k, band_k
        if len(level) < SPREAD_MIN_NOTES:
            return spread
    if min(np.std(band), np.std(level), np.std(gate_band), np.std(gate_level)) <= 0.0:
        return spread
    if not float(np.corrcoef(gate_level, gate_band)[0, 1]) >= SPREAD_MIN_CORRELATION:
        return spread
    from scipy.stats import theilslopes

    own = float(np.clip(scale * theilslopes(level, band)[0], *SPREAD_LIMITS))
    return float(spread + weight * (own - spread))


def one_dynamic(level_db: np.ndarray, brightness: np.ndarray, flat_db: float,
                keys: np.ndarray | None = None, flat_per_key: bool = False) -> bool:
    """Whether a recording was played at one dynamic (the flat rule of
    :func:`recording_spread`): of its notes with finite peak level ``level_db`` (dB) and
    brightness, at least ``SPREAD_MIN_NOTES``, the attack share of the 3.2-6.4 kHz band
    (``brightness[:, SPREAD_BRIGHTNESS_BAND]``, dB) varies by less than ``flat_db`` dB (standard
    deviation; ``flat_db`` 0: never), taken within keys with ``keys`` and ``flat_per_key`` (pooled
    when fewer than ``SPREAD_MIN_NOTES`` notes lie in keys heard ``SPREAD_MIN_NOTES_PER_KEY``
    times)."""
    level = np.asarray(level_db, float)
    band = np.asarray(brightness, float)[:, SPREAD_BRIGHTNESS_BAND]
    finite = np.isfinite(level) & np.isfinite(band)
    if flat_db <= 0.0 or int(finite.sum()) < SPREAD_MIN_NOTES:
        return False
    flat_band = band[finite]
    if keys is not None and flat_per_key:
        _, band_k = _within_keys(level[finite], flat_band, np.asarray(keys, int)[finite])
        if len(band_k) >= SPREAD_MIN_NOTES:
            flat_band = band_k
    return bool(float(np.std(flat_band)) < flat_db)


def _within_keys(level: np.ndarray, band: np.ndarray,
                 keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``level`` and ``band`` (dB) of the notes of keys heard at least
    ``SPREAD_MIN_NOTES_PER_KEY`` times, each less its key's median."""
    out_level, out_band = [], []
    for key in np.unique(keys):
        mine = keys == key
        if mine.sum() >= SPREAD_MIN_NOTES_PER_KEY:
            out_level.append(level[mine] - np.median(level[mine]))
            out_band.append(band[mine] - np.median(band[mine]))
    if not out_level:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(out_level), np.concatenate(out_band)


LAW_MIN_STRIKES_PER_KEY = 3
"""Fewest sensed strikes of a key for its own intercept (fewer: the common one)."""


def fit_loudness_law(data: "BabblingData", per_key: bool = False) -> LoudnessLaw | None:
    """:class:`LoudnessLaw` of the babbling percepts with a sensed velocity (``None``: fewer
    than two, or no rise of level with velocity). ``per_key``: one intercept per key (a
    key struck fewer than ``LAW_MIN_STRIKES_PER_KEY`` times gets the other keys' mean)."""
    if data.velocity is None:
        return None
    heard = percept_energy_db(data.new_db).max(axis=1) - data.reference_db
    ok = np.isfinite(data.velocity) & (data.velocity > 0)
    if ok.sum() < 2:
        return None
    x = 20.0 * np.log10(data.velocity[ok])
    slope, intercept = np.polyfit(x, heard[ok], 1)
    if slope <= 0:
        return None
    if not per_key:
        return LoudnessLaw(float(intercept), float(slope))
    keys = np.asarray(data.note_class)[ok]
    n = int(data.note_class.max()) + 1
    own = np.bincount(keys, minlength=n) >= LAW_MIN_STRIKES_PER_KEY
    if not own.any():
        return LoudnessLaw(float(intercept), float(slope))
    pooled = np.where(own[keys], keys, n)  # keys with too few strikes share one intercept
    # one slope through every key's strikes about its own means, then each key's intercept
    counts = np.maximum(np.bincount(pooled, minlength=n + 1), 1)
    means_x = np.bincount(pooled, x, n + 1) / counts
    means_y = np.bincount(pooled, heard[ok], n + 1) / counts
    dx, dy = x - means_x[pooled], heard[ok] - means_y[pooled]
    if float(dx @ dx) <= 0 or float(dx @ dy) <= 0:
        return LoudnessLaw(float(intercept), float(slope))
    slope = float(dx @ dy) / float(dx @ dx)
    intercepts = means_y - slope * means_x
    key_intercepts = np.where(own, intercepts[:n], float(np.mean(intercepts[:n][own])))
    common = float(np.mean(key_intercepts))
    return LoudnessLaw(common, slope, [float(v - common) for v in key_intercepts])


def fit_timbre_level(data: "BabblingData", mlp_brightness: bool) -> TimbreLevel:
    """Ridge regression (penalty 1) of the babbling percepts' peak levels (dB) on their
    brightness features (dB), the bands whose share no babbled percept had floored, and the
    babbled levels' mean and the slope of the prediction on them (:meth:`TimbreLevel.calibrated`)."""
    x = np.asarray(data.brightness, float)
    y = percept_energy_db(data.new_db).max(axis=1)
    mean_x, mean_y = x.mean(axis=0), float(y.mean())
    xc = x - mean_x
    w = np.linalg.solve(xc.T @ xc + 1.0 * np.eye(x.shape[1]), xc.T @ (y - mean_y))
    measured = [bool(b) for b in ~floored_shares(x).any(axis=0)]
    predicted = xc @ w + mean_y
    var_y = float(np.var(y))
    slope = float(np.mean((y - mean_y) * (predicted - predicted.mean())) / var_y) if var_y > 0 else None
    room = room_map(xc, y - mean_y)
    return TimbreLevel([float(v) for v in w], float(mean_y - mean_x @ w), float(data.reference_db),
                       bool(mlp_brightness), measured, mean_y, slope,
                       None if room is None else [float(v) for v in room],
                       None if room is None else float(mean_y - mean_x @ room))


def room_map(xc: np.ndarray, yc: np.ndarray) -> np.ndarray | None:
    """Ridge (penalty 1) weights of centred levels ``yc`` (dB) on centred brightness ``xc``
    (dB) restricted to all but the smallest principal direction of ``xc``: a direction the
    babbling hardly varies, on which a learner's map may put a large weight that a room's
    colouring of the attack then turns into a placement error (issue 14, s17piano's diagnosis).
    ``None`` with fewer than two features or percepts."""
    if xc.shape[1] < 2 or xc.shape[0] < 2:
        return None
    _, _, vt = np.linalg.svd(xc, full_matrices=False)
    v = vt[: xc.shape[1] - 1].T
    z = xc @ v
    a = np.linalg.solve(z.T @ z + 1.0 * np.eye(z.shape[1]), z.T @ yc)
    return v @ a


def babbling_plan(config: PianoHandConfig, rng: np.random.Generator) -> list[tuple[float, Press]]:
    """The babbling commands: ``babbling_s / action_s`` presses of ``action_s`` each (on the
    rail, moves to each hand position too: rail.py)."""
    if rail.has_rail(config):
        return rail.babbling_plan(config, rng, Press)
    order_rng = np.random.default_rng(rng.integers(2**63 - 1))
    level_rng = np.random.default_rng(rng.integers(2**63 - 1))
    n_actions = int(config.babbling_s / config.action_s)
    pairs = [(f, p) for f in range(N_FINGERS) for p in range(N_PROFILES)]
    order: list[tuple[int, int]] = []
    while len(order) < n_actions:
        order.extend(pairs[i] for i in order_rng.permutation(len(pairs)))
    levels = level_rng.uniform(config.level_min, config.level_max, size=n_actions)
    return [(i * config.action_s, Press(f, p, float(lv)))
            for i, ((f, p), lv) in enumerate(zip(order[:n_actions], levels))]


class PerceptModels:
    """Everything learnt from babbling that hearing needs: the networks and each class's pitch."""

    def __init__(self, config: PianoHandConfig, cnn: Any, mlp: Any, class_midi: list[float],
                 latency_s: list[float], shape: tuple[int, int], n_levels_in: int,
                 timbre: TimbreLevel | None = None) -> None:
        self.config = config
        self.timbre = timbre
        """How brightness places a heard melody's levels (``None``: its loudest note is the
        babbling's reference, the behaviour before issue 14)."""
        self.cnn = cnn
        self.mlp = mlp
        self.class_midi = class_midi
        """Fractional MIDI pitch heard from each finger during babbling."""
        self.latency_s = latency_s
        """Median delay (s) from command start to the heard onset, per profile."""
        self.shape = shape
        """(bands, frames) of the CNN input."""
        self.unknown: dict[float, float] = {}
        """Onset (s, rounded to ms) -> heard MIDI pitch of notes that match no babbled note."""
        self.spread = config.heard_velocity_spread
        """The heard-velocity spread (:func:`recording_spread`) used for the recording heard last."""
        self.n_levels_in = n_levels_in
        """Input size of the MLP."""
        self.level_map: LevelMap | None = None
        """How hard each finger pulls for each heard loudness (``levels.py``; ``None``: G plays
        the paper's fixed ``play_level``)."""
        self.loudness_law: LoudnessLaw | None = None
        """The keyboard's velocity-to-loudness law learnt from babbling (``None``: the MLP
        names each heard note's intensity class)."""
        self.velocity_map: LevelMap | None = None
        """How hard each finger pulls for each key velocity: ``levels.py``'s map fitted on the
        velocities the key sensors measured (in dB, 20 log10 velocity), for ``play_dynamics =
        "velocity"``."""

    def heard_reference_db(self, new_db: np.ndarray, bright: np.ndarray,
                           clear: np.ndarray | None = None, one_dynamic: bool = False,
                           room: bool = False) -> float:
        """The level in a heard recording that corresponds to the babbling's reference
        (``bright``: its percepts' :func:`brightness_features`; ``clear``: the notes that place
        it, :func:`clear_of_noise`, ``None``: all; ``one_dynamic``: the recording was played at
        one dynamic, placed by the calibration estimate, :meth:`TimbreLevel.calibrated`;
        ``room``: heard in a room, :meth:`TimbreLevel.reference_for`)."""
        if self.timbre is None:
            return loudest_note_db(new_db)
        c = self.config
        return self.timbre.reference_for(new_db, bright, clear, c.placement_measured_bands,
                                         one_dynamic, room, c.placement_room_weight,
                                         c.placement_room_line, self.pivot_db())

    def pivot_db(self) -> float | None:
        """The level (dB in the babbling recording) at which the hand's keyboard sounds a blow of
        the spread's pivot velocity (:data:`SPREAD_PIVOT_VELOCITY`), by its loudness law's
        common intercept; ``None`` without the law or the brightness map."""
        law = self.loudness_law
        if law is None or self.timbre is None:
            return None
        return float(self.timbre.reference_db + law.intercept_db
                     + law.slope * 20.0 * np.log10(SPREAD_PIVOT_VELOCITY))

    def level_input(self, new_db: np.ndarray, bright: np.ndarray,
                    clear: np.ndarray | None = None) -> np.ndarray:
        """The intensity MLP's input of heard percepts ``new_db`` (background removed;
        ``bright``: their :func:`brightness_features`; ``clear`` as in
        :meth:`heard_reference_db`)."""
        if self.timbre is None:
            return intensity_input(new_db, loudest_note_db(new_db), self.config)
        x = intensity_input(new_db, self.timbre.reference_for(new_db, bright, clear,
                                                              self.config.placement_measured_bands),
                            self.config)
        return np.concatenate([x, bright], axis=1) if self.timbre.mlp_brightness else x

    def class_pitch(self, index: int) -> int:
        """The MIDI note of note class (finger) ``index``."""
        return int(round(self.class_midi[index]))

    def note_probabilities(self, note_x: np.ndarray) -> np.ndarray:
        """The CNN's note-class probabilities (n x 4) of percepts in its input form."""
        return networks.predict(self.cnn, note_x)

    def level_probabilities(self, level_x: np.ndarray) -> np.ndarray:
        """The MLP's intensity-class probabilities (n x 4) of percepts in its input form."""
        return networks.predict(self.mlp, level_x)

    def hear(self, audio: Audio, spectra: Spectra) -> list[NoteEvent]:
        """Note events for each onset of ``spectra`` (the CNN names the note; its level comes from the keyboard's loudness law, or the MLP
        with ``intensity_hearing = "mlp"``)."""
        c = self.config
        self.unknown = {}
        raw = percept_windows(spectra, spectra.onsets_s, c)
        new = percept_windows(spectra, spectra.onsets_s, c, subtract_background=True)
        notes = self.note_probabilities(note_input(raw, new, c))
        heard_keys = np.argmax(notes, axis=1)
        bright = brightness_features(spectra, spectra.onsets_s)
        peak_db = percept_energy_db(new).max(axis=1)
        clear = placing_notes(spectra.weak, attack_snr_db(spectra, spectra.onsets_s)
                              if self.timbre is not None and c.placement_snr_db > 0.0 else None,
                              c.placement_snr_db)
        levels = self.level_probabilities(with_register(self.level_input(new, bright, clear),
                                                        heard_keys, c))
        law = self.loudness_law if c.intensity_hearing == "loudness" else None
        strong = clearly_struck(spectra.weak)
        if strong is None:
            strong = slice(None)
        strong_keys = heard_keys[strong] if c.heard_spread_per_key else None
        flat = (law is not None and c.placement_one_dynamic_calibrated and
                one_dynamic(peak_db[strong], bright[strong], c.heard_spread_flat_db, strong_keys,
                            c.heard_spread_flat_per_key))
        room = (law is not None and self.timbre is not None and c.placement_room_pcr and
                not flat and reverberant(spectra, c.room_detector, c.room_decay_db_s))
        loudness = peak_db - self.heard_reference_db(new, bright, clear, flat, room)
        if self.timbre is not None:
            loudness = loudness + c.timbre_level_offset_db
        frames = percept_pitch_frames(audio, spectra.onsets_s, c)
        out: list[NoteEvent] = []
        heard_velocity = None
        if law is not None:
            self.spread = recording_spread(peak_db[strong], bright[strong],
                                           c.heard_velocity_spread,
                                           c.heard_spread_weight, c.heard_spread_scale,
                                           c.heard_spread_flat_db, strong_keys,
                                           c.heard_spread_flat_per_key,
                                           c.heard_spread_gate_measured)
            heard_velocity = heard_velocities(law, loudness, heard_keys, self.spread)
        classes = (np.argmax(levels, axis=1) if law is None else
                   [velocity_level(v) for v in heard_velocity])
        for i, (t, cls, level, midi, db) in enumerate(zip(spectra.onsets_s, heard_keys, classes,
                                                          frames, loudness)):
            cls, level = int(cls), int(level)
            pitch: int | None = self.class_pitch(cls)
            if len(midi):
                known = [min(pitch_class_distance(m, k) for k in self.class_midi)
                         <= c.novelty_semitones for m in midi]
                heard = float(np.median(midi))
                hz = midi_to_hz(heard)
                if np.mean(known) < 0.5:
                    self.unknown[round(float(t), 3)] = heard
                    log.warning("note at %.2f s sounds like %s (%.0f Hz), which babbling never "
                                "produced", t, note_name(int(round(heard))), hz)
                    pitch = None
            velocity = INTENSITY_VELOCITY[level] if law is None else float(heard_velocity[i])
            out.append(NoteEvent(float(t), pitch, velocity, 0.0, level, float(db)))
        return out


class PlayByEar(Learner):
    """Babble, learn to hear, replay what was heard."""

    def __init__(self, config: PianoHandConfig, instrument: Any, actuator: HandActuator,
                 extractor: HandListener) -> None:
        self.config = config
        self.actuator = actuator if isinstance(actuator, HandActuator) else HandActuator(config)
        self.listener = extractor if isinstance(extractor, HandListener) else HandListener(config)
        self._report: dict[str, Any] = {}
        self._babbling_audio: Audio | None = None
        self._timbre: TimbreLevel | None = None
        self.seed = 0
        self._ear: Awaiting | None = None
        """The hearing process forked when the babbling started (``fit_processes`` > 1): it
        imports the hearing and analyses the target while this process babbles, then hears the
        babbling that :meth:`fit` gives it."""
        self._ear_target: tuple[Audio, PianoHandConfig] | None = None
        """The target recording the ear analyses, and the config it analyses it with."""
        self._ear_pitches: list[float] | None = None
        """:meth:`class_pitches` of the babbling the ear heard, computed there after the
        percepts (None: not computed there, e.g. no ear, or it raised: it is computed here)."""

    # -- 1. babbling ---------------------------------------------------------------------------

    def explore(self, world: Any, target: Target, context: RunContext) -> Babbling:
        """Two minutes (``babbling_s``) of random presses; the robot records what it hears.

        The presses are played in takes of ``babbling_take_s``, each from rest (the world reset
        with a seed of the run's seed and the take's index) and saved in
        ``experience/babbling/`` as soon as it is recorded; takes already there (an interrupted
        run) are read back instead of played again. The takes' audio is laid end to end, each
        take's last second of ringing added to the start of the next, so the recording is one
        ``babbling_s`` + 1 s long track as before. Afterwards the world is reseeded the same way
        whether takes were played or read, so a resumed run continues exactly as an
        uninterrupted one.
        """
        no_transparent_huge_pages()  # large arrays from here on (the ear's, the trainings' too)
        self._fork_ear(target)
        try:
            return self._babble(world, context)
        except BaseException:  # an error or Ctrl-C while babbling: the ear is not left waiting
            self._cancel_ear()
            raise

    def _babble(self, world: Any, context: RunContext) -> "Babbling":
        """The babbling takes of :meth:`explore`, played or read back, laid end to end."""
        c = self.config
        plan = babbling_plan(c, context.rng)
        per_take = max(1, int(round(c.babbling_take_s / c.action_s)))
        starts = list(range(0, len(plan), per_take))
        archive = TakeArchive(Path(context.workdir) / BABBLING_DIR)
        rate = int(world.instrument.sample_rate)
        take_s = per_take * c.action_s
        track = np.zeros(int(round((len(plan) * c.action_s + TAKE_TAIL_S) * rate)) + 1, np.float32)
        resumed = 0
        strikes: list[np.ndarray] = []
        with context.progress.task("babbling", total=len(starts)) as advance:
            for index, first in enumerate(starts):
                commands = [(t - first * c.action_s, press)
                            for t, press in plan[first:first + per_take]]
                digest = take_digest(c, context.seed, commands)
                samples = archive.load(index, digest, rate)
                if samples is None:
                    world.reset(seed=_take_seed(context.seed, index))
                    length = len(commands) * c.action_s + TAKE_TAIL_S
                    take = world.perform(commands, duration_s=length)
                    samples = np.asarray(take.audio.samples, np.float32)  # as stored
                    sensed = sensed_strikes(take.sensors, take.sensor_rate_hz, c)
                    archive.save(index, digest, samples, rate, sensed)
                else:
                    sensed = archive.load_strikes(index)
                    resumed += 1
                strikes.append(sensed + np.array([index * take_s, 0.0, 0.0]))
                offset = int(round(index * take_s * rate))
                end = min(len(track), offset + len(samples))
                track[offset:end] += samples[:end - offset]
                advance(1)
        if resumed:
            log.info("babbling: %d of %d takes read back from %s", resumed, len(starts),
                     archive.directory)
        world.reset(seed=_take_seed(context.seed, len(starts)))
        n = int(round((len(plan) * c.action_s + TAKE_TAIL_S) * rate))
        audio = Audio(np.clip(track[:n], -1.0, 1.0).astype(np.float32), rate)
        self._babbling_audio = audio
        return Babbling(audio, plan, np.concatenate(strikes) if strikes else np.zeros((0, 3)))

    def _fork_ear(self, target: Target) -> None:
        """With ``fit_processes`` > 1, fork the process that hears the babbling for :meth:`fit`
        (:class:`~musician_piano_hand.training_jobs.Awaiting`): while this process babbles on one
        core it imports the hearing (librosa, scipy; 1-2 CPU s) and analyses the target's
        spectra on the other (what needs no network), then waits for the babbling."""
        self._cancel_ear()  # a previous exploration's, never fitted
        if self.config.fit_processes <= 1:
            return
        audio = target.audio if target is not None else None
        if audio is not None and audio.duration_s > PREHEARD_TARGET_SHARE * self.config.babbling_s:
            audio = None
        ear = Awaiting(functools.partial(prepare_hearing, audio, self.config), self._label_given)
        if ear.forked:
            self._ear = ear
            self._ear_target = (audio, self.config) if audio is not None else None

    def _cancel_ear(self) -> None:
        """Kill the forked ear, if any, and forget the target it analysed."""
        if self._ear is not None:
            self._ear.cancel()
        self._ear = self._ear_target = None

    def _label_given(self, argument: tuple[PianoHandConfig, "Babbling"]
                     ) -> tuple["BabblingData", list[float] | None]:
        """:meth:`label` of the babbling given to the ear, with the config given with it (the ear
        was forked before :meth:`fit`), and the note classes' pitches (:meth:`class_pitches`, YIN
        on the babbling: the ear has librosa and the audio, while the parent imports torch), or
        None where the percepts are too few to fit or a pitch raises (the parent then fails, or
        computes them, at the same point as without the ear)."""
        self.config, babbling = argument
        data = self.label(babbling)
        pitches = None
        if self._enough_heard(data):
            try:
                pitches = self.class_pitches(babbling.audio, data)
            except PluginError:
                pitches = None
        return data, pitches

    def _start_hearing(self, experience: "Babbling") -> Awaiting | Pending | None:
        """The babbling's hearing, started in a forked process: the ear forked when the babbling
        began (given ``experience`` now), else (``fit_processes`` > 1) a :class:`Pending`
        forked now; None where it is heard here."""
        ear, self._ear = self._ear, None
        if ear is not None:
            ear.give((self.config, experience))
            return ear
        if self.config.fit_processes > 1:
            import_hearing()
            return Pending(self.label, experience)
        return None

    # -- 2. learning to hear -------------------------------------------------------------------

    def label(self, babbling: Babbling) -> BabblingData:
        """Percepts of the babbling audio, each labelled by the command whose window holds it."""
        c = self.config
        spectra = analyse(babbling.audio, c)
        onsets = spectra.onsets_s
        kept_onsets, fingers, keys, profiles, latency, levels, missed = [], [], [], [], [], [], []
        velocities = []
        strikes = babbling.strikes if babbling.strikes is not None else np.zeros((0, 3))
        for start, press in babbling.plan:
            if not isinstance(press, Press):  # the rail's moves
                continue
            inside = onsets[(onsets >= start) & (onsets < start + c.action_s)]
            if len(inside) == 0:
                missed.append((press.finger, press.profile, press.level))
                continue
            sensed = strikes[(strikes[:, 0] >= start) & (strikes[:, 0] < start + c.action_s)
                             & (strikes[:, 1] == press.key_index)]
            velocities.append(float(sensed[0, 2]) if len(sensed) else np.nan)
            kept_onsets.append(inside[0])
            fingers.append(press.finger)
            keys.append(press.key_index)
            profiles.append(press.profile)
            levels.append(press.level)
            latency.append(inside[0] - start)
        onsets_kept = np.asarray(kept_onsets)
        profiles_arr = np.asarray(profiles, int)
        raw = percept_windows(spectra, onsets_kept, c)
        new = percept_windows(spectra, onsets_kept, c, subtract_background=True)
        peaks = percept_energy_db(new).max(axis=1) if len(onsets_kept) else np.zeros(0)
        loudest = peaks[profiles_arr == N_PROFILES - 1]
        reference = (float(np.percentile(loudest, self.config.reference_percentile)) if len(loudest)
                     else loudest_note_db(new))
        return BabblingData(raw, new, onsets_kept, np.asarray(fingers, int), profiles_arr,
                            np.asarray(latency), reference, len(babbling.plan),
                            brightness_features(spectra, onsets_kept), np.asarray(levels, float),
                            np.asarray(missed, float).reshape(-1, 3), np.asarray(keys, int),
                            np.asarray(velocities, float) if babbling.strikes is not None else None)

    def heard_babbling(self, experience: Babbling,
                       pending: Awaiting | Pending | None = None) -> "BabblingData":
        """The labelled babbling percepts (:meth:`label`, or the value of ``pending``, that call
        running in a forked process; without ``pending``, the ear forked when the babbling began,
        if any); PluginError when too few notes were heard to cross-validate (fewer than two per
        fold, or a finger never heard). The target's spectra the ear analysed are kept for the
        listener."""
        if pending is None and self._ear is not None:
            pending = self._start_hearing(experience)
        self._ear_pitches = None
        if isinstance(pending, Awaiting):
            (data, self._ear_pitches), spectra = pending.result()
            if spectra is not None and self._ear_target is not None:
                self.listener.keep_spectra(*self._ear_target, spectra)
            self._ear_target = None
        else:
            data = self.label(experience) if pending is None else pending.result()
        if not self._enough_heard(data):
            raise PluginError(f"babbling produced only {len(data.finger)} heard notes "
                              f"(of {data.n_actions} actions)", hint="babble longer (babbling_s)")
        return data

    def _enough_heard(self, data: "BabblingData") -> bool:
        """Enough heard notes to cross-validate: two per fold, and every key heard."""
        return (len(data.finger) >= 2 * self.config.cv_folds
                and len(set(data.note_class.tolist())) >= n_keys(self.config))

    def babbling_pitches(self, audio: Audio, data: BabblingData) -> list[float]:
        """:meth:`class_pitches` of the babbling just heard by :meth:`heard_babbling`: the ear's,
        where the ear computed them, else computed here (the same values: the same pure
        function of the same audio and percepts)."""
        pitches, self._ear_pitches = self._ear_pitches, None
        return pitches if pitches is not None else self.class_pitches(audio, data)

    def fit(self, experience: Babbling, context: RunContext) -> None:
        """Train the CNN and MLP on the labelled babbling percepts (and cross-validate them)."""
        c = self.config
        pending = self._start_hearing(experience)  # heard in a fork while torch is imported
        try:
            single_threaded_blas()  # here and in the trainings' processes, as the hearing does
            import sklearn.model_selection  # noqa: F401 (imported while the ear hears)

            networks.setup_torch()
        except BaseException:
            if pending is not None:  # do not leave the forked hearing behind
                pending.cancel()
            raise
        self.seed = int(context.seed)
        data = self.heard_babbling(experience, pending)
        self._timbre = (fit_timbre_level(data, c.intensity_brightness_input)
                        if c.intensity_reference == "timbre" else None)
        note_x = note_input(data.windows_db, data.new_db, c)
        level_x = self._level_x(data, np.arange(len(data.finger)), 0.0)
        aug_rng = np.random.default_rng(self.seed + 17)
        strat = data.note_class * N_PROFILES + data.profile
        split_labels = strat if np.bincount(strat).min() >= c.cv_folds else data.note_class
        everything = np.arange(len(data.finger))
        # every training's random draws in the order of one training after another
        jobs = []
        for k, (train, test) in enumerate(cv_splits(note_x, split_labels, c.cv_folds, self.seed)):
            jobs.append((c, data, self._timbre, train, *augment_draws(c, aug_rng),
                         self.seed + 100 * (k + 1), test))
        jobs.append((c, data, self._timbre, everything, *augment_draws(c, aug_rng), self.seed,
                     None))
        heard: dict[str, Any] = {}

        def meanwhile() -> None:  # what needs no network, done while the networks train
            import_hearing()  # the ear imported it for itself: now here too, for what follows
            heard["class_midi"] = self.babbling_pitches(experience.audio, data)
            heard["latency"] = profile_latencies(data)

        with context.progress.task("cross-validation", total=c.cv_folds) as advance:
            results = run_jobs(train_job, jobs[-1:] + jobs[:-1], c.fit_processes,  # longest first
                               meanwhile)
            advance(c.cv_folds)
        final, folds_done = results[0], results[1:]
        note_acc = [r[0] for r in folds_done]
        level_acc = [r[1] for r in folds_done]
        cnn = networks.build_cnn(int(note_x.shape[2]), int(note_x.shape[3]), 2, n_keys(c))
        mlp = networks.build_mlp(int(level_x.shape[1]))
        networks.load_weights(cnn, final[0])
        networks.load_weights(mlp, final[1])
        class_midi, latency = heard["class_midi"], heard["latency"]
        self.listener.models = PerceptModels(c, cnn, mlp, class_midi, latency,
                                             (int(note_x.shape[2]), int(note_x.shape[3])),
                                             int(level_x.shape[1]), self._timbre)
        self.listener.models.level_map = babbling_level_map(c, data)
        self.listener.models.loudness_law = fit_loudness_law(data, c.loudness_per_key)
        self.listener.models.velocity_map = babbling_velocity_map(c, data)
        self._report = learning_figures(note_acc, level_acc, data, latency, self.listener.models)

    def _level_x(self, data: BabblingData, index: np.ndarray, offset_db: float) -> np.ndarray:
        """The MLP's input of babbling percepts ``index``, the reference shifted ``offset_db``."""
        return level_input(self.config, self._timbre, data, index, offset_db)

    def class_pitches(self, audio: Audio, data: BabblingData) -> list[float]:
        """Fractional MIDI pitch of each note class (key): median YIN f0 of its percepts."""
        f0 = percept_pitch_hz(audio, data.onsets_s, self.config)
        out = []
        for f in range(n_keys(self.config)):
            hz = f0[(data.note_class == f) & np.isfinite(f0)]
            if len(hz) == 0:
                raise PluginError(f"no pitch heard from key {f} during babbling")
            out.append(float(np.median([hz_to_midi(h) for h in hz])))
        return out

    # -- saving --------------------------------------------------------------------------------

    def save(self, directory: Path) -> None:
        """Weights as ``percept_models.npz`` (plain arrays) and ``percept_models.json``."""
        models = self._models()
        directory = Path(directory)
        arrays = {f"cnn.{k}": v.numpy() for k, v in models.cnn.state_dict().items()}
        arrays.update({f"mlp.{k}": v.numpy() for k, v in models.mlp.state_dict().items()})
        np.savez(directory / "percept_models.npz", **arrays)
        meta = {"format": MODEL_FORMAT, "class_midi": models.class_midi,
                "latency_s": models.latency_s, "shape": list(models.shape),
                "mlp_inputs": models.n_levels_in, "report": self._report,
                "timbre": models.timbre.to_json() if models.timbre is not None else None,
                "levels": models.level_map.to_json() if models.level_map is not None else None,
                "loudness_law": (models.loudness_law.to_json() if models.loudness_law is not None
                                 else None),
                "velocity_map": (models.velocity_map.to_json() if models.velocity_map is not None
                                 else None)}
        (directory / "percept_models.json").write_text(json.dumps(meta, indent=2))

    def load(self, directory: Path) -> None:
        """Read :meth:`save`'s files (no pickles)."""
        import torch

        directory = Path(directory)
        try:
            meta = json.loads((directory / "percept_models.json").read_text())
            if meta.get("format") != MODEL_FORMAT:
                raise ValueError(f"format {meta.get('format')!r}")
            arrays = dict(np.load(directory / "percept_models.npz", allow_pickle=False))
            n_bands, n_frames = meta["shape"]
            n_in = int(meta["mlp_inputs"])
            cnn = networks.build_cnn(n_bands, n_frames, 2, len(meta["class_midi"]))
            mlp = networks.build_mlp(n_in)
            cnn.load_state_dict({k[4:]: torch.from_numpy(v) for k, v in arrays.items()
                                 if k.startswith("cnn.")})
            mlp.load_state_dict({k[4:]: torch.from_numpy(v) for k, v in arrays.items()
                                 if k.startswith("mlp.")})
        except (OSError, ValueError, KeyError, RuntimeError) as exc:
            raise PluginError(f"{directory} holds no piano-hand model: {exc}".splitlines()[0],
                              hint="point to a run directory written by this plugin") from None
        cnn.eval()
        mlp.eval()
        timbre = meta.get("timbre")
        self.listener.models = PerceptModels(self.config, cnn, mlp, list(meta["class_midi"]),
                                             list(meta["latency_s"]), (n_bands, n_frames), n_in,
                                             TimbreLevel(**timbre) if timbre else None)
        if meta.get("levels"):
            self.listener.models.level_map = LevelMap(**meta["levels"])
        if meta.get("loudness_law"):
            self.listener.models.loudness_law = LoudnessLaw(**meta["loudness_law"])
        if meta.get("velocity_map"):
            self.listener.models.velocity_map = LevelMap(**meta["velocity_map"])
        self._report = dict(meta.get("report", {}))

    def _models(self) -> PerceptModels:
        if self.listener.models is None:
            raise PluginError("the piano hand has not learnt yet", hint="call fit() first")
        return self.listener.models

    # -- 3. replay (the generator G) -----------------------------------------------------------

    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """One activation sequence A(t) that replays the heard notes (Eq. 7)."""
        c = self.config
        models = self._models()
        if not target.percepts:
            raise TargetError("the target holds no notes", hint="give a melody on the babbled notes")
        pitches = [models.class_pitch(i) for i in range(len(models.class_midi))]
        unknown = [n for n in target.percepts if n.pitch not in pitches]
        if unknown:
            first = unknown[0]
            heard = models.unknown.get(round(first.onset_s, 3))
            what = (note_name(first.pitch) if first.pitch is not None else
                    f"~{note_name(int(round(heard)))} ({midi_to_hz(heard):.0f} Hz)" if heard is not None
                    else "a note of unknown pitch")
            raise AudioInputError(
                f"the target has {len(unknown)} note(s) the hand never played while babbling "
                f"(first: {what} at {first.onset_s:.2f} s); it can play only "
                f"{' '.join(note_name(p) for p in pitches)}",
                hint="give a melody on the babbled notes")
        notes = []  # (key index, heard intensity class, note)
        for note in target.percepts:
            level = int(np.clip(note.intensity if note.intensity is not None
                                else _velocity_level(note.velocity), 0, N_PROFILES - 1))
            notes.append((pitches.index(note.pitch), level, note))
        if not notes:
            return []
        fingers = [key for key, _, _ in notes]  # the paper's hand: finger i over key i
        if self.actuator.rail:  # on the rail: the finger the travel plan puts over each key
            paper = [(n.onset_s - models.latency_s[lv], k, lv, n.onset_s) for k, lv, n in notes]
            fingers = rail.choose_fingers(c, paper, pitches)
        presses = []  # (start s, physical finger, profile, onset s, activation level)
        for (_, level, note), finger in zip(notes, fingers):
            profile, strength, latency = self._command(models, finger, level, note)
            presses.append((note.onset_s - latency, finger, profile, note.onset_s, strength))
        travel = None
        if self.actuator.rail:  # the moves timed for these commands, on the same fingers
            travel = rail.plan_travel(c, [(s, k, p, on) for (s, _, p, on, _), (k, _, _)
                                          in zip(presses, notes)], pitches, fingers)
            presses = [(s, f, p, on, st) for s, (_, f, p, on, st) in zip(travel.starts, presses)]
        shift = max(0.0, -min(p[0] for p in presses))
        if shift > 0:
            log.warning("the first note comes %.0f ms too early for the hand; the whole "
                        "performance starts that much later", 1000 * shift)
        period = c.control_period_s
        holds = self._holds(presses)
        if travel is not None:  # let go before the hand moves on
            holds = [max(0.0, min(h, limit)) for h, limit in zip(holds, travel.hold_limits)]
        end = max(p[0] + h for p, h in zip(presses, holds)) + shift + c.action_s
        n_frames = int(np.ceil(end / period)) + 1
        times = np.arange(n_frames) * period
        values = np.zeros((n_frames, N_FINGERS))
        for (start, finger, profile, _, strength), hold in zip(presses, holds):
            a = self.actuator.profile(profile, strength, times - (start + shift), hold)
            values[:, finger] = np.maximum(values[:, finger], a)
        track = travel.track(times, shift, c) if travel is not None else None
        return [(0.0, ActivationSequence(values, period, track))]

    def _command(self, models: PerceptModels, finger: int, level: int,
                 note: NoteEvent) -> tuple[int, float, float]:
        """(profile, activation level, latency s) with which ``finger`` plays a note heard at
        intensity ``level``: with ``play_dynamics = "velocity"`` (and sensed babbling) the
        command with which this finger struck the class's nominal velocity (40 / 61 / 86 / 112)
        (``INTENSITY_VELOCITY``) while babbling (the velocity map); the paper's profile
        ``level`` at ``play_level`` (``"fixed"`` or no level map); else the command the level
        map finds for the class's loudness (``"class"``) or the note's own heard loudness
        (``"heard"``)."""
        c, lm = self.config, models.level_map
        vm = models.velocity_map
        if c.play_dynamics == "velocity" and vm is not None:
            wanted_velocity = INTENSITY_VELOCITY[level]
            profile, strength = vm.command(finger, 20.0 * float(np.log10(wanted_velocity)))
            return profile, strength, vm.latency_s[finger][profile]
        if lm is None or c.play_dynamics == "fixed":
            return level, c.play_level, models.latency_s[level]
        wanted = (note.loudness_db if c.play_dynamics == "heard" and note.loudness_db is not None
                  else lm.class_db[level])
        profile, strength = lm.command(finger, float(wanted))
        return profile, strength, lm.latency_s[finger][profile]

    def _holds(self, presses: list[tuple[float, int, int, float, float]]) -> list[float]:
        """How long each press keeps pulling: with ``legato`` until just before the next heard
        note (at most ``max_hold_s``), but released in time for the same finger's next press;
        otherwise the babbled ``hold_s``."""
        c = self.config
        holds = []
        for i, (start, finger, _, onset, _) in enumerate(presses):
            hold = c.hold_s
            if c.legato:
                later = [p for p in presses[i + 1:] if p[3] > onset]
                if later:
                    hold = max(hold, min(later[0][3] - onset - c.legato_gap_s, c.max_hold_s))
                else:
                    hold = max(hold, c.max_hold_s / 2)
                same = [p for p in presses[i + 1:] if p[1] == finger]
                if same:
                    hold = min(hold, max(c.hold_s, same[0][0] - start - c.key_recovery_s))
            holds.append(float(hold))
        return holds

    # -- reporting -----------------------------------------------------------------------------

    def extractor(self) -> HandListener:
        return self.listener

    def report(self) -> dict[str, Any]:
        return dict(self._report)

    def artifacts(self) -> Mapping[str, Audio]:
        return {"babbling": self._babbling_audio} if self._babbling_audio is not None else {}


def augment_draws(config: PianoHandConfig, rng: np.random.Generator) -> tuple[list[int], list[float]]:
    """One training's augmentation draws from ``rng``: a seed per timbre-augmented copy, then
    the reference offset (dB) of each shifted copy of the MLP's input (the first copy: 0)."""
    children = [int(rng.integers(2**62)) for _ in range(config.augment_copies)]
    offsets = [0.0] + list(rng.normal(0.0, config.level_jitter_db, size=config.augment_copies))
    return children, offsets


def train_pair(config: PianoHandConfig, data: BabblingData, timbre: TimbreLevel | None,
               index: np.ndarray, children: list[int], offsets: list[float],
               seed: int) -> tuple[Any, Any]:
    """A CNN (on timbre-augmented copies too, one copy per seed of ``children``) and an MLP
    (on copies with the reference shifted by ``offsets`` dB) fitted on the percepts ``index``."""
    c = config
    raw, new = data.windows_db[index], data.new_db[index]
    copies = [(raw, new)]
    for child in children:  # the same random timbre for both views
        copies.append((augment_timbre(raw, np.random.default_rng(child)),
                       augment_timbre(new, np.random.default_rng(child))))
    note_x = np.concatenate([note_input(a, b, c) for a, b in copies])
    note_y = np.tile(data.note_class[index], len(copies))
    cnn = networks.train(networks.build_cnn(note_x.shape[2], note_x.shape[3], 2, n_keys(c)), note_x,
                         note_y, c.cnn_epochs, c.batch_size, c.learning_rate, seed)
    # the melody's loudest note is not exactly the hand's typical loudest: copies with the
    # reference shifted by a few dB keep the MLP's boundaries in the middle between levels
    level_x = np.concatenate([level_input(c, timbre, data, index, o) for o in offsets])
    level_y = np.tile(data.profile[index], len(offsets))
    mlp = networks.build_mlp(level_x.shape[1])
    networks.fit_standardizer(mlp, level_x)
    mlp = networks.train(mlp, level_x, level_y, c.mlp_epochs, c.batch_size,
                         c.mlp_learning_rate, seed + 1)
    return cnn, mlp


def train_job(config: PianoHandConfig, data: BabblingData, timbre: TimbreLevel | None,
              index: np.ndarray, children: list[int], offsets: list[float], seed: int,
              test: np.ndarray | None) -> tuple[Any, Any]:
    """One training of :meth:`PlayByEar.fit` (run by :func:`run_jobs`, maybe in a worker
    process): with ``test``, the fold's note and intensity accuracies on those percepts;
    without, the fitted CNN's and MLP's weights (numpy arrays)."""
    networks.setup_torch()
    cnn, mlp = train_pair(config, data, timbre, index, children, offsets, seed)
    if test is None:
        return networks.weights(cnn), networks.weights(mlp)
    note_x = note_input(data.windows_db[test], data.new_db[test], config)
    level_x = level_input(config, timbre, data, test, 0.0)
    note_acc = float(np.mean(np.argmax(networks.predict(cnn, note_x), 1) == data.note_class[test]))
    level_acc = float(np.mean(np.argmax(networks.predict(mlp, level_x), 1) == data.profile[test]))
    return note_acc, level_acc


def level_input(config: PianoHandConfig, timbre: TimbreLevel | None, data: BabblingData,
                index: np.ndarray, offset_db: float) -> np.ndarray:
    """The MLP's input of babbling percepts ``index``, the reference shifted ``offset_db``."""
    x = intensity_input(data.new_db[index], data.reference_db + offset_db, config)
    if timbre is not None and timbre.mlp_brightness:
        x = np.concatenate([x, data.brightness[index]], axis=1)
    return with_register(x, data.note_class[index], config)


def learning_figures(note_acc: list[float], level_acc: list[float], data: Any,
                     latency: Any, models: Any) -> dict[str, Any]:
    """The learner's report: cross-validated accuracies (fractions), babbling counts, the
    latency of each profile (ms) and the pitch each finger's class was heard at (MIDI)."""
    return {
        "cv_note_accuracy": float(np.mean(note_acc)),
        "cv_intensity_accuracy": float(np.mean(level_acc)),
        "babbling_actions": int(data.n_actions),
        "babbling_notes_heard": int(len(data.finger)),
        "latency_ms": [1000.0 * x for x in latency],
        "class_pitch": [models.class_pitch(i) for i in range(len(models.class_midi))],
    }


def n_keys(config: PianoHandConfig) -> int:
    """Note classes of the CNN: one per key."""
    return len(parse_keys(config.keys))


def babbling_level_map(config: PianoHandConfig, data: BabblingData) -> LevelMap:
    """The inverse model of ``levels.py`` fitted on the babbling's own heard outcomes: each
    percept's peak level re the babbling reference, with the press that caused it (per physical
    finger of the hand, ``data.finger``, whichever key it sounded on the rail)."""
    heard = percept_energy_db(data.new_db).max(axis=1) - data.reference_db
    return fit_level_map(heard, data.finger, data.profile, data.level, data.latency_s, N_FINGERS,
                         N_PROFILES, config.level_min, config.level_max, data.missed)


def babbling_velocity_map(config: PianoHandConfig, data: BabblingData) -> LevelMap | None:
    """``levels.py``'s inverse model fitted on the key velocities the sensors measured for the
    babbled presses (as 20 log10 velocity, so the map's "dB" are velocity dB): the
    (profile, level) with which each finger strikes a wanted velocity. ``None``: not sensed."""
    if data.velocity is None or not np.isfinite(data.velocity).any():
        return None
    ok = np.isfinite(data.velocity) & (data.velocity > 0)
    return fit_level_map(20.0 * np.log10(data.velocity[ok]), data.finger[ok], data.profile[ok],
                         data.level[ok], data.latency_s[ok], N_FINGERS, N_PROFILES,
                         config.level_min, config.level_max, data.missed)


def profile_latencies(data: BabblingData) -> list[float]:
    """Median delay (s) from command start to the heard onset, per profile."""
    return [float(np.median(data.latency_s[data.profile == p])) if np.any(data.profile == p)
            else float(np.median(data.latency_s)) for p in range(N_PROFILES)]


def _velocity_level(velocity: float) -> int:
    """Intensity level of a MIDI velocity (for symbolic targets without a heard intensity)."""
    return int(np.argmin([abs(velocity - v) for v in INTENSITY_VELOCITY]))


def augment_timbre(windows_db: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Copies of percepts (dB, n x bands x frames) heard through another instrument and room:
    a random spectral tilt (+-6 dB/octave), a random colouring of the spectrum (cosines of 1 to
    8 periods across the band, up to 3 dB each: partials of another strength), another
    percept ringing underneath (-6 to -25 dB) and a random noise floor."""
    n, bands, frames = windows_db.shape
    x = np.linspace(0.0, 1.0, bands)[None, :, None]
    octaves = x * bands / 24.0
    tilt = rng.uniform(-6.0, 6.0, size=(n, 1, 1)) * octaves
    colour = np.zeros((n, bands, 1))
    for k in range(1, 9):
        colour += rng.uniform(0, 3.0, (n, 1, 1)) * np.cos(
            2 * np.pi * k * x + rng.uniform(0, 2 * np.pi, (n, 1, 1)))
    out = windows_db + tilt + colour
    peak = out.max(axis=(1, 2), keepdims=True)
    other = windows_db[rng.integers(0, n, size=n)]
    other = other - other.max(axis=(1, 2), keepdims=True) + peak - rng.uniform(6, 25, (n, 1, 1))
    noise = peak - rng.uniform(45, 75, (n, 1, 1)) + rng.normal(0, 2, out.shape)
    power = 10 ** (out / 10) + 10 ** (other / 10) * (rng.uniform(size=(n, 1, 1)) < 0.5) \
        + 10 ** (noise / 10)
    return (10 * np.log10(power)).astype(np.float32)
