"""Configuration of the Pluck-and-Play plugin; defaults are the paper's parameters (seed 001).

Lengths in metres (``_m``), times in seconds (``_s``), forces in newtons (``_n``), loudness in dB
(dBA above the microphone's noise floor). Where the paper gives no number, the default is ours and
says so in its comment.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from musician.domains import SEED_LIMIT, Range
from musician.errors import ConfigError

UPPER_13 = ("a3", "b3", "d4", "e4", "fis4", "a4", "b4", "d5", "e5", "fis5", "a5", "b5", "d6")
"""The 13 upper strings the paper's whole-instrument run (V-C) explored."""


@dataclass
class GuzhengConfig:
    """Everything a run of ``guzheng_pr2`` can change (``--set key=value``)."""

    # -- instrument (III, IV-A) -------------------------------------------------------------
    strings: tuple[str, ...] = UPPER_13
    """Strings to explore (keys as in data/strings_example.yaml, e.g. ``fis4``)."""
    geometry_seed: Annotated[int, Range(ge=0, lt=SEED_LIMIT)] = 1
    """Seeds the displacement of the movable bridges, so the true geometry must be discovered."""
    bridge_displacement_m: Annotated[float, Range(ge=0, le=0.05)] = 0.006
    """Standard deviation of each bridge's displacement along the string (ours); sideways by a
    third and vertically by a quarter of it. 0 keeps the measured geometry."""
    string_tension_n: Annotated[float, Range(gt=0, le=1000)] = 60.0
    """Tension of every string (ours; typical Guzheng strings carry 40-100 N)."""
    max_string_force_n: Annotated[float, Range(gt=0, le=1000)] = 10.0
    """Declared maximum safe contact force on a string (SafetyLimits). Assumption: 10 N, which the
    deepest plucks of the explored space exceed (delta_y above about 30 mm reach 11-17 N in this
    model), so the limit binds."""
    string_damage_force_n: Annotated[float, Range(gt=0, le=1000)] = 40.0
    """Force the strings take without damage (the declared SafetyLimits every action respects;
    assumption: above the ~27 N the hardest plucks of the action space reach)."""
    force_guard_share: Annotated[float, Range(ge=0, le=1)] = 0.7
    """The learner's plucks carry a force guard at this share of ``max_string_force_n``: the arm
    backs off once the sensed finger force exceeds it (assumption; 0 disables it). The random
    baseline's plucks carry none."""
    safety_margin: Annotated[float, Range(gt=0, le=1)] = 0.75
    """AVPE and playing accept a pluck only if its predicted peak finger force plus two standard
    deviations stays below this share of ``max_string_force_n`` (assumption)."""
    noise_floor_dbfs: Annotated[float, Range(ge=-200, le=-20)] = -45.0
    """Level of the contact microphone's broadband noise floor, dB re full scale. Chosen so that
    the quietest valid plucks sit about 20-30 dB above it and the loudest about 70 dB (paper: a
    60-68 dBA room, published runs 21.5-65.9 dBA; data/plucks_example.json: 5-36 dB)."""
    room_event_rate_hz: Annotated[float, Range(ge=0, le=10)] = 0.3
    """Rate of room events (knocks, clicks, footsteps) in the recording, per second (assumption:
    the paper's lab with a fan and people); each may be heard as a false onset."""
    room_event_db: Annotated[float, Range(ge=0, le=80)] = 30.0
    """Peak level of a room event above the noise floor, dB (assumption)."""

    # -- robot (IV-F, V) ---------------------------------------------------------------------
    timestep_s: Annotated[float, Range(gt=0, le=0.005)] = 0.002
    """Physics step (PyBullet)."""
    max_velocity_m_s: Annotated[float, Range(gt=0, le=2)] = 0.12
    """Cartesian velocity limit per axis for toppra (the released PR2 data used 0.1 m/s)."""
    max_acceleration_m_s2: Annotated[float, Range(gt=0, le=50)] = 1.5
    """Cartesian acceleration limit per axis for toppra (released data: 1.0-1.5 m/s^2)."""
    backlash_m: Annotated[float, Range(ge=0, le=0.05)] = 0.0055
    """Direction-dependent, unsensed path error (belt backlash): 80 % of it along the strings,
    35 % across them behind the motion (so inward and outward releases differ by this much) and
    30 % vertically when moving one way (assumption; the PR2's belt-driven joints)."""
    encoder_offset_rad: Annotated[float, Range(ge=0, le=0.05)] = 0.004
    """Standard deviation of the constant, unsensed offset of each arm joint's encoder (seeded by
    ``geometry_seed``): a configuration-dependent error of several mm that varies with the reach
    (assumption: a calibration error of a quarter degree)."""
    link_compliance_rad_per_nm: Annotated[float, Range(ge=0, le=0.05)] = 0.001
    """Compliance of each arm joint's drive and link behind its encoder (rad per N m; 0 = rigid):
    under the pluck's load on the plectrum the arm yields by ``J^T F`` times this, an unsensed
    error that grows with the reach and the load: at the 7 N guard about 1-1.6 mm across the
    strings and 2-3.3 mm vertically, the larger at the bass strings' longer reach (0.13-0.23 and
    0.27-0.47 mm/N, i.e. 2-8 kN/m at the tool). Assumption: the PR2's cable-driven,
    counterbalanced arm in its usual low-gain position control is a few kN/m stiff at the tool;
    no published figure."""
    release_timing_noise_s: Annotated[float, Range(ge=0, le=0.05)] = 0.004
    """Standard deviation of the tactile sensor's time stamps per pluck (assumption: a 100 Hz
    sensor read over a busy bus); at 0.12 m/s it moves a projected onset by about 0.5 mm."""
    sag_m: Annotated[float, Range(ge=0, le=0.05)] = 0.003
    """Position-dependent, unsensed sag of the spring-compensated shoulder (vertical)."""
    jitter_m: Annotated[float, Range(ge=0, le=0.01)] = 0.001
    """Per-pluck random path error (the plectrum's unsensed deflection noise), across the string
    and vertically; three times larger along it (issue: about 1 mm)."""
    kinesthetic_error_m: Annotated[float, Range(ge=0, le=0.05)] = 0.0015
    """Standard deviation across the string of the two kinesthetic points per string; along the
    string it is four times larger (cm-level), vertically 0.6 times."""
    clock_drift_s: Annotated[float, Range(ge=0, le=1)] = 0.006
    """Amplitude of the drifting offset between the tactile and audio clocks."""

    # -- pluck primitive (IV-F) ---------------------------------------------------------------
    delta_y_m: Annotated[float, Range(ge=-0.05, le=0.05)] = 0.006
    """Predetermined deflection offset used during geometry exploration."""
    delta_z_m: Annotated[float, Range(ge=-0.05, le=0.05)] = -0.002
    """Height of the waypoint relative to the string (frozen during AVPE)."""
    rho_rad: Annotated[float, Range(ge=-1.5708, le=1.5708)] = 0.9
    """Angle of the waypoint velocity above the pluck direction (frozen during AVPE)."""
    delta_y_min_m: Annotated[float, Range(ge=-0.05, le=0.05)] = -0.008
    """Lower bound of the deflection offset in AVPE's action space."""
    delta_y_max_m: Annotated[float, Range(ge=-0.05, le=0.06)] = 0.040
    """Upper bound of the deflection offset in AVPE's action space: past the neighbouring string
    (strings are 13.5-18 mm apart, data/strings_example.yaml), so deep plucks touch or sound it."""
    delta_z_min_m: Annotated[float, Range(ge=-0.05, le=0.05)] = -0.008
    """Lower bound of the waypoint height in AVPE's action space (deep waypoints stall: the
    plectrum ends its path still under the string)."""
    delta_z_max_m: Annotated[float, Range(ge=-0.05, le=0.05)] = 0.001
    """Upper bound of the waypoint height in AVPE's action space."""
    rho_min_rad: Annotated[float, Range(ge=-1.5708, le=1.5708)] = 0.2
    """Lower bound of the waypoint angle in AVPE's action space (flat: pushes into the neighbour)."""
    rho_max_rad: Annotated[float, Range(ge=-1.5708, le=1.5708)] = 1.4
    """Upper bound of the waypoint angle in AVPE's action space (steep: slips over early, weak)."""

    # -- audio analysis (IV-A, IV-B, IV-C) ----------------------------------------------------
    hop_length: Annotated[int, Range(ge=16, le=8192)] = 512
    """CQT hop at 44.1 kHz (12 ms)."""
    cqt_bins: Annotated[int, Range(ge=12, le=96)] = 84
    """CQT bins from D2 (84 semitones, as the paper)."""
    onset_window_s: Annotated[float, Range(gt=0, le=1)] = 0.05
    """An audio onset belongs to a tactile pluck if it follows it within this window."""
    tactile_threshold: Annotated[float, Range(gt=0, le=10)] = 0.15
    """Derivative threshold of the pressure signal (per 10 ms sample) that marks a release."""

    # -- exploration (IV-G, IV-H, V-C) --------------------------------------------------------
    geometry_valid_plucks: Annotated[int, Range(ge=1, le=5000)] = 200
    """Switch from geometry exploration to AVPE after this many valid plucks (V-C)."""
    geometry_max_plucks: Annotated[int, Range(ge=1, le=20000)] = 600
    """Safety stop of the geometry stage in attempted plucks (ours)."""
    retries: Annotated[int, Range(ge=0, le=20)] = 3
    """Heuristic retries after an invalid pluck (IV-G)."""
    ransac_threshold_m: Annotated[float, Range(gt=0, le=0.1)] = 0.01
    """RANSAC inlier threshold (1 cm, IV-E)."""
    vc_plucks: Annotated[int, Range(ge=1, le=20000)] = 1300
    """Plucks of the V-C exploration in all, geometry stage plus AVPE stage: the paper's budget,
    adopted as its specification (Sec. V-C, Fig. 8: "after 1300 plucks of autonomous
    exploration"; the switch to AVPE after 200 valid plucks is ``geometry_valid_plucks``). The
    AVPE stage takes ``vc_plucks`` minus the geometry stage's records (every attempt: retries and
    blocked arrivals included), at least 0: 870-994 on verify s15's seeds 0-4 (306-430 geometry
    plucks). The focus, baseline, test and target stages come after it and are not counted.
    Until session 16 the AVPE stage took a fixed 520 (about 832 V-C plucks in all); session 16's
    dev keep rule for 1300 (``avpe_plucks = 988``) failed on one clause: seed 12's
    ``dynamic_range_db_min`` fell 0.70 dB (rule: no seed by more than 0.5; mean 20.39 -> 22.62 dB,
    target_loudness_error_db 3.47 -> 3.02 dB). The geometry stage is never cut short by it (its
    own caps are ``geometry_valid_plucks`` and ``geometry_max_plucks``): when it alone uses more,
    the AVPE stage makes none. Ignored when ``avpe_plucks`` is set. Plugin README, "Session 17"."""
    avpe_plucks: Annotated[int | None, Range(ge=1, le=10000)] = None
    """A fixed number of AVPE plucks over the whole instrument after the geometry stage, instead
    of ``vc_plucks`` minus the geometry plucks (None, the default). 520 is the budget of every
    verify up to session 15 (the same plucks; a run directory made before session 17 is still
    refused as another configuration, its config hash lacking ``vc_plucks``); small test
    configurations set a few."""
    alpha_explore: Annotated[float, Range(gt=0, lt=1)] = 0.7
    """Validity threshold while exploring (IV-H)."""
    alpha_play: Annotated[float, Range(gt=0, lt=1)] = 0.95
    """Validity threshold while playing (V-C)."""
    length_scale_eta: Annotated[float, Range(gt=0, le=10)] = 0.25
    """Fixed RBF length scale along the normalised string position."""
    length_scale_delta: Annotated[float, Range(gt=0, le=10)] = 0.25
    """Fixed RBF length scale along the normalised deflection offset."""
    length_scale_z: Annotated[float, Range(gt=0, le=10)] = 0.4
    """Fixed RBF length scale along the normalised waypoint height (assumption)."""
    length_scale_rho: Annotated[float, Range(gt=0, le=10)] = 0.4
    """Fixed RBF length scale along the normalised waypoint angle (assumption)."""
    mc_candidates: Annotated[int, Range(ge=1, le=100000)] = 400
    """Monte Carlo candidates per AVPE decision and per playing decision."""
    distance_scale_m: Annotated[float, Range(gt=0, le=1)] = 0.05
    """Length scale of the nearby-string preference of the string sampling distribution."""
    avpe_distance_from: Literal["head", "middle"] = "head"
    """Where AVPE's string choice (IV-G's nearby-string preference, ``string_distribution``)
    measures the distance from, on the string plucked last: its ``head`` (the default, the
    behaviour of every verify) or its ``middle``, the point it measures to on every string.
    From the head the long bass strings' middles (a3: 400 mm long) always lie 15-20 cm away
    against the treble's few cm: over session 11's 520 AVPE plucks of the 13 upper strings a3, b3 and d4
    drew 21-30 each on development seeds 10 and 12 and b5, d6 51-55, and the smallest string's
    loudness range (``dynamic_range_db_min``, set by a little-plucked string) was 19.5 and 22.0
    dB; from the middle every string drew 29-48 and it was 24.8 and 21.7 dB. Session 11 kept
    ``head``: on the same runs the projection error rose 2.13 -> 2.25 and 2.11 -> 2.20 mm, and
    the melodies' dynamics fell on three of four takes (koto recording, seed 12: Spearman 0.747
    -> 0.279; the treble strings, where the melodies lie, get fewer plucks); plugin README,
    session 11. The geometry stage measures from the head either way. (The paper prefers
    strings near the current finger position, i.e. the last pluck's: neither is exactly it.)"""

    calibration_force_term: bool = False
    """Whether the projection calibration may learn the force term ``h`` (how far past the
    string the sensed tip is per newton of sensed peak finger force; fitted only once the onsets
    determine it, ``calibration.FORCE_SE_MAX_M_PER_N``). Off (the default): the fit without it,
    main's behaviour of verify s11. On, verify s12 (seeds 0-4, plugin README): projection error
    2.39 -> 1.94 mm, ``iou_at_70`` 0.609 -> 0.683, but target loudness 3.34 -> 3.60 dB (from
    inconclusive to failing), so by the rule set before that verify it stays off."""

    calibration_release_slide: bool = True
    """Whether the projection calibration slides each onset's sensed tip along its own sensed
    path to the string's height line before its lateral offset is taken
    (``calibration.fit_calibration(..., slopes=...)``): the string slips off when the blade
    rises past it, so an onset sensed higher than the string's line (the one-way vertical
    backlash, the vertical jitter) was released further along the rising path, and its lateral
    point is moved back by the rise times the path's slope there. On (the default since session
    21, together with ``geometry_model_deoffset``); off: the symmetric-release fit, main's
    before. Alone, dev seeds 10-19, geometry stage (session 19, plugin README): signed mean
    model error -2.47 -> +0.32 mm, mean absolute 3.00 -> 2.39 mm, one-sided string/direction
    pairs 12 -> 7, Fig. 6 on the geometry records 1.22 -> 0.91 mm, but seeds 16 and 18 got an
    outward one-sided pair each (not kept alone). With the de-offset (session 21, the same
    seeds, plugin README "Session 21"): one-sided pairs 12 -> 0, worst model error 6.76 -> 2.70
    mm, mean absolute 3.00 -> 1.11 mm, Fig. 6 on the geometry records 1.221 -> 1.152 mm,
    plucks_to_1mm 20.3 -> 16.1: kept by the rule set before that comparison."""

    geometry_model_deoffset: bool = True
    """Whether the geometry stage fits each string model to its onsets de-offset by the model
    that commanded them: every geometry pluck records ``model_across`` (m), the across offset
    of the commanding model from the robot's kinesthetic prior of its string at the pluck's
    ``eta`` (along the prior's across axis), and the line fit of that string's own onsets uses
    ``projection - model_across * n``. The projections follow the model that commanded them
    (sessions 18-19), so fitting the projections themselves feeds each refit's bias back into
    the next model (a walk); de-offset, a model's across place is the prior plus the mean
    innovation of its onsets about their commanding models. Height and along, the calibration,
    the records' projections and the evaluator are unchanged. On (the default since session
    21, together with ``calibration_release_slide``; figures there); off: main's fit before.
    Alone, dev seeds 10-19, geometry stage (session 20, plugin README): mean absolute model
    error 3.00 -> 1.48 mm, worst 6.76 -> 3.34 mm, one-sided string/direction pairs 12 -> 0, 314
    -> 268 geometry records, but the projection figure on the geometry records (Fig. 6's
    self-consistency, raw projections) 1.221 -> 1.347 mm (not kept alone: the raw projections
    follow the moving commanding model, 0.72 mm per mm, session 21's diagnosis)."""

    calibration_waypoint_terms: bool = True
    """Whether the AVPE stage's projection calibration adds second-order terms of the waypoint
    (``delta_y``, ``delta_z``, ``rho``: the squares and products, times the direction) to the
    lateral offset and first-order waypoint terms (and the force's, with
    ``calibration_force_term``) to the height (``calibration.ProjectionCalibration.lateral2_m``,
    ``height_m``), once ``calibration.WAYPOINT_MIN_ONSETS`` of AVPE's onsets determine them. The
    geometry stage never fits them, so it and every string model and command are unchanged; only
    the projection of the onsets after it moves. Dev seeds 10/12/14 (exact offline emulation):
    ``projection_error_mm`` 2.131/2.110/2.218 -> 1.994/2.063/2.067 mm; held-out seeds 0-4
    (verify s13's records, scored once, before the guard): 2.316 -> 2.115 mm (session 15,
    plugin README). Off: main's fit up to session 14."""

    # -- evaluation (V-A, V-B, V-C) -----------------------------------------------------------
    focus_strings: tuple[str, ...] = ("fis4",)
    """Strings whose both directions are explored further for Fig. 7 (the paper used F#4)."""
    focus_plucks: Annotated[int, Range(ge=1, le=5000)] = 100
    """AVPE plucks per focus string and direction (Fig. 7)."""
    baseline_plucks: Annotated[int, Range(ge=1, le=5000)] = 100
    """Random-exploration baseline plucks per focus string and direction (Fig. 7)."""
    test_plucks: Annotated[int, Range(ge=1, le=5000)] = 40
    """Held-out random test plucks per focus string and direction (loudness MAE)."""
    truth_grid: Annotated[tuple[int, int], Range(ge=2, le=50, min_items=2, max_items=2)] = (10, 12)
    """Grid (string position x deflection offset) on which the evaluator simulates the true valid
    set of each focus string and direction; each cell gets one seeded waypoint height and angle
    (a Latin hypercube over ``delta_z`` and ``rho``), so the 120 plucks sample the 4-D space."""
    target_levels: Annotated[int, Range(ge=1, le=100)] = 5
    """Target loudness levels per explored string for Fig. 8 right."""
    target_std_weight: Annotated[float, Range(ge=0, le=100)] = 4.0
    """How a Fig. 8 target's pluck is chosen among the safe candidates predicted valid above
    ``alpha_play`` (``GuzhengLearner.choose``): the least ``(D mean - level)^2 + w D std^2``
    with this ``w``. 0 is V-C's rule, D's mean alone (main's behaviour up to session 12); 1 the
    expected squared error under D's posterior (its noise taken as constant); larger keeps the
    choice nearer D's data. On the targets of main's dev runs (seeds 10/12/14) those chosen far
    from D's data (D std above 2.3-2.7 dB, the top third) were heard 3.3-3.8 dB louder than
    D predicted, those near it (std below 1.7 dB, the bottom third) 0.4-1.1 dB. Chosen on those dev runs,
    resumed at the target stage: ``target_loudness_error_db`` 3.00/3.66/4.67 -> 2.99/3.37/4.06
    (w = 1: 2.81/3.11/4.61), at 20 levels 3.32/3.85/3.72 -> 3.06/3.20/3.36. Verify s13 (seeds
    0-4, plugin README): 3.34 -> 3.05 dB, every claim's status as in verify s11, so by the rule
    set before it 4 is the default. The levels (each string's explored range) are the same for
    every ``w``."""
    melody_rehearsals: Annotated[int, Range(ge=0, le=10)] = 3
    """How often, at most, each note of a melody is tried alone before the take
    (``GuzhengLearner.rehearse``, rehearsal.py): its surest pluck is played and heard by the
    robot's own ears, the outcome added to copies of V and D, and, if it was heard more than
    ``rehearsal.REHEARSAL_TOLERANCE_DB`` off its level, the surest pluck under the updated
    models is tried next; the take plays, per note, the tried pluck heard nearest its level. 0:
    no rehearsal (main's behaviour up to session 13). 3 chosen by a rule set before the
    comparison, on 24 development takes (dev seeds 10/12/14 resumed at the target stage, four
    development melodies rendered by session 12, two noise draws; plugin README, session 14):
    melody_dynamics_spearman 0.607 -> 0.728 (17 takes better, 7 worse; per seed 0.674 -> 0.731,
    0.613 -> 0.722, 0.536 -> 0.731), melody_note_accuracy 0.911 -> 0.913 (per seed 0.901 ->
    0.914, 0.920 -> 0.925, 0.911 -> 0.899). Costs at most 3 plucks per note, played before
    the take; none in the exploration."""
    melody_dress_rehearsals: Annotated[int, Range(ge=0, le=5)] = 0
    """How many dress rehearsals follow the notes' rehearsal (``GuzhengLearner.rehearse``,
    rehearsal.py; with ``melody_rehearsals`` on): the whole melody is played once as the take
    would be and heard by the robot's own ears; a note not heard at its pitch within
    ``rehearsal.DRESS_SEARCH_S`` of its onset is played ``rehearsal.DRESS_RAISE_DB`` louder
    (its surest pluck at the raised level), one heard more than ``onset_window_s`` off its
    onset starts that much earlier or later; the take keeps the noise draw it would get
    without them. 0: none (the default). Measured with 1 on session 14's 24 development takes
    (plugin README, session 15): melody_note_accuracy 0.915 -> 0.900, melody_dynamics_spearman
    0.730 -> 0.723; the robot's ears heard nearly every note in the dress rehearsal, and the
    take's losses are drawn in the take (the arm's jitter at the soft end), so it is off."""
    melody_soft_end_raise_db: Annotated[float, Range(ge=0, le=30)] = 6.0
    """How far above the lowest explored level the melody's loudness scale starts (dB;
    performance.soft_end_raised, ``performance.SOFT_END_RAISE_DB`` = 6 measured in sessions 9-12).
    9 with the rehearsal, on session 14's 24 development takes (plugin README, session 15):
    melody_note_accuracy 0.915 -> 0.896, melody_dynamics_spearman 0.730 -> 0.609."""
    melody_soft_repeat_place: Annotated[float, Range(ge=0, le=1)] = 0.0
    """Notes at or below this place of the melody's dynamic range (dynamics.py, 0 the softest
    note, 1 the loudest) have each rehearsal pluck played twice (``GuzhengLearner._replay_soft``):
    the pluck is settled only if both plays are heard within the rehearsal's tolerance, and is
    judged by its worse play (rehearsal.worse_play), so a soft pluck that the arm's jitter
    sometimes leaves unheard is found out before the take. 0: no note is repeated (the
    default). 0.25 on session 14's 24 development takes (plugin README, session 15):
    melody_note_accuracy 0.915 -> 0.926 (missed notes 19 -> 15), melody_dynamics_spearman
    0.730 -> 0.699; not kept (the rule asked +1/32 with Spearman within 0.02)."""
    melody_dress_ears: str = "own"
    """Which ears hear the dress rehearsals: ``own`` (the plugin's percepts, which judge its
    plucks) or ``core`` (``musician.hearing.transcribe``, the core's transcriber, with which the
    robot heard the target recording)."""

    def __post_init__(self) -> None:
        if not self.strings:
            raise ConfigError("strings must name at least one string", hint="e.g. strings=fis4,a4")
        if self.timestep_s <= 0 or self.timestep_s > 0.005:
            raise ConfigError(f"timestep_s must be in (0, 0.005], got {self.timestep_s}")
        if self.melody_rehearsals == 0 and (self.melody_dress_rehearsals > 0
                                            or self.melody_soft_repeat_place > 0):
            raise ConfigError("melody_dress_rehearsals and melody_soft_repeat_place need "
                              "melody_rehearsals > 0 (they act in the notes' rehearsal)")
        if self.melody_dress_ears not in ("own", "core"):
            raise ConfigError(f"melody_dress_ears must be own or core, got {self.melody_dress_ears!r}")
        if not 0.0 < self.alpha_explore < 1.0 or not 0.0 < self.alpha_play < 1.0:
            raise ConfigError("alpha_explore and alpha_play must lie in (0, 1)")
        if self.delta_y_min_m >= self.delta_y_max_m:
            raise ConfigError("delta_y_min_m must be below delta_y_max_m")
        if self.delta_z_min_m >= self.delta_z_max_m or self.rho_min_rad >= self.rho_max_rad:
            raise ConfigError("delta_z_min_m/rho_min_rad must be below delta_z_max_m/rho_max_rad")
        if self.geometry_valid_plucks < 0 or (self.avpe_plucks is not None and self.avpe_plucks < 0):
            raise ConfigError("pluck counts must be non-negative")
        if len(self.truth_grid) != 2 or min(self.truth_grid) < 2:
            raise ConfigError("truth_grid needs two sizes of at least 2, e.g. 12,10")
        if self.max_string_force_n <= 0:
            raise ConfigError("max_string_force_n must be positive")
        unknown = [s for s in (*self.strings, *self.focus_strings) if s not in ALL_KEYS]
        if unknown:
            raise ConfigError(f"unknown string key(s) {', '.join(unknown)}",
                              hint=f"valid keys: {', '.join(ALL_KEYS)}")
        missing = [s for s in self.focus_strings if s not in self.strings]
        if missing:
            raise ConfigError(f"focus string(s) {', '.join(missing)} are not explored",
                              hint="add them to strings or change focus_strings")
        for name, keys in (("strings", self.strings), ("focus_strings", self.focus_strings)):
            twice = sorted({k for k in keys if list(keys).count(k) > 1})
            if twice:
                raise ConfigError(f"{name} names {', '.join(twice)} more than once",
                                  hint=f"give each string once, e.g. {name}={','.join(dict.fromkeys(keys))}")
        if self.geometry_valid_plucks > self.geometry_max_plucks:
            raise ConfigError(f"geometry_valid_plucks ({self.geometry_valid_plucks}) exceeds "
                              f"geometry_max_plucks ({self.geometry_max_plucks}): the geometry "
                              "stage would stop before it could reach its valid plucks",
                              hint="raise geometry_max_plucks or lower geometry_valid_plucks")


ALL_KEYS = ("d2", "e2", "fis2", "a2", "b2", "d3", "e3", "fis3", "a3", "b3", "d4", "e4", "fis4",
            "a4", "b4", "d5", "e5", "fis5", "a5", "b5", "d6")
"""The 21 strings, D-major pentatonic from D2 to D6, low to high."""
