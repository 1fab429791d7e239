"""Playing a melody (V-C): which pluck plays each note, and at what loudness.

The paper plays a note of loudness ``psi`` with ``argmin (D - psi)^2`` over candidates valid with
probability above ``alpha_play``, ``D`` the loudness GP's mean. Two changes for melodies heard from
a recording (issue 13), both measured on the guzheng's performances heard by the core:

* **The surest pluck.** A candidate is chosen by the *expected* squared error under the GP's
  posterior, ``(mean - psi)^2 + std^2``: of two plucks predicted at the level, the one the GP knows
  (explored nearby) wins over one it extrapolates to. The mean alone picked, on verify runs of the
  default melody, plucks whose predicted 47 dB came out at a deflection of 0.25 mm, near the
  noise floor, which the core's transcriber then missed. The validity GP weighs in too: a
  candidate valid with probability ``V`` costs ``V ((mean - psi)^2 + std^2) + (1 - V) c^2``, an
  invalid pluck (a note not sounded, or sounded on the neighbour) costing as much as a loudness
  error ``c`` (:data:`INVALID_PLUCK_COST_DB`): of two plucks near the level, the one more surely
  valid wins. Measured on verify s5 avpe seeds 1 and 2's default melody (resumed, the same noise
  draws): melody_note_accuracy 0.72 -> 0.78 and 0.75 -> 0.94, melody_dynamics_spearman
  0.40 -> 0.60 and 0.48 -> 0.47.
* **One loudness scale for the whole melody.** Each note's place in the melody's dynamic range
  (dynamics.py) maps onto one scale for all the melody's strings: from the lowest of their
  explored ranges' low ends to the highest of their high ends (5th-95th percentiles, as in V-C;
  :func:`common_range`), clipped to the string's own range; laid out in unweighted dB (:data:`UNWEIGHTED_SCALE`), each
  string's range less the A-weighting of its fundamental, as the heard dynamics are unweighted.
  With per-string ranges the same place is a different level on each string, and the played loudness no longer ranks like the heard one across strings; the
  strings' *overlap* was tried first and is too narrow (about 10 dB on the piano melody's
  strings, against a loudness model error of about 3 dB; measured: Spearman 0.22).

* **A re-pluck rising above its ringing string** (:func:`heard_level_db`, session 8's first
  round): off since the sprung blade's re-pluck damps its string itself (:data:`REPLUCK_FLOOR`).
* **No softer than surely sounded** (:func:`soft_end_raised`, session 9): the scale's low end is
  raised :data:`SOFT_END_RAISE_DB`, as the softest explored plucks are no deeper than the arm's
  jitter.
* **Its own sound latency.** Each pluck starts its *predicted* latency before its note
  (:class:`SoundLatency`, learnt from the robot's own plucks), not a fixed 0.28 s.
* **A damping touch** (:func:`string_offset_m`, :func:`touch_start_s`, robot.py's touch
  primitive) can stop the previous string before the next pluck; it is off in the learner
  (``DAMPING_TOUCHES``, with what was measured).

Loudness in dBA above the microphone's noise floor (the plugin's ears, percepts.py); times in s.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from musician_guzheng_pr2.dynamics import level_db

PLAY_PERCENTILES = (5.0, 95.0)
"""The explored loudness range of a string: these percentiles of the loudness GP's mean over the
safe candidates predicted valid (V-C: 5th-95th)."""

Feasible = Sequence[tuple]
"""Per pluck direction: ``(direction, actions, predicted loudness mean dB, its std dB)``, and
optionally, fifth, each candidate's predicted validity (the validity GP's ``V``, 0-1)."""

INVALID_PLUCK_COST_DB = 15.0
"""What an invalid pluck (a note not sounded, doubled or sounded on a neighbour) costs the
melody, as a loudness error (dB): about one string's explored loudness range (14-17 dB between
its 5th and 95th percentiles on the default run's strings; assumption: missing a note costs as
much as playing it at the wrong end of its string's range)."""


def explored_range(feasible: Feasible) -> tuple[float, float] | None:
    """The :data:`PLAY_PERCENTILES` of the predicted loudness over a string's candidates (dB);
    None when no candidate is feasible."""
    values = np.concatenate([np.asarray(f[2], float) for f in feasible]) if feasible else np.zeros(0)
    if len(values) == 0:
        return None
    low, high = np.percentile(values, PLAY_PERCENTILES)
    return float(low), float(high)


def common_range(ranges: Sequence[tuple[float, float]]) -> tuple[float, float] | None:
    """One loudness scale for strings of these ranges (dB): from the lowest low end to the highest
    high end (each note is then clipped to its own string's range); None without ranges.

    The median low end to the median high end (session 6) left the played notes a narrow span:
    the core heard them over 8-17 dB (9.9 dB on average) against the targets' 31-36 dB. Measured
    on two development melodies rendered for it (FluidSynth, not the reported fixtures) played
    by verify s6 avpe cells 1 and 3, four noise draws each, the same draws for both scales (8
    takes): heard span 9.9 -> 14.2 dB on average, melody_dynamics_spearman 0.640 -> 0.726 (better
    on 5 takes of 8; one take moves by about +-0.15 between draws), melody_note_accuracy
    0.804 -> 0.801."""
    if not ranges:
        return None
    lows, highs = np.asarray(ranges, float).T
    return float(np.min(lows)), float(np.max(highs))


UNWEIGHTED_SCALE = True
"""Whether the melody's one loudness scale is laid out in *unweighted* level (each string's range
less the A-weighting of its fundamental, :func:`string_weight_db`) rather than in the plugin's
dBA. The plugin hears a string's loudness A-weighted at its fundamental (percepts.py), which
adds 7 dB more to D6 than to D4 (1175 Hz against 294 Hz); the loudness a heard melody's
dynamics are given in (the core's heard loudness, dBFS) is not weighted. On one dBA scale, the
melody's lower strings came out louder than the higher ones planned at the same level (verify
s5 avpe seed 1: D4 planned 51.7 dBA heard at -12.9 dBFS, F#5 planned 57.9 dBA at -20.1).
Measured on the same resumed cells as the validity weighting (seeds 1 / 2): melody_note_accuracy
0.78 -> 0.72 / 0.94 -> 1.00, melody_dynamics_spearman 0.60 -> 0.76 / 0.47 -> 0.47. Since the
core hears a note's own partials (session 9) the whole weighting over-corrects: on session 12's
16 development takes the core's heard level less the plugin's percept of the same note grows by
0.38 dB per dB of the fundamental's weighting; taking off 0.4 of it instead was no better
(Spearman 0.650 -> 0.640, better on 5 takes, worse on 8; plugin README, session 12)."""


def string_weight_db(midi: int) -> float:
    """The A-weighting (dB) of a string's fundamental (0 unless :data:`UNWEIGHTED_SCALE`)."""
    if not UNWEIGHTED_SCALE:
        return 0.0
    from musician.dsp import a_weighting_db
    from musician.types import midi_to_hz

    return float(a_weighting_db(np.array([midi_to_hz(int(midi))]))[0])


def unweighted_scale(ranges_dba: dict[int, tuple[float, float]], weights_db: dict[int, float]
                     ) -> tuple[float, float] | None:
    """The melody's one scale (unweighted dB) for strings of these explored ranges (dBA) and
    weightings (:func:`string_weight_db`, keyed alike): :func:`common_range` of the ranges less
    their weighting."""
    return common_range([(lo - weights_db[s], hi - weights_db[s]) for s, (lo, hi) in ranges_dba.items()])


SOFT_END_RAISE_DB = 6.0
"""How far above the lowest explored level the melody's scale starts (dB): its softest notes are
played no softer than the robot sounds them surely. At the explored ranges' low end a pluck's
deflection is about 0.4-1.3 mm, no more than the arm's jitter (``jitter_m``, 1 mm), so a planned
soft note came out at 0.41 or 0.89 mm on some noise draws, drowned by the strings still ringing
(or, a re-pluck, only stopping its own string). Measured on two development melodies rendered
for it with the fixtures' generator (a koto and a piano, 16 notes each, not the reported
fixtures) played by verify s8 avpe cell 1, resumed, noise draws 0-3, the same draws with and
without the raise (8 takes): melody_note_accuracy 0.867 -> 0.902 on average (better on 4, worse
on 2), melody_dynamics_spearman 0.449 -> 0.602 (better on 8 of 8). A 10 dB raise was worse on
the same 8 takes: accuracy 0.882, Spearman 0.475 (lower than with 6 dB on 7 of 8). Also
measured on draws 0-1, and worse: raising a note that lies more than 6, 9 or 12 dB under what
the *other* strings still ring at (their power sum, an assumed 4 dB/s decay) to just above it
(Spearman lower on 8 of 12 takes; accuracy better only at 6 dB, 0.821 -> 0.883, with Spearman 0.399 -> 0.019);
raising a re-pluck only where it falls more than 10 dB under its own string still ringing (it
applied to no note of these takes). Session 10, measured on two more development melodies (a
koto in E and a piano in D, seeds 71-72) played by verify s9 avpe cells 2 and 3, resumed, the
same noise draws for each variant, and worse than this scale alone in accuracy (in Spearman too, except at 3 dB): each note also kept 6 dB
above its *own* string's explored low end (for the piano run's B4 at 6.78 s, planned at 42.2 dBA
on its range of 41.9-59.8, whose surest pluck gave 0.07 mm on two runs), draws 0-2:
melody_dynamics_spearman 0.616 -> 0.440 (lower on 6 of 6), melody_note_accuracy 0.813 -> 0.793;
3 dB, draws 0-1: 0.556 -> 0.589 and 0.793 -> 0.767; 6 dB on re-plucks only: 0.556 -> 0.388 and
0.793 -> 0.772; an invalid pluck costing 30 dB instead of :data:`INVALID_PLUCK_COST_DB`:
0.556 -> 0.462 and 0.793 -> 0.782. A raised soft note comes out among the loud ones (the
loudness model under-predicts there), which costs more rank than the saved note gains. Session
12, 16 takes of four development melodies on development seeds 10 and 12 (plugin README): 3 dB
instead of 6, Spearman 0.650 -> 0.634 (better on 5, worse on 10), accuracy 0.878 -> 0.847."""


def soft_end_raised(scale: tuple[float, float] | None, raise_db: float = SOFT_END_RAISE_DB
                    ) -> tuple[float, float] | None:
    """The melody's ``scale`` (dB) with its low end raised ``raise_db`` (:data:`SOFT_END_RAISE_DB`), kept at
    least 1 dB under its high end but never lowered (a scale under 1 dB wide is kept as it is).
    ``None`` (no string of the melody has a range) stays ``None``."""
    if scale is None:
        return None
    low, high = scale
    return float(max(low, min(low + raise_db, high - 1.0))), float(high)


def note_level_dba(place: float, scale: tuple[float, float], own_dba: tuple[float, float],
                   weight_db: float) -> float:
    """The level (dBA, as the loudness GP predicts it) of a note at ``place`` of the
    :func:`unweighted_scale` on a string of range ``own_dba`` and weighting ``weight_db``."""
    return level_on_string(place, scale, (own_dba[0] - weight_db, own_dba[1] - weight_db)) + weight_db


def level_on_string(place: float, scale: tuple[float, float], own: tuple[float, float]) -> float:
    """The level (dB) at ``place`` (0-1) of the melody's ``scale``, clipped to the string's
    ``own`` range."""
    return float(np.clip(level_db(place, scale), own[0], own[1]))


RING_DECAY_DB_PER_S = 4.0
"""How fast a plucked string's sound fades while it rings on (dB/s; assumption: a guzheng string
rings for seconds, its fundamental's amplitude decaying with a time constant of 1-3 s, 3-9 dB/s,
faster for the higher strings)."""
REPLUCK_RISE_DB = 6.0
"""How much louder than a string still rings a re-pluck of it must be to be heard as a new note
(dB): a re-pluck damps the ringing string for the moment of contact and sets it ringing again at
its own level, so a listener hears a new note only where the level rises (the core's
transcriber joins two notes of one pitch unless the level rises 6 dB at the second,
``HearingSettings.rejoin_rise_db``)."""


REPLUCK_FLOOR = False
"""Whether the melody raises a note on a string still ringing from its last note to
:func:`heard_level_db`. Off: with the sprung blade and its blocked arrivals (session 8), a
re-pluck's contact stops the string (a dip to about -70 dB re max for 0.1-0.2 s before the new
attack, seen in the koto run's B4 at 2.4 s), so a soft re-pluck is heard at its own level, and
the raise only breaks its rank. Measured on a development melody rendered for it (the 16-note
piano melody ``dev_piano_g``, not the reported fixtures) on verify s7 avpe cell 1, resumed on
merged main, noise draws 0-5, the same draws with and without the floor:
melody_note_accuracy 0.888 -> 0.917 on average (better on 3, worse on 1), melody_dynamics_spearman
0.788 -> 0.859 (better on 6 of 6). On the small test's config (two strings, little exploration)
with three 8-note E4/G4 melodies rendered for it, seeds 0-1 (6 runs), the floor still helps
accuracy: 0.817 with it, 0.778 without (worse on 2, the same on 4), Spearman 0.257 -> 0.374; over
all 12 dev takes accuracy 0.852 -> 0.848. Also measured and worse than no floor: a faster assumed decay
(8 dB/s) or a smaller rise (3 dB), Spearman 0.822 on draws 0-2 against 0.870; a damping touch of
the same string before a soft re-pluck (where it fits, 2 of 4), 0.715."""


def ringing_floor_db(previous_db: float, gap_s: float) -> float:
    """The softest level (dB) at which a string plucked ``gap_s`` seconds before at ``previous_db``
    is heard plucked again: where it still rings (:data:`RING_DECAY_DB_PER_S`) plus
    :data:`REPLUCK_RISE_DB`."""
    return float(previous_db - RING_DECAY_DB_PER_S * max(0.0, gap_s) + REPLUCK_RISE_DB)


def heard_level_db(level_db: float, previous: tuple[float, float] | None, onset_s: float,
                   high_db: float) -> float:
    """A note's level (dB) raised, if need be, to the :func:`ringing_floor_db` of its string's
    ``previous`` pluck in the melody (``(onset s, level dB)``, None for the first), but not
    above the string's explored ``high_db``: a soft note on a string that still rings louder is
    not heard at all (the s7 runs' lost koto D5 and B4, the small run's A4 at 4.38 s).

    Measured on development melodies rendered for it (not the reported fixtures), the same noise
    draws with and without the floor: a 16-note piano melody on verify s7 avpe cell 1, draws
    0-2: melody_note_accuracy 0.684/0.778/0.824 -> 0.889/0.833/0.882, melody_dynamics_spearman
    0.797/0.802/0.802 -> 0.818/0.754/0.736; three 8-note E4/G4 melodies on the small test's
    config, seeds 0-2 (9 runs): accuracy 0.787 -> 0.806 on average, better on 3, worse on 1."""
    if previous is None:
        return float(level_db)
    floor = ringing_floor_db(previous[1], onset_s - previous[0])
    return float(max(level_db, min(floor, high_db)))


def surest_pluck(feasible: Feasible, psi_db: float) -> tuple[int, np.ndarray] | None:
    """The direction and action whose loudness is expected nearest ``psi_db``: the least
    expected squared error ``V ((mean - level)^2 + std^2) + (1 - V) c^2`` over the feasible
    candidates, ``V`` the predicted validity (1 where not given) and ``c`` the
    :data:`INVALID_PLUCK_COST_DB`; None if there is none."""
    best = None
    for entry in feasible:
        direction, actions, mean, std = entry[:4]
        if len(mean) == 0:
            continue
        valid = np.clip(np.asarray(entry[4], float), 0.0, 1.0) if len(entry) > 4 else 1.0
        cost = (valid * ((np.asarray(mean, float) - psi_db) ** 2 + np.asarray(std, float) ** 2)
                + (1.0 - valid) * INVALID_PLUCK_COST_DB ** 2)
        k = int(np.argmin(cost))
        if best is None or cost[k] < best[0]:
            best = (float(cost[k]), int(direction), np.asarray(actions[k], float))
    return None if best is None else (best[1], best[2])


LATENCY_RECORDS = 300
"""The sound latency is fitted on this many of the latest valid plucks (each costs one path
time parametrisation)."""
LATENCY_PHASES = ("avpe", "focus", "target")
"""Plucks of these stages (chosen from the GPs, as the melody's are) teach the latency."""


def latency_features(duration_s: float, record: dict) -> np.ndarray:
    """Regressors of a pluck's sound latency: 1, the path's duration (s), ``delta_y``,
    ``delta_z`` (m), ``rho`` (rad), direction."""
    return np.array([1.0, duration_s, record["delta_y"], record["delta_z"], record["rho"],
                     record["direction"]], float)


class SoundLatency:
    """When a pluck sounds after its command starts (s), learnt from the robot's own plucks.

    Every pluck record holds its heard onset time in its take, which starts with the command. A
    fixed latency (the learner's ``SOUND_LATENCY_S``, 0.28 s) missed the onsets of verify s4's
    valid AVPE plucks by more than 50 ms for about half of them (seed 0: mean 0.34 s, sd 0.076 s);
    a least-squares fit on :func:`latency_features` over half of them misses 10 % of the other half
    by that much (seed 3: 17 %), the melody metric's tolerance being 100 ms."""

    def __init__(self, coef: np.ndarray | None, fallback_s: float) -> None:
        self.coef = coef
        self.fallback_s = float(fallback_s)

    @classmethod
    def fit(cls, records: Sequence[dict], duration_s: Callable[[dict], float], fallback_s: float) -> "SoundLatency":
        """From pluck records (valid, one heard onset, of :data:`LATENCY_PHASES`) and
        ``duration_s(record) -> float`` (the path duration of its command)."""
        usable = [r for r in records if r.get("phase") in LATENCY_PHASES and (r.get("valid") or 0) > 0
                  and len(r.get("onsets") or ()) == 1][-LATENCY_RECORDS:]
        if len(usable) < 20:
            return cls(None, fallback_s)
        F = np.array([latency_features(duration_s(r), r) for r in usable])
        y = np.array([float(r["onsets"][0][0]) for r in usable])
        ridge = 1e-6 * np.eye(F.shape[1])
        coef = np.linalg.solve(F.T @ F + ridge, F.T @ y)
        return cls(coef, fallback_s)

    def predict_s(self, duration_s: float, record: dict) -> float:
        """The latency (s) of a command described like a record (``delta_y`` ... ``direction``)."""
        if self.coef is None:
            return self.fallback_s
        return float(np.clip(latency_features(duration_s, record) @ self.coef, 0.1, duration_s))


TOUCH_MARGIN_S = 0.02
"""A damping touch ends at least this long before the next pluck starts."""
BLADE_HALF_THICKNESS_M = 0.0005
"""Half the plectrum blade's thickness (robot.py: 1 mm)."""


def string_offset_m(records: Sequence[dict], string: int, head_m: np.ndarray, lateral: np.ndarray,
                    radius_m: float) -> float | None:
    """Where string ``string`` lies across the robot's model of it (m, along ``lateral`` from the
    model's line through ``head_m``), from the robot's own plucks: at the first touch of a valid
    pluck in direction ``d`` (its "tip", the plectrum tip from the sensed joints) the blade's side
    meets the string's side, so the string's axis lies ``d (radius + half blade)`` beyond the tip.
    The median over the string's valid plucks; None without any."""
    offsets = [float(np.dot(np.asarray(r["tip"], float) - head_m, lateral))
               + r["direction"] * (radius_m + BLADE_HALF_THICKNESS_M)
               for r in records if r.get("string") == string and (r.get("valid") or 0) > 0 and r.get("tip")]
    return float(np.median(offsets)) if offsets else None


def touch_start_s(previous_end_s: float, next_start_s: float, touch_s: float) -> float | None:
    """When to touch the previous string: as late as possible, ending ``TOUCH_MARGIN_S`` before
    the next pluck starts, and not before the previous pluck's path ended; None if it does not
    fit (the arm has one plectrum: a pluck's path takes 0.43-0.73 s, the heard melodies' notes
    are 0.6 s or more apart)."""
    start = next_start_s - TOUCH_MARGIN_S - touch_s
    return start if start >= previous_end_s else None
