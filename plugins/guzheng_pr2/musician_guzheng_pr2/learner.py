"""The learner: geometry exploration, AVPE, and playing (IV-G, IV-H, V-C).

Every pluck attempt is a short episode (the world is reset with a seed derived from the run seed
and the pluck's index, the transit is kinematic) whose outcome is appended to the pluck database
``plucks.jsonl`` in the run's ``experience/`` directory as soon as it is known. The state of the
exploration (string models, GP data, stage) is a deterministic function of that database, so an
interrupted run started again with the same ``--out`` replays it and continues where it stopped,
losing no pluck.

Stages, in order (each continues from the records it already has):

``noise``     one silent recording: the microphone's noise floor.
``geometry``  IV-G: Halton positions on strings drawn from the shaped distribution, predetermined
              waypoint, heuristic retries; validated onsets are projected by forward kinematics
              and fitted per note by RANSAC. Ends after ``geometry_valid_plucks`` valid plucks.
``avpe``      IV-H over the whole instrument (V-C): per string and direction a validity GP and a
              loudness GP; the next pluck maximises the loudness GP's posterior standard deviation
              over Monte Carlo candidates whose validity exceeds ``alpha_explore``. Ends when
              geometry and AVPE records make ``vc_plucks`` (or after ``avpe_plucks`` AVPE plucks).
``focus``     AVPE continued on the focus strings until each direction has ``focus_plucks``.
``baseline``  an independent random exploration of the focus strings (Fig. 7's baseline).
``test``      held-out random plucks of the focus strings (loudness MAE).
``target``    target loudness levels spanning each string's explored range (Fig. 8 right).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from musician.errors import PluginError, TargetError
from musician.interfaces import Learner, RunContext
from musician.store import RecordStore
from musician.targets import require_playable
from musician.types import Take, Target

from musician_guzheng_pr2.calibration import FORCE_REF_N, ProjectionCalibration, fit_calibration
from musician_guzheng_pr2.config import GuzhengConfig
from musician_guzheng_pr2.dynamics import relative_dynamics
from musician_guzheng_pr2.geometry import halton, string_distribution, string_segment
from musician_guzheng_pr2.gp import LoudnessGP, ValidityGP
from musician_guzheng_pr2.percepts import GuzhengPercepts, NoiseFloor, analyse
from musician_guzheng_pr2.performance import (REPLUCK_FLOOR, SoundLatency, explored_range,
                                              heard_level_db, note_level_dba, soft_end_raised,
                                              string_offset_m, string_weight_db, surest_pluck,
                                              touch_start_s, unweighted_scale)
from musician_guzheng_pr2.rehearsal import (DRESS_RAISE_DB, DRESS_SEED, REHEARSAL_SEED, REPEAT_SEED,
                                             dress_changes, heard_offsets, nearest_heard, settled,
                                             worse_play)
from musician_guzheng_pr2.robot import MAX_START_CLEARANCE_M, Kinematics, KukaPlectrum, PluckCommand
from musician_guzheng_pr2.safety import ForceModel
from musician_guzheng_pr2.strings import measured_strings
from musician_guzheng_pr2.validation import BLOCKED, validate

log = logging.getLogger(__name__)

DB_NAME = "plucks.jsonl"
MODEL_NAME = "guzheng_model.json"
TAIL_S = 0.2
"""Recording after the end of a pluck path."""
AVPE_PHASES = ("avpe", "focus")
ETA_RANGE = (0.05, 0.95)
"""Halton positions are mapped into this part of the string (IV-G: along the whole length)."""
MIN_FEASIBLE = 8
"""Where fewer candidates than this pass ``alpha_play``, the most certainly valid ones are used."""
DAMPING_TOUCHES = False
"""Whether the melody stops the previous string with a damping touch (robot.py) where the arm has
the time. Off: measured on verify s4 seed 0's default melody (resumed, all 15 touches fitted),
the touches stop their strings but drag them 0.6-1.3 mm sideways by friction, so that each
sounds when the arm leaves it for the next pluck (6 extra excitations for 16 notes, 2 of them on
a neighbour's string: the touch's place across the string is not known well enough);
melody_note_accuracy 0.76, against 0.83 for the same cell's logged performance (no touches)
heard by the same hearing. A touch that lifts off slowly, letting the string slide back before
contact ends, is the next step."""
TOUCH_GUARD_N = 1.0
"""Force guard of a damping touch (N): it halts on the string, resting on it (assumption: a light
touch; the tactile threshold is 0.15 N, a pluck's guard 7 N)."""
SOUND_LATENCY_S = 0.28
"""Time from the start of a pluck command to the string's release (typical), for scheduling."""


def _bounds(config: GuzhengConfig) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of AVPE's action space ``(eta, delta_y m, delta_z m, rho rad)``."""
    return (np.array([0.0, config.delta_y_min_m, config.delta_z_min_m, config.rho_min_rad]),
            np.array([1.0, config.delta_y_max_m, config.delta_z_max_m, config.rho_max_rad]))


def normalise(eta: float, delta_y: float, delta_z: float, rho: float, config: GuzhengConfig) -> np.ndarray:
    """GP input: the primitive ``(eta, delta_y, delta_z, rho)`` scaled to [0, 1] each."""
    lo, hi = _bounds(config)
    return (np.array([eta, delta_y, delta_z, rho], float) - lo) / (hi - lo)


def normalise_record(r: dict, config: GuzhengConfig) -> np.ndarray:
    """:func:`normalise` of a pluck record."""
    return normalise(r["eta"], r["delta_y"], r["delta_z"], r["rho"], config)


def from_unit(U: np.ndarray, config: GuzhengConfig) -> np.ndarray:
    """Rows of the unit cube to primitives ``(eta, delta_y, delta_z, rho)`` (inverse of normalise)."""
    lo, hi = _bounds(config)
    return lo + np.asarray(U, float) * (hi - lo)


def length_scales(config: GuzhengConfig) -> np.ndarray:
    """The fixed RBF length scales of the 4-D GP input."""
    return np.array([config.length_scale_eta, config.length_scale_delta, config.length_scale_z,
                     config.length_scale_rho])


VALIDITY_SIGNAL_VAR = 0.25
"""Prior variance of V's latent function over the +-1 labels (s6: 1.0). Chosen on development
seed 10 only, never on a verify seed, by refitting V from a run's own records (the Fig. 7
predictions at 70 plucks, same plucks, truth grid of the evaluator), then confirmed on a second
dev-seed-10 run with the link compliance: AVPE's ``iou_at_70`` 0.473 -> 0.578 and 0.586 ->
0.704, its run's own random stage 0.451 -> 0.451 and 0.604 -> 0.612, margin over the trivial
predictors +0.015 -> +0.120 and +0.109 -> +0.227. V changes AVPE's choices too (alpha_explore), so
a run's figures differ from this refit."""
VALIDITY_NOISE_VAR = 0.5
"""Label noise variance of V (unchanged)."""


def new_gps(config: GuzhengConfig) -> tuple[ValidityGP, LoudnessGP]:
    """An empty validity GP V and loudness GP D with the configured length scales."""
    scales = length_scales(config)
    return ValidityGP(scales, VALIDITY_SIGNAL_VAR, VALIDITY_NOISE_VAR), LoudnessGP(scales, 1.0, 0.05)


def validity_label(config: GuzhengConfig, r: dict) -> float:
    """V's label of a pluck record: +1 where it was judged valid and its sensed peak force stayed
    within ``max_string_force_n`` (a pluck that overloads the string is no pluck to repeat), else
    -1. The same rule for every policy; the robot senses the force itself."""
    force = r.get("peak_force_n")
    safe = force is None or force <= config.max_string_force_n
    return 1.0 if r["valid"] > 0 and safe else -1.0


BLOCKED_RETRY_CLEARANCE_M = 0.003
"""How much further beside and above the string each retry of a blocked arrival puts the start
pose (m; assumption: about the robot's few-mm model error that put the start pose in the
string, so that a retry or two clears it)."""


MAX_RELEASE_SLOPE = 3.0
"""Largest advance in the pluck direction per unit rise of the sensed path at a release that
the projection's release slide uses (1; the geometry stage's waypoint angle of 0.9 rad gives
about 0.8, a waypoint angle of 0.3 rad about 3.2)."""

ONSET_GATE_SPACINGS = 1.5
"""How far across from the robot's kinesthetic estimate of a note's string (in string spacings)
an onset heard as that note may lie and still move the note's geometry model. Measured on dev
seeds 11 and 12 (session 9's runs): onsets heard as the plucked string's note lie within 0.86
and 0.68 spacings of its estimate (its 1.5 mm kinesthetic error, the bridge displacements and
the arm's few-mm errors), onsets heard as another note either within 1.05 (a neighbour that
really sounded) or 2.3 to 15.8 spacings off (misheard pitches)."""


def along_and_across(head: np.ndarray, bridge: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of a string segment (m): along it, head to bridge, and across it in the
    horizontal plane."""
    u = (bridge - head) / np.linalg.norm(bridge - head)
    n = np.cross([0.0, 0.0, 1.0], u)
    return u, n / np.linalg.norm(n)


def _calibration_force(force_n: float | None) -> float:
    """A pluck's sensed peak finger force (N) for the projection calibration; none (a take
    without a pressure sensor, a record of an older database) counts at its reference force."""
    return FORCE_REF_N if force_n is None else float(force_n)


def record_slope(r: dict) -> float:
    """The release slope of a pluck record (:meth:`GuzhengLearner._release_slope`); records
    written before it was logged use ``cot(rho)``, the commanded path's at its waypoint."""
    if r.get("slope") is not None:
        return float(r["slope"])
    return float(np.clip(1.0 / np.tan(float(r["rho"])), 0.0, MAX_RELEASE_SLOPE))


def was_played(r: dict) -> bool:
    """Whether a record's pluck was played: a blocked arrival (the guarded transit stopped on
    the string before the start pose) never reached its waypoint and made no sound, so it says
    nothing about the primitive's validity, loudness or force (its ~0.03 N is the arm at rest)."""
    return r.get("reason") != BLOCKED


def observe_pluck(config: GuzhengConfig, v: ValidityGP, d: LoudnessGP, r: dict) -> None:
    """Add one pluck record to V (:func:`validity_label`) and D (every primitive shape: AVPE
    explores eta, delta_y, delta_z and rho); only valid ones with a loudness inform D. A
    blocked arrival (:func:`was_played`) informs neither."""
    if not was_played(r):
        return
    x = normalise_record(r, config)
    v.add(x, validity_label(config, r))
    if r["valid"] > 0 and r.get("loudness") is not None:
        d.add(x, float(r["loudness"]))


def force_model_from_records(config: GuzhengConfig, records: list[dict], key: tuple[int, int]) -> ForceModel:
    """The sensed-force model of string and direction ``key`` from every played record
    (:func:`was_played`) with a peak force."""
    f = ForceModel(length_scales(config))
    for r in records:
        if ((r.get("string"), r.get("direction")) == key and r.get("peak_force_n") is not None
                and was_played(r)):
            f.add(normalise_record(r, config), r["delta_y"], r["peak_force_n"])
    return f


def gps_from_records(config: GuzhengConfig, records: list[dict], key: tuple[int, int],
                     phases: tuple[str, ...]) -> tuple[ValidityGP, LoudnessGP]:
    """V and D of string and direction ``key`` from the records of the given phases, in order."""
    v, d = new_gps(config)
    for r in records:
        if r["phase"] in phases and (r["string"], r["direction"]) == key:
            observe_pluck(config, v, d, r)
    return v, d


def random_pluck(config: GuzhengConfig, rng: np.random.Generator) -> tuple[float, float, float, float]:
    """A uniformly random pluck on a string: ``(eta, delta_y m, delta_z m, rho rad)`` in AVPE's
    action space (Fig. 7's random-exploration baseline; it ignores the force model)."""
    eta, dy, dz, rho = from_unit(rng.uniform(0.0, 1.0, 4), config)
    return float(eta), float(dy), float(dz), float(rho)


class PluckDatabase:
    """The pluck records: an append-only :class:`~musician.store.RecordStore` (each record one
    line, written at once). On opening, a bad line is skipped with a warning and the records after
    it are kept; a symlinked database is refused without touching what it points to."""

    def __init__(self, path: Path) -> None:
        self.store = RecordStore(path, check=_check_record)
        self.path = self.store.path
        self.records, _ = self.store.load(repair=True)

    def append(self, record: dict) -> None:
        """Add one record (written to the operating system at once)."""
        self.store.append(record)
        self.records.append(record)

    @property
    def next_index(self) -> int:
        """Index ``i`` of the next record: one past the last (its line number, unless a bad line
        was skipped, whose index is then not reused)."""
        return int(self.records[-1].get("i", len(self.records) - 1)) + 1 if self.records else 0


def _check_record(record: dict) -> str | None:
    """Why a loaded pluck record is unusable, or ``None``."""
    if record.get("phase") == "noise":
        return None if isinstance(record.get("noise"), dict) else "a noise record without 'noise'"
    missing = [k for k in ("phase", "string", "direction", "eta", "delta_y", "delta_z", "rho",
                           "valid") if k not in record]
    return f"missing {', '.join(missing)}" if missing else None


@contextlib.contextmanager
def draws_kept(world: Any) -> Iterator[None]:
    """Plays inside leave the world's random draws as they were: its generator (and seed) are
    put back afterwards, so what follows gets the draws it would get without them (a world
    ``reset(seed=...)`` inside replaces the generator, which is left untouched)."""
    rng, seed = world.rng, world.seed
    try:
        yield
    finally:
        world.rng, world.seed = rng, seed


class GuzhengLearner(Learner):
    """Pluck and Play: explore the strings' geometry, then their valid plucks, then play."""

    def __init__(self, config: GuzhengConfig, instrument: Any, actuator: KukaPlectrum,
                 extractor: GuzhengPercepts) -> None:
        self.config = config
        self.instrument = instrument
        self.actuator = actuator
        self.extractor_ = extractor
        all_strings = measured_strings()
        self.index = {s.key: i for i, s in enumerate(all_strings)}
        self.explored = [self.index[k] for k in config.strings]
        self.midi = {i: all_strings[i].midi for i in range(len(all_strings))}
        self.noise: NoiseFloor | None = None
        self.models: dict[str, tuple[list, list]] = {}
        self.frozen: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.records: list[dict] = []
        self._kin: Kinematics | None = None
        self.calibration = ProjectionCalibration()
        self._prior_frames: dict[int, tuple[np.ndarray, ...]] = {}
        self._takes = 0
        self._seed = 0

    # -- bookkeeping -----------------------------------------------------------------------

    def kinesthetic_prior(self, seed: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Two kinesthetic points per explored string, recorded by the robot's own sensors (so in
        its own, erroneous frame): the measured ends held with an error of
        ``kinesthetic_error_m`` across and up to four times that (centimetres) along the
        string, before the bridges were moved. Other strings keep the measured geometry."""
        rng = np.random.default_rng([int(seed), 7])
        prior = {}
        for i, s in enumerate(measured_strings()):
            up = np.cross(s.direction, s.lateral)
            e = rng.standard_normal((2, 3)) * self.config.kinesthetic_error_m * np.array([4.0, 1.0, 0.6])
            held = [p + a * s.direction + b * s.lateral + c * up
                    for p, (a, b, c) in zip((s.head_m, s.bridge_m), e)]
            if i in self.explored:
                held = list(self.actuator.kinesthetic_reading_m(np.array(held), s.lateral))
            prior[i] = tuple(held)
        return prior

    def use_prior(self, prior: dict[int, tuple[np.ndarray, np.ndarray]]) -> None:
        """Take ``prior`` (per string its kinesthetic head and bridge, m, in the robot's frame)
        as the frames of the projection calibration and of the models' offsets."""
        for i, (head, bridge) in prior.items():
            u, n = along_and_across(head, bridge)
            self._prior_frames[i] = (head, u, n, np.cross(u, n))

    def string_models(self, records: list[dict], prior: dict,
                  only: set[int] | None = None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Current string models from the projected onsets in ``records`` (of the strings in
        ``only``, default all explored). A string's model is fitted to its own onsets: plucks of
        that string heard as its note. An onset heard as another note says only that the
        plucked string is elsewhere: a string without onsets of its own but whose plucks sounded
        a neighbour is moved to one string spacing beyond that neighbour's onsets. Onsets far
        across from the kinesthetic estimate of their note's string (:meth:`near_own_estimate`)
        count for neither.

        A neighbour's onset does not move the neighbour's model: the projection assumes that
        the plectrum released the string it aimed at, ``delta_y`` past it, and a neighbour met
        on the way is released elsewhere (dev seed 11, A4's onsets from plucks of F#4 outwards
        and of B4 inwards: 8 mm on one side of A4's estimate and 10 mm on the other, more than a
        spacing apart; fitted with A4's three own onsets they moved its model 9 mm over, and its
        plucks then sounded its neighbours)."""
        points: dict[int, list] = {}
        wrong: dict[int, list] = {}
        for r in records:
            if r.get("projection") is None or r.get("note") is None:
                continue
            if not self.near_own_estimate(int(r["note"]), r["projection"], prior):
                continue  # misheard, or sounded far from the string of that note: no evidence
            if r["note"] == self.midi.get(r.get("string")):
                points.setdefault(int(r["note"]), []).append(self._fit_point(r))
            else:
                wrong.setdefault(int(r["string"]), []).append((r["projection"], int(r["note"])))
        out = {}
        for i in (self.explored if only is None else only):
            pts = np.asarray(points.get(self.midi[i], []), float).reshape(-1, 3)
            head, bridge = prior[i]
            if len(pts) == 0 and wrong.get(i):
                head, bridge = self._beyond_neighbour(i, wrong[i], prior)
            rng = np.random.default_rng([self._seed, 11, i, len(pts)])
            out[i] = string_segment(pts, head, bridge, self.config.ransac_threshold_m, rng)
        return out

    def _fit_point(self, r: dict) -> list:
        """The point (m) that an own onset adds to its string's line fit: its projection, or with
        ``config.geometry_model_deoffset`` and a recorded ``model_across`` (geometry plucks) the
        projection moved back across by the commanding model's offset from the prior."""
        if not self.config.geometry_model_deoffset or r.get("model_across") is None:
            return r["projection"]
        s = int(r["string"])
        if s not in self._prior_frames:
            return r["projection"]
        n = self._prior_frames[s][2]
        return (np.asarray(r["projection"], float) - float(r["model_across"]) * n).tolist()

    def model_across_m(self, s: int, eta: float) -> float | None:
        """Across offset (m) of the robot's current model of string ``s`` from its kinesthetic
        prior at ``eta`` along the model, on the prior's across axis (None without a prior)."""
        if s not in self._prior_frames:
            return None
        head, u, _, _, length = self.actuator.string_frame(s)
        point = head + float(eta) * length * u
        p_head, _, p_n, _ = self._prior_frames[s]
        return float(np.dot(point - p_head, p_n))

    def near_own_estimate(self, note: int, point: Any, prior: dict) -> bool:
        """Whether a projected onset heard as ``note`` lies within ``ONSET_GATE_SPACINGS`` string
        spacings across from the robot's own kinesthetic estimate (``prior``) of that note's
        string, the spacing being the prior's distance to the nearer neighbour. Farther out it
        is nearer to another string than to its note's: a misheard pitch (dev seed 11: E5 heard
        as A4 43 mm from A4's estimate moved A4's model three strings over, for good) or a
        sound from elsewhere, and it may not move the note's model. An unknown note passes."""
        j = next((k for k, m in self.midi.items() if m == note and k in prior), None)
        if j is None:
            return True
        head, bridge = prior[j]
        _, n = along_and_across(head, bridge)
        mid = 0.5 * (head + bridge)
        spacings = [abs(float(np.dot(0.5 * (prior[k][0] + prior[k][1]) - mid, n)))
                    for k in (j - 1, j + 1) if k in prior]
        if not spacings:
            return True
        across = abs(float(np.dot(np.asarray(point, float) - head, n)))
        return across <= ONSET_GATE_SPACINGS * min(spacings)

    def _beyond_neighbour(self, i: int, wrong: list, prior: dict) -> tuple[np.ndarray, np.ndarray]:
        """The prior segment of string ``i`` moved sideways to one spacing (the prior's distance
        between the two strings) beyond the onsets of the neighbour it hit instead."""
        head, bridge = prior[i]
        u, n = along_and_across(head, bridge)
        by_note: dict[int, list] = {}
        for p, note in wrong:
            by_note.setdefault(note, []).append(p)
        note, pts = max(by_note.items(), key=lambda kv: len(kv[1]))
        j = next((k for k, m in self.midi.items() if m == note), None)
        if j is None or j not in prior:
            return head, bridge
        mid_i = 0.5 * (prior[i][0] + prior[i][1])
        mid_j = 0.5 * (prior[j][0] + prior[j][1])
        spacing = float(np.dot(mid_i - mid_j, n))
        hit = np.mean(np.asarray(pts, float), axis=0)
        lateral = float(np.dot(hit - head, n)) + spacing
        shift = (lateral - 0.0) * n
        return head + shift, bridge + shift

    def _set_actuator(self, segments: dict) -> None:
        for i, (head, bridge) in segments.items():
            self.actuator.set_string(i, head, bridge)

    # -- one pluck -------------------------------------------------------------------------

    def _pluck(self, world: Any, db: PluckDatabase, cmd: PluckCommand, phase: str,
               extra: dict | None = None) -> dict:
        index = db.next_index
        # the take's index among every take of the run directory (earlier sessions' included):
        # the evaluator finds its ground truth by it after a resume (``take`` counts this process's)
        run_take = getattr(world, "takes_in_run", None)
        record, take_index = self._play_alone(world, cmd, phase, [self._seed, index])
        record.update({"i": index, "take": take_index, **(extra or {})})
        if run_take is not None:
            record["run_take"] = int(run_take)
            record["world_seed"] = int(world.seed)  # matches the take's truth line after a resume
        db.append(record)
        return record

    def _play_alone(self, world: Any, cmd: PluckCommand, phase: str, entropy: list[int]
                    ) -> tuple[dict, int]:
        """Play one pluck as its own short take (the world reset with a seed drawn from
        ``entropy``) and judge it with the robot's own ears; returns the record (without
        ``i``/``take``) and the take's index."""
        if self.guards(phase):
            cmd = dataclasses.replace(cmd, guard_n=self.guard_n)
        world.reset(seed=int(np.random.SeedSequence(entropy).generate_state(1)[0]))
        array = cmd.array()
        duration = self.actuator.command_duration_s(array) + TAIL_S
        take = world.perform([(0.0, array)], duration_s=duration)
        take_index = self._takes
        self._takes += 1
        return self._judge(take, cmd, phase), take_index

    def _judge(self, take: Take, cmd: PluckCommand, phase: str) -> dict:
        onsets = analyse(take.audio.samples, take.audio.sample_rate, self.config, self.noise)
        outcome = validate(take, onsets, self.midi[cmd.string], self.config.tactile_threshold,
                           self.config.onset_window_s)
        projection = tip = slope = None
        pressure = np.asarray(take.sensors.get("pressure", [1.0]), float)
        peak = round(float(pressure.max() - 1.0), 3) if len(pressure) else None
        if outcome.note is not None and outcome.n_onsets == 1 and outcome.tactile_index is not None:
            tip = self.kinematics.tip_m(self._joints_at(take, outcome.tactile_index))
            if self.config.calibration_release_slide:
                slope = self._release_slope(take, outcome.tactile_index, cmd)
            projection = self._project(cmd.string, cmd.direction, cmd.delta_y_m, tip,
                                       cmd.delta_z_m, cmd.rho_rad, _calibration_force(peak),
                                       slope).tolist()
            tip = np.round(tip, 6).tolist()
        return {"phase": phase, "string": cmd.string, "direction": cmd.direction, "eta": cmd.eta,
                "delta_y": cmd.delta_y_m, "delta_z": cmd.delta_z_m, "rho": cmd.rho_rad,
                "peak_force_n": peak,
                "valid": outcome.valid, "note": outcome.note, "loudness": outcome.loudness_db,
                "projection": projection, "tip": tip, "reason": outcome.reason,
                **({"slope": round(slope, 4)} if slope is not None else {}),
                "onsets": [[round(o.time_s, 4), o.midi] for o in onsets],
                **({"start_clearance": cmd.start_clearance_m} if cmd.start_clearance_m else {})}

    @property
    def guard_n(self) -> float:
        """The force guard of the learner's own plucks (N)."""
        return self.config.force_guard_share * self.config.max_string_force_n

    def guards(self, phase: str) -> bool:
        """Whether plucks of ``phase`` carry the force guard: all of the learner's own choices,
        not the uniformly random plucks of the baseline and test stages."""
        return phase not in ("baseline", "test")

    def _frame(self, s: int) -> tuple[np.ndarray, ...]:
        """``(head, u, n, w)`` of the robot's prior model of string ``s`` (else its current one)."""
        if s in self._prior_frames:
            return self._prior_frames[s]
        head, u, n, w, _ = self.actuator.string_frame(s)
        return head, u, n, w

    def _project(self, s: int, direction: int, delta_y_m: float, tip: np.ndarray,
                 delta_z_m: float, rho_rad: float, force_n: float,
                 slope: float | None = None) -> np.ndarray:
        """The sensed tip at a release projected onto the string at rest (current calibration;
        ``force_n`` the sensed peak finger force, N; ``slope`` the sensed path's advance in the
        pluck direction per unit rise at the release, :meth:`_release_slope`)."""
        head, u, n, w = self._frame(s)
        if not self.config.calibration_release_slide:
            slope = None
        return self.calibration.project(tip, direction, delta_y_m, n, w, delta_z_m, rho_rad, force_n,
                                        slope=slope, string=s, head=head, u=u)

    def _release_slope(self, take: Take, index: float, cmd: PluckCommand) -> float:
        """How far the sensed tip advances in the pluck direction per metre it rises at the
        detected release (1): the tangent of the sensed path, from the sensed tips half a sensor
        sample either side of the release, in the frame of the robot's prior model of the string.
        Its own path, known to the robot; ``cot(rho)`` when the path does not rise there."""
        _, _, n, w = self._frame(cmd.string)
        before = self.kinematics.tip_m(self._joints_at(take, max(0.0, index - 0.5)))
        after = self.kinematics.tip_m(self._joints_at(take, index + 0.5))
        v = after - before
        rise = float(v @ w)
        if rise <= 1e-5:
            return float(np.clip(1.0 / np.tan(cmd.rho_rad), 0.0, MAX_RELEASE_SLOPE))
        return float(np.clip(cmd.direction * float(v @ n) / rise, 0.0, MAX_RELEASE_SLOPE))

    def _fit_calibration(self, records: list[dict], avpe: bool = False) -> None:
        """Refit the projection calibration from the validated onsets in ``records``
        (:func:`~musician_guzheng_pr2.calibration.fit_calibration`). ``avpe``: the AVPE stage's
        fit, which adds the second-order waypoint and height terms when
        ``config.calibration_waypoint_terms`` is on (the geometry stage's fixed waypoint leaves
        them at 0, so its fit, and every string model, is the one without them)."""
        used = [r for r in records if r.get("tip") is not None and r["valid"] > 0]
        samples = [(int(r["string"]), int(r["direction"]), float(r["delta_y"]), np.asarray(r["tip"]),
                    float(r["delta_z"]), float(r["rho"]), _calibration_force(r.get("peak_force_n")))
                   for r in used]
        if not self.config.calibration_force_term:
            samples = [sample[:6] for sample in samples]  # every onset at the reference force: h = 0
        frames = {i: self._frame(i) for i in self.explored}
        slopes = ([record_slope(r) for r in used] if self.config.calibration_release_slide else None)
        self.calibration = fit_calibration(samples, frames,
                                           avpe and self.config.calibration_waypoint_terms,
                                           slopes=slopes, geometry_rho_rad=self.config.rho_rad)

    def _recalibrate(self, records: list[dict]) -> None:
        """Refit the projection calibration from the validated geometry onsets in ``records``
        and re-project every onset of ``records`` with it (in memory; the database keeps what was
        known at the time)."""
        self._fit_calibration(records)
        for r in records:
            if r.get("tip") is not None:
                r["projection"] = self._project(int(r["string"]), int(r["direction"]),
                                                float(r["delta_y"]), np.asarray(r["tip"]),
                                                float(r["delta_z"]), float(r["rho"]),
                                                _calibration_force(r.get("peak_force_n")),
                                                record_slope(r)).tolist()

    @staticmethod
    def _joints_at(take: Take, index: float) -> np.ndarray:
        """Sensed joint angles at a fractional sensor sample index (linear interpolation)."""
        n_samples = len(take.sensors["q0"])
        lo = int(np.clip(np.floor(index), 0, n_samples - 1))
        hi = min(lo + 1, n_samples - 1)
        frac = float(np.clip(index - lo, 0.0, 1.0))
        return np.array([(1 - frac) * take.sensors[f"q{j}"][lo] + frac * take.sensors[f"q{j}"][hi]
                         for j in range(7)])

    @property
    def kinematics(self) -> Kinematics:
        """The robot's own forward kinematics (built on first use)."""
        if self._kin is None:
            self._kin = Kinematics(self.actuator)
        return self._kin

    # -- exploration -----------------------------------------------------------------------

    def explore(self, world: Any, target: Target, context: RunContext) -> list[dict]:
        """Run (or resume) every stage; returns the pluck records."""
        c = self.config
        self._seed = int(context.seed)
        db = PluckDatabase(Path(context.workdir) / DB_NAME)
        self._session_start = len(db.records)
        if db.records:
            log.info("resuming from %d pluck records", len(db.records))
        noise_rec = next((r for r in db.records if r["phase"] == "noise"), None)
        if noise_rec is None:
            world.reset(seed=self._seed)
            take = world.perform([], duration_s=1.0)
            self._takes += 1
            noise_rec = {"phase": "noise", "i": db.next_index, "noise": NoiseFloor.measure(
                take.audio.samples, take.audio.sample_rate, c).to_dict()}
            db.append(noise_rec)
        self.noise = NoiseFloor.from_dict(noise_rec["noise"])
        self.extractor_ = GuzhengPercepts(c, self.noise)
        prior = self.kinesthetic_prior(self._seed)
        self.use_prior(prior)
        geometry = round(c.geometry_valid_plucks * 1.3)  # about as many records as that stage makes
        total = (geometry + self.avpe_budget(geometry)
                 + len(c.focus_strings) * 2 * (c.focus_plucks + c.baseline_plucks + c.test_plucks)
                 + len(self.explored) * c.target_levels)
        with context.progress.task("plucking", total=total) as advance:
            self._geometry(world, db, prior, advance)
            geometry_records = [r for r in db.records if r["phase"] == "geometry"]
            self._recalibrate(geometry_records)
            self.frozen = self.string_models(geometry_records, prior)
            self._set_actuator(self.frozen)
            self._avpe(world, db, advance)
            self._baseline_and_test(world, db, advance)
            self._fit_models(db.records)
            self._targets(world, db, advance)
        self.records = db.records
        return db.records

    def _geometry(self, world: Any, db: PluckDatabase, prior: dict, advance: Any) -> None:
        c = self.config
        recs = [r for r in db.records if r["phase"] == "geometry"]
        self._recalibrate(recs)
        self._set_actuator(self.string_models(recs, prior))
        valid = sum(1 for r in recs if r["valid"] > 0 and r.get("retry", 0) >= 0)
        per_string = {i: sum(1 for r in recs if r["string"] == i and r.get("retry", 0) == 0) for i in self.explored}
        evidence = {i: sum(1 for r in recs if r.get("note") == self.midi[i] and r["valid"] > 0)
                    + 0.3 * per_string[i] for i in self.explored}
        pending = recs[-1] if recs and recs[-1]["valid"] < 0 and recs[-1].get("retry", 0) < c.retries else None
        current = self.actuator.string_frame(recs[-1]["string"])[0] if recs else measured_strings()[self.explored[0]].head_m
        while valid < c.geometry_valid_plucks and len(recs) < c.geometry_max_plucks:
            rng = np.random.default_rng([self._seed, 3, len(db.records)])
            if pending is not None:
                cmd = self.retry(pending)
                retry = pending.get("retry", 0) + 1
            else:
                mids = np.array([self.actuator.string_frame(i)[0] + 0.5 * self.actuator.string_frame(i)[4]
                                 * self.actuator.string_frame(i)[1] for i in self.explored])
                ev = np.array([evidence[i] for i in self.explored])
                probs = string_distribution(mids, current, ev, c.distance_scale_m)
                s = self.explored[int(rng.choice(len(self.explored), p=probs))]
                per_string[s] += 1
                eta = ETA_RANGE[0] + (ETA_RANGE[1] - ETA_RANGE[0]) * halton(per_string[s] + 7 * s, 2)
                # alternate the directions on each string: inward and outward onsets together are
                # what identifies the projection calibration (calibration.py)
                ins = sum(1 for r in recs if r["string"] == s and r["direction"] > 0)
                outs = sum(1 for r in recs if r["string"] == s and r["direction"] < 0)
                direction = (1 if rng.random() < 0.5 else -1) if ins == outs else (1 if ins < outs else -1)
                cmd = PluckCommand(s, direction, eta, c.delta_y_m, c.delta_z_m, c.rho_rad)
                retry = 0
            extra: dict = {"retry": retry}
            if c.geometry_model_deoffset:
                across = self.model_across_m(cmd.string, cmd.eta)
                if across is not None:
                    extra["model_across"] = round(across, 7)
            rec = self._pluck(world, db, cmd, "geometry", extra)
            advance(1)
            recs.append(rec)
            current = self.actuator.string_frame(cmd.string)[0]
            if retry == 0:
                evidence[cmd.string] += 0.3
            if rec["valid"] > 0:
                valid += 1
            if rec.get("note") is not None and rec.get("projection") is not None:
                touched = {i for i in self.explored if self.midi[i] == rec["note"]} | {cmd.string}
                if rec["valid"] > 0:
                    for i in touched:
                        if self.midi[i] == rec["note"]:
                            evidence[i] += 1
                self._recalibrate(recs)
                self._set_actuator(self.string_models(recs, prior, touched))
            pending = rec if rec["valid"] < 0 and retry < c.retries else None

    def retry(self, rec: dict) -> PluckCommand:
        """IV-G's heuristic: on a missing onset lower the waypoint and move it along the pluck
        direction; on an invalid onset rotate rho upwards and move the waypoint back. A blocked
        arrival (the guarded transit stopped on a string: the string is nearer or higher than
        the model, not out of reach) goes the other way, shallower and back, and its start pose
        goes ``BLOCKED_RETRY_CLEARANCE_M`` further beside and above the string, so that the
        transit can stop short of it; the other retries keep the start pose of the pluck."""
        dy, dz, rho = rec["delta_y"], rec["delta_z"], rec["rho"]
        clearance = float(rec.get("start_clearance", 0.0))
        if rec["reason"] == BLOCKED:
            dy, dz = dy - 0.0015, dz + 0.001
            clearance += BLOCKED_RETRY_CLEARANCE_M
        elif rec["reason"] in ("no tactile pluck", "no onset"):
            dy, dz = dy + 0.0015, dz - 0.001
        else:
            dy, rho = dy - 0.0015, rho + 0.15
        c = self.config
        lo, hi = c.delta_y_min_m, c.delta_y_max_m
        return PluckCommand(rec["string"], rec["direction"], rec["eta"], float(np.clip(dy, lo, hi)),
                            float(np.clip(dz, c.delta_z_min_m, c.delta_z_max_m)),
                            float(np.clip(rho, c.rho_min_rad, c.rho_max_rad)),
                            start_clearance_m=float(min(clearance, MAX_START_CLEARANCE_M)))

    def _candidates(self, rng: np.random.Generator, force: ForceModel | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Monte Carlo candidates ``(unit inputs, primitives)``, only those the force model
        predicts safe (``mean + 2 std < safety_margin * max_string_force_n``)."""
        c = self.config
        U = rng.uniform(0.0, 1.0, (c.mc_candidates, 4))
        A = from_unit(U, c)
        if force is not None:
            safe = force.upper_n(U, A[:, 1]) < c.safety_margin * c.max_string_force_n
            if not safe.any():  # keep the gentlest candidate rather than none
                safe = A[:, 1] <= A[:, 1].min()
            U, A = U[safe], A[safe]
        return U, A

    def _next_avpe(self, v: ValidityGP, d: LoudnessGP, rng: np.random.Generator
                   ) -> tuple[float, float, float, float]:
        X, A = self._candidates(rng, getattr(self, "_force_now", None))
        validity = v.validity(X)
        _, std = d.predict(X)
        ok = validity > self.config.alpha_explore
        k = int(np.argmax(np.where(ok, std, -np.inf))) if ok.any() else int(np.argmax(validity))
        return tuple(float(a) for a in A[k])

    def _avpe(self, world: Any, db: PluckDatabase, advance: Any) -> None:
        c = self.config
        phases = ("geometry",) + AVPE_PHASES
        gps = {(i, d): gps_from_records(self.config, db.records, (i, d), phases) for i in self.explored for d in (1, -1)}
        own = [r for r in db.records if r["phase"] in phases]
        self._force = {(i, d): force_model_from_records(c, own, (i, d)) for i in self.explored for d in (1, -1)}
        counts = {i: sum(1 for r in db.records if r["phase"] in AVPE_PHASES and r["string"] == i)
                  for i in self.explored}
        done = sum(1 for r in db.records if r["phase"] == "avpe")
        previous = [r for r in db.records if r["phase"] == "avpe"]
        # AVPE's plucks vary delta_z and rho: their validated onsets teach the calibration how the
        # release point moves with them; each onset is projected with the onsets before it
        self._calibration_records = list(own)
        self._fit_calibration(self._calibration_records, avpe=True)
        last = previous[-1]["string"] if previous else None
        budget = self.avpe_budget(sum(1 for r in db.records if r["phase"] == "geometry"))
        while done < budget:
            rng = np.random.default_rng([self._seed, 5, len(db.records)])
            s = self.avpe_string(counts, last, rng)
            direction = 1 if rng.random() < 0.5 else -1
            self._avpe_pluck(world, db, gps, s, direction, rng, "avpe")
            counts[s] += 1
            done += 1
            last = s
            advance(1)
        for key in c.focus_strings:
            s = self.index[key]
            for direction in (1, -1):
                while sum(1 for r in db.records if r["phase"] in AVPE_PHASES
                          and (r["string"], r["direction"]) == (s, direction)) < c.focus_plucks:
                    rng = np.random.default_rng([self._seed, 5, len(db.records)])
                    self._avpe_pluck(world, db, gps, s, direction, rng, "focus")
                    advance(1)

    def avpe_budget(self, geometry_plucks: int) -> int:
        """How many AVPE plucks the V-C stage makes after a geometry stage of ``geometry_plucks``
        records: ``avpe_plucks`` when set, else ``vc_plucks - geometry_plucks`` (the paper's 1300
        V-C plucks in all, Fig. 8), at least 0."""
        c = self.config
        if c.avpe_plucks is not None:
            return int(c.avpe_plucks)
        return max(0, int(c.vc_plucks) - int(geometry_plucks))

    def avpe_string(self, counts: dict[int, int], last: int | None, rng: np.random.Generator) -> int:
        """The string of AVPE's next pluck over the whole instrument (V-C), drawn from IV-G's
        shaped distribution (``string_distribution``): strings near the one last plucked
        (``last``; None: the first explored string) and strings with few AVPE plucks so far
        (``counts``, per explored string) are preferred. Distances run from the head of the last
        string's frozen model to every model's middle, or middle to middle with
        ``avpe_distance_from = "middle"``."""
        mids = np.array([self.frozen[i][0] * 0.5 + self.frozen[i][1] * 0.5 for i in self.explored])
        last = self.explored[0] if last is None else last
        current = (mids[self.explored.index(last)] if self.config.avpe_distance_from == "middle"
                   else self.frozen[last][0])
        probs = string_distribution(mids, current, np.array([counts[i] for i in self.explored]),
                                    self.config.distance_scale_m)
        return self.explored[int(rng.choice(len(self.explored), p=probs))]

    def next_pluck(self, v: ValidityGP, d: LoudnessGP, rng: np.random.Generator
                   ) -> tuple[float, float, float, float]:
        """Where ``(eta, delta_y m, delta_z m, rho rad)`` the next exploration pluck goes, given
        the string's current V and D: AVPE's choice (IV-H) among the candidates the force model
        predicts safe. Baseline learners override it."""
        return self._next_avpe(v, d, rng)

    def _avpe_pluck(self, world: Any, db: PluckDatabase, gps: dict, s: int, direction: int,
                    rng: np.random.Generator, phase: str) -> None:
        v, d = gps[(s, direction)]
        force = self._force[(s, direction)]
        self._force_now = force
        eta, dy, dz, rho = self.next_pluck(v, d, rng)
        c = self.config
        rec = self._pluck(world, db, PluckCommand(s, direction, eta, dy, dz, rho), phase)
        if rec.get("tip") is not None and rec["valid"] > 0:
            self._calibration_records.append(rec)
            self._fit_calibration(self._calibration_records, avpe=True)
        observe_pluck(c, v, d, rec)
        if rec.get("peak_force_n") is not None and was_played(rec):
            force.add(normalise_record(rec, c), rec["delta_y"], rec["peak_force_n"])

    def _baseline_and_test(self, world: Any, db: PluckDatabase, advance: Any) -> None:
        c = self.config
        for phase, count in (("baseline", c.baseline_plucks), ("test", c.test_plucks)):
            for key in c.focus_strings:
                s = self.index[key]
                for direction in (1, -1):
                    while sum(1 for r in db.records if r["phase"] == phase
                              and (r["string"], r["direction"]) == (s, direction)) < count:
                        rng = np.random.default_rng([self._seed, 9, len(db.records)])
                        eta, dy, dz, rho = random_pluck(c, rng)
                        self._pluck(world, db, PluckCommand(s, direction, eta, dy, dz, rho), phase)
                        advance(1)

    def _targets(self, world: Any, db: PluckDatabase, advance: Any) -> None:
        c = self.config
        for s in self.explored:
            lo, hi = self.loudness_range(s)
            levels = np.linspace(lo, hi, c.target_levels) if c.target_levels > 1 else np.array([0.5 * (lo + hi)])
            for k, level in enumerate(levels):
                if any(r["phase"] == "target" and r["string"] == s and r.get("level") == k for r in db.records):
                    continue
                cmd = self.choose(s, float(level), np.random.default_rng([self._seed, 13, s, k]))
                self._pluck(world, db, cmd, "target", {"target_db": float(level), "level": k})
                advance(1)

    # -- models and playing ----------------------------------------------------------------

    def _fit_models(self, records: list[dict]) -> None:
        phases = ("geometry",) + AVPE_PHASES
        self.models = {}
        self.force_models: dict[str, ForceModel] = {}
        own = [r for r in records if r.get("phase") in phases + ("target",)]
        for s in self.explored:
            for d in (1, -1):
                v, g = gps_from_records(self.config, records, (s, d), phases)
                self.models[f"{s}:{d}"] = (v, g)
                self.force_models[f"{s}:{d}"] = force_model_from_records(self.config, own, (s, d))

    def fit(self, experience: Any, context: RunContext) -> None:
        """Fit the final V and D of every explored string and direction from the records."""
        if experience:
            self.records = list(experience)
        self._fit_models(self.records)

    def _feasible(self, s: int, rng: np.random.Generator) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Per direction: the safe candidates predicted valid above ``alpha_play`` (primitives
        ``(eta, delta_y, delta_z, rho)`` per row) and their predicted loudness. A direction in
        which no pluck of the string was valid is left out: its D has no data and predicts its
        0 dB prior, which made the explored range of such a string start at 0 dB (dev seed 10:
        D4 and B5 outwards only, targets of 0 and 15 dB, one played 21 dB too loud)."""
        return [(d, A, mean) for d, A, mean, _, _ in
                self.sounded_directions(s, self.melody_candidates(s, rng))]

    def sounded_directions(self, s: int, candidates: list[tuple]) -> list[tuple]:
        """The entries of ``candidates`` (per direction, as :meth:`melody_candidates` gives them)
        whose direction has a valid pluck of string ``s``: its loudness GP D has data."""
        return [entry for entry in candidates if self.models[f"{s}:{entry[0]}"][1].n > 0]

    def melody_candidates(self, s: int, rng: np.random.Generator
                          ) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """:meth:`_feasible` with the loudness GP's posterior std (dB) and the predicted validity
        of each candidate. A direction with no valid pluck is kept here: the melody's surest
        pluck weighs its validity, and :meth:`plan` leaves it out of the string's range."""
        out = []
        for d in (1, -1):
            v, g = self.models[f"{s}:{d}"]
            X, A = self._candidates(rng, self.force_models.get(f"{s}:{d}"))
            validity = v.validity(X)
            ok = validity > self.config.alpha_play
            if ok.sum() < MIN_FEASIBLE and len(validity) >= MIN_FEASIBLE:
                # little explored: the most certainly valid candidates rather than none
                ok = validity >= np.sort(validity)[-MIN_FEASIBLE]
            mean, std = g.predict(X)
            out.append((d, A[ok], mean[ok], std[ok], validity[ok]))
        return out

    def loudness_range(self, s: int) -> tuple[float, float]:
        """The explored loudness range of string ``s``: 1st to 99th percentile of D over the safe
        plucks predicted valid with probability above ``alpha_play``."""
        means = [m for _, _, m in self._feasible(s, np.random.default_rng([self._seed, 29, s]))]
        values = np.concatenate(means) if means else np.zeros(0)
        if len(values) == 0:  # no direction with a valid pluck: the heard loudness, else 30 dB
            loud = [r["loudness"] for r in self.records if r.get("string") == s and r.get("valid", 0) > 0]
            values = np.asarray(loud if loud else [30.0], float)
        return float(np.percentile(values, 1)), float(np.percentile(values, 99))

    def choose(self, s: int, level_db: float, rng: np.random.Generator) -> PluckCommand:
        """argmin (D - psi)^2 + w std(D)^2 subject to V > alpha_play over Monte Carlo candidates
        (V-C: ``w = target_std_weight = 0``, D's mean alone)."""
        w = np.sqrt(self.config.target_std_weight)
        feasible = [(d, A, mean, w * std) for d, A, mean, std, _ in
                    self.sounded_directions(s, self.melody_candidates(s, rng))]
        best = surest_pluck(feasible, level_db)
        c = self.config
        if best is None:
            return PluckCommand(s, 1, 0.5, c.delta_y_m, c.delta_z_m, c.rho_rad, self.guard_n)
        eta, dy, dz, rho = (float(a) for a in best[1])
        return PluckCommand(s, best[0], eta, dy, dz, rho, self.guard_n)

    def _string_for(self, pitch: int) -> int | None:
        for s in self.explored:
            if self.midi[s] == pitch:
                return s
        same = [s for s in self.explored if (self.midi[s] - pitch) % 12 == 0]
        if same:
            return min(same, key=lambda s: abs(self.midi[s] - pitch))
        return None

    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """Plucks for the target notes: their relative dynamics (heard loudness, else MIDI
        velocity; see dynamics.py) map linearly onto one loudness scale for the melody's strings
        (in unweighted dB, its soft end raised to what is surely sounded); each note is played
        by the surest pluck of its level (loudness and validity GPs), started its learnt sound
        latency early (performance.py), and, with ``DAMPING_TOUCHES``, the previous string is
        stopped by a damping touch where the arm has the time; notes of unexplored strings move
        by octaves to an explored string.
        Notes of unknown pitch are skipped; TargetError for a target with no note of known pitch
        or with a pitch no string has."""
        pitched = tuple(n for n in target.percepts if n.pitch is not None)
        if target.percepts and not pitched:
            raise TargetError("no note of the target has a known pitch",
                              hint="give a melody the guzheng's strings can play")
        playable = [p for p in range(128) if self.instrument.playable(p)]  # every octave
        notes = list(require_playable(Target(target.audio, pitched, target.source), playable,
                                      "the guzheng"))
        if not self.models:
            return []
        places = relative_dynamics(notes)  # heard loudness, or MIDI velocity (dynamics.py)
        skipped: set[int] = set()
        strings = {int(n.pitch): self._string_for(int(n.pitch)) for n in notes}
        candidates = {s: self.melody_candidates(s, np.random.default_rng([self._seed, 29, s]))
                      for s in set(strings.values()) if s is not None}
        explored = {s: explored_range(self.sounded_directions(s, f))
                    for s, f in candidates.items()}  # D with data only
        ranges = {s: r or self.loudness_range(s) for s, r in explored.items()}
        weight = {s: string_weight_db(self.midi[s]) for s in candidates}  # dBA less dB
        # one scale for the melody (performance.py), set by the strings whose range was explored
        # (a string without one falls back to its recorded plucks' percentiles, or a single
        # point: it would stretch the whole scale), by all strings only if none was
        scale = soft_end_raised(unweighted_scale({s: r for s, r in explored.items() if r} or ranges,
                                                 weight),
                                 self.config.melody_soft_end_raise_db)  # no softer than surely sounded
        self._latency = SoundLatency.fit(self.records, self._record_duration_s, SOUND_LATENCY_S)
        self._to_play: list[dict] = []  # per note: its index, string, level (dBA), onset (s), high end
        self.dressed: list[dict] = []  # per dress rehearsal: the notes' heard offsets (s)
        self._picked_db: dict[int, float] = {}  # note index -> its pluck's rehearsal loudness
        self.rehearsed: list[dict] = []
        commands: list[PluckCommand] = []
        rung: dict[int, tuple[float, float]] = {}  # string -> (onset s, level dBA) of its last note
        for k, note in enumerate(notes):
            s = strings[int(note.pitch)]
            if s is None:
                if int(note.pitch) not in skipped:
                    log.warning("note %s has no explored string of its pitch class; skipped", note.pitch)
                    skipped.add(int(note.pitch))
                continue
            scaled = note_level_dba(places[k], scale, ranges[s], weight[s])
            # raised above what its string still rings at from its last note, if REPLUCK_FLOOR
            level = (heard_level_db(scaled, rung.get(s), float(note.onset_s), ranges[s][1])
                     if REPLUCK_FLOOR else scaled)
            rung[s] = (float(note.onset_s), level)
            self._to_play.append({"k": k, "string": s, "level": level, "scaled": scaled,
                                  "place": float(places[k]),
                                  "onset": float(note.onset_s), "high": ranges[s][1]})
            commands.append(self._note_pluck(s, level, k))
        self._planned_plan = self._schedule(commands)
        return self._planned_plan

    def _note_pluck(self, s: int, level_db: float, k: int) -> PluckCommand:
        """The surest pluck (performance.surest_pluck) of string ``s`` at ``level_db`` (dBA) over
        note ``k``'s Monte Carlo candidates under the current V and D."""
        chosen = surest_pluck(self.melody_candidates(s, np.random.default_rng([self._seed, 31, k])), level_db)
        return (PluckCommand(s, chosen[0], *(float(a) for a in chosen[1]), self.guard_n)
                if chosen is not None else self.choose(s, level_db, np.random.default_rng([self._seed, 31, k])))

    def _schedule(self, commands: list[PluckCommand]) -> list[tuple[float, Any]]:
        """The take's plan for the notes of :meth:`plan` (``self._to_play``) played by
        ``commands``: each pluck started its learnt sound latency before its note, no earlier than
        the arm is free; fills ``self.planned``."""
        plan: list[tuple[float, Any]] = []
        self.planned = []
        next_free = 0.0
        previous: PluckCommand | None = None
        for note, cmd in zip(self._to_play, commands):
            s, level = note["string"], note["level"]
            array = cmd.array()
            duration = self.actuator.command_duration_s(array)
            sounds_after = self._latency.predict_s(duration, {"delta_y": cmd.delta_y_m, "delta_z": cmd.delta_z_m,
                                                              "rho": cmd.rho_rad, "direction": cmd.direction})
            start = max(next_free, note["onset"] - sounds_after - note.get("shift_s", 0.0))
            if DAMPING_TOUCHES and previous is not None and previous.string != s:
                touch = self._damping_touch(previous)
                when = touch_start_s(next_free, start, self.actuator.command_duration_s(touch.array()))
                if when is not None:  # stop the previous string before this note is plucked
                    plan.append((when, touch.array()))
            previous = cmd
            plan.append((start, array))
            self.planned.append({"pitch": self.midi[s], "target_db": level, "start_s": start,
                                 "raised_db": level - note["scaled"],
                                 **({"rehearsed_db": self._picked_db[note["k"]]}
                                    if note["k"] in self._picked_db else {})})
            next_free = start + duration + 0.05
        return plan

    def rehearse(self, world: Any) -> list[PluckCommand]:
        """Try each note of the last :meth:`plan` alone before the take (rehearsal.py), at most
        ``melody_rehearsals`` times: its surest pluck under copies of V and D that every
        rehearsal pluck so far has been added to, until one is heard within
        ``REHEARSAL_TOLERANCE_DB`` of the note's level. Returns, per note, the tried pluck heard
        nearest its level (the surest pluck under the updated models where none was valid);
        the records are kept in ``self.rehearsed``. The learner's own models are left as they
        were (the exploration's figures do not see the rehearsal)."""
        c = self.config
        saved = self.models
        keys = {f"{n['string']}:{d}" for n in self._to_play for d in (1, -1)}
        self.models = {key: (copy.deepcopy(m) if key in keys else m) for key, m in saved.items()}
        self.rehearsed, self._picked_db, self.dressed = [], {}, []
        for note in self._to_play:  # a dress rehearsal of an earlier take changed these
            note["level"] = note.setdefault("planned_level", note["level"])
            note.pop("shift_s", None)
        commands: list[PluckCommand] = []
        firsts = 0  # rehearsal plucks played so far, repeats not counted
        try:
            for note in self._to_play:
                s, level, k = note["string"], note["level"], note["k"]
                tried: list[tuple[PluckCommand, dict]] = []
                for attempt in range(c.melody_rehearsals):
                    cmd = self._note_pluck(s, level, k)
                    record, take = self._play_alone(world, cmd, "rehearsal",
                                                    [self._seed, REHEARSAL_SEED, firsts])
                    firsts += 1  # a soft note's repeated plays are seeded apart
                    record.update({"take": take, "k": k, "attempt": attempt,
                                   "target_db": level})
                    self.rehearsed.append(record)
                    v, d = self.models[f"{s}:{cmd.direction}"]
                    observe_pluck(c, v, d, record)
                    if c.melody_soft_repeat_place > 0 and note.get("place", 1.0) <= c.melody_soft_repeat_place:
                        record = self._replay_soft(world, cmd, record, note, attempt)
                    tried.append((cmd, record))
                    if settled(record, level):
                        break
                best = nearest_heard([r for _, r in tried], level)
                if best is None:
                    commands.append(self._note_pluck(s, level, k))
                else:
                    commands.append(tried[best][0])
                    self._picked_db[k] = float(tried[best][1]["loudness"])
            if c.melody_dress_rehearsals > 0:
                # the take gets the noise draw it would get without the dress rehearsals
                with draws_kept(world):
                    for round_ in range(c.melody_dress_rehearsals):
                        commands = self._dress(world, commands, round_)
        finally:
            self.models = saved
        return commands

    def _replay_soft(self, world: Any, cmd: PluckCommand, first: dict, note: dict, attempt: int) -> dict:
        """A soft note's rehearsal pluck ``cmd`` played a second time (``melody_soft_repeat_place``):
        the record added to ``self.rehearsed`` and to the rehearsal's copies of V and D; returns the
        worse of the two plays (rehearsal.worse_play), by which the pluck is judged. The play has
        its own seed and the world's generator is put back after it, so the rest of the
        rehearsal and the take get the draws they would get without it."""
        with draws_kept(world):
            record, take = self._play_alone(world, cmd, "rehearsal",
                                            [self._seed, REHEARSAL_SEED, REPEAT_SEED, note["k"], attempt])
        record.update({"take": take, "k": note["k"], "attempt": attempt, "repeat": 1,
                       "target_db": note["level"]})
        self.rehearsed.append(record)
        v, d = self.models[f"{note['string']}:{cmd.direction}"]
        observe_pluck(self.config, v, d, record)
        return worse_play(first, record, note["level"])

    def _dress(self, world: Any, commands: list[PluckCommand], round_: int) -> list[PluckCommand]:
        """One dress rehearsal (rehearsal.py): the take of ``commands`` played once and heard by
        the robot's own ears (its percepts, as in the exploration); a note not heard at its
        pitch near its onset is raised ``DRESS_RAISE_DB`` (not above its string's explored high
        end) and played by the surest pluck of the raised level under the current models, one
        heard more than ``onset_window_s`` off has its pluck moved by as much
        (``self._to_play``'s ``level`` and ``shift_s`` are updated). Returns the commands of the
        next play."""
        world.reset(seed=int(np.random.SeedSequence([self._seed, DRESS_SEED, round_]).generate_state(1)[0]))
        take = world.perform(self._schedule(commands))
        if self.config.melody_dress_ears == "core":  # the ears the target was heard with
            from musician.hearing import transcribe

            heard = [(n.onset_s, n.pitch) for n in transcribe(take.audio).notes if n.pitch is not None]
        else:  # the robot's own (percepts.py), the ears its plucks are judged with
            heard = [(o.time_s, o.midi) for o in
                     analyse(take.audio.samples, take.audio.sample_rate, self.config, self.noise)]
        offsets = heard_offsets([(self.midi[n["string"]], n["onset"]) for n in self._to_play], heard)
        out = list(commands)
        for i, (note, (shift, raise_)) in enumerate(zip(self._to_play,
                                                        dress_changes(offsets, self.config.onset_window_s))):
            note["shift_s"] = note.get("shift_s", 0.0) + shift
            if raise_ and note["level"] < note["high"]:
                note["level"] = min(note["level"] + DRESS_RAISE_DB, note["high"])
                out[i] = self._note_pluck(note["string"], note["level"], note["k"])
                self._picked_db.pop(note["k"], None)
        self.dressed.append({"round": round_, "offsets": offsets, "plucks": len(commands)})
        return out

    def _damping_touch(self, pluck: PluckCommand) -> PluckCommand:
        """A damping touch (robot.py) of the string ``pluck`` played, at its place, centred where
        the robot's own plucks met that string (performance.string_offset_m), guarded at the
        tactile threshold's force so that it rests on the string."""
        from musician_guzheng_pr2.instrument import string_radius_m

        head, _, lateral, _, _ = self.actuator.string_frame(pluck.string)
        offset = string_offset_m(self.records, pluck.string, head, lateral, string_radius_m(pluck.string))
        across = pluck.direction * (offset or 0.0)  # the touch's frame runs along the pluck's direction
        return PluckCommand(pluck.string, pluck.direction, pluck.eta, across, 0.0, 0.0,
                            TOUCH_GUARD_N, touch=True)

    def _record_duration_s(self, record: dict) -> float:
        """Path duration (s) of a pluck record's command."""
        cmd = PluckCommand(int(record["string"]), int(record["direction"]), float(record["eta"]),
                           float(record["delta_y"]), float(record["delta_z"]), float(record["rho"]))
        return self.actuator.command_duration_s(cmd.array())

    def perform(self, world: Any, plan: list[tuple[float, Any]], context: RunContext) -> Take:
        """Play the whole plan in one take (transits between plucks are kinematic). With
        ``melody_rehearsals`` on and ``plan`` the last :meth:`plan`'s, each note is first
        rehearsed (:meth:`rehearse`) and the take plays the rehearsal's plucks."""
        if (self.config.melody_rehearsals > 0 and getattr(self, "_to_play", None)
                and plan is getattr(self, "_planned_plan", None)):
            plan = self._schedule(self.rehearse(world))
        return world.perform(plan, reset=True)

    def extractor(self) -> GuzhengPercepts | None:
        """The percept extractor calibrated to this microphone's noise floor."""
        return self.extractor_ if self.noise is not None else None

    # -- persistence and report ------------------------------------------------------------

    def save(self, directory: Path) -> None:
        """The pluck records, the frozen string models and the noise floor, as JSON."""
        data = {"format": "guzheng_pr2/1", "seed": self._seed,
                "noise": self.noise.to_dict() if self.noise else None,
                "frozen": {str(i): [h.tolist(), b.tolist()] for i, (h, b) in self.frozen.items()},
                "records": self.records}
        (Path(directory) / MODEL_NAME).write_text(json.dumps(data), encoding="utf-8")

    def load(self, directory: Path) -> None:
        """Read :meth:`save`'s file; PluginError for a missing or foreign one."""
        path = Path(directory) / MODEL_NAME
        if not path.is_file():
            raise PluginError(f"no {MODEL_NAME} in {str(directory)!r}", hint="save a guzheng_pr2 model first")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise PluginError(f"{path} is not valid JSON: {exc}") from None
        if not isinstance(data, dict) or data.get("format") != "guzheng_pr2/1":
            raise PluginError(f"{path} is not a guzheng_pr2 model")
        self._seed = int(data["seed"])
        self.noise = NoiseFloor.from_dict(data["noise"]) if data.get("noise") else None
        if self.noise is not None:
            self.extractor_ = GuzhengPercepts(self.config, self.noise)
        self.frozen = {int(k): (np.asarray(v[0]), np.asarray(v[1])) for k, v in data["frozen"].items()}
        self._set_actuator(self.frozen)
        self.records = list(data["records"])
        self._fit_models(self.records)

    def report(self) -> dict[str, Any]:
        """Raw figures for the evaluator: every record, the string models, Fig. 7 predictions."""
        from musician_guzheng_pr2.curves import fig7_predictions

        return {"records": self.records,
                "frozen": {str(i): [h.tolist(), b.tolist()] for i, (h, b) in self.frozen.items()},
                "planned": list(getattr(self, "planned", [])),
                "rehearsal": list(getattr(self, "rehearsed", [])),
                "dress": list(getattr(self, "dressed", [])),
                "fig7": fig7_predictions(self, self.records),
                "calibration": self.calibration.to_dict(),
                "explored": list(self.explored),
                "session_start": int(getattr(self, "_session_start", len(self.records)))}

    def close(self) -> None:
        """Release the kinematic model."""
        if self._kin is not None:
            self._kin.close()
            self._kin = None
