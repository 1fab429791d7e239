"""Configuration of the xylophone-playing Psyonic hand (seed 002, "Learning Tone").

Defaults are the paper's parameters (Tables I-III, Sections III-IV) where the paper gives them;
the simulation's physical constants are documented where they are chosen. Units: seconds (``_s``),
metres (``_m``), newtons (``_n``), Hz (``_hz``), radians unless a name says ``_deg``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from musician.domains import Range
from musician.errors import ConfigError

THUMB_MOVES_DEG: tuple[float, ...] = (-20.0, -10.0, 0.0, 5.0, 10.0, 20.0)
"""Table I: thumb joint move (degrees) per discrete action 0..5."""

WRIST_MOVES_RAD: tuple[float, ...] = (-0.075, -0.0375, -0.01875, 0.0, 0.01875, 0.0375, 0.075)
"""Table II: wrist joint move (radians) per discrete action 0..6."""

PAPER_LEARNING_RATE = 0.03
"""Table III's learning rate. In simulation it makes PPO collapse (see the README and
``scripts/lr_sweep.py``); :attr:`XylophoneConfig.learning_rate` defaults to the value that works."""

PAPER_TIMING_SCALE_S = 2.0
"""The normaliser of Eq. 6 as printed (``|t_rec - t_ref| / 2``); see ``timing_scale_s``."""


@dataclass
class XylophoneConfig:
    """Every tunable of the xylophone pipeline."""

    # --- task ---------------------------------------------------------------------------------
    control: Literal["thumb", "thumb_wrist"] = "thumb_wrist"
    """Mallet holding method (Sec. III-B): thumb-control or thumb-wrist-control."""
    double_hit: bool | None = None
    """Use the double-hit amplitude weight (Table III: 30 instead of 10). ``None``: decide from the
    number of strikes heard in the target (two or more: double hit)."""
    timestep_s: Annotated[float, Range(gt=0, le=0.005)] = 1.0 / 600.0
    """MuJoCo physics step (20 steps per 30 Hz control period)."""
    control_hz: Annotated[float, Range(ge=1, le=600)] = 30.0
    """Position-control rate of thumb and wrist (Sec. III-B)."""
    episode_s: Annotated[float, Range(gt=0, le=20)] = 2.0
    """Audio recorded per episode (Sec. IV-A)."""
    action_s: Annotated[float, Range(gt=0, le=20)] = 1.5
    """Actions are taken only in the first 1.5 s, then the hand holds still (Sec. IV-A)."""
    reset_s: Annotated[float, Range(ge=0, le=60)] = 1.0
    """The real robot's reset time between episodes (for the benchmark's real-time comparison)."""

    # --- xylophone (instrument) ---------------------------------------------------------------
    bar_notes: Annotated[tuple[int, ...], Range(ge=0, le=127, min_items=1, max_items=32)] = (
        84, 86, 88, 89, 91, 93, 95, 96)
    """MIDI notes of the bars: the C major scale C6..C7 (the recordings' key B is B6 = 95)."""
    strike_note: Annotated[int, Range(ge=0, le=127)] = 95
    """The bar the strike is learned on (key B of the recordings)."""
    tuning_a4_hz: Annotated[float, Range(ge=400, le=480)] = 443.0
    """Reference pitch; calibrated: the recordings' B6 sounds at 1989 Hz (A4 = 443 Hz)."""
    bar_spacing_m: Annotated[float, Range(gt=0, le=0.5)] = 0.045
    bar_width_m: Annotated[float, Range(gt=0, le=0.5)] = 0.036
    bar_thickness_m: Annotated[float, Range(gt=0, le=0.1)] = 0.018
    bar_length_b6_m: Annotated[float, Range(gt=0, le=1)] = 0.17
    """Length of the B6 bar; the others scale as 1/sqrt(f) (uniform bars of equal thickness)."""
    bar_density_kg_m3: Annotated[float, Range(gt=0, le=20000)] = 850.0
    """Rosewood."""
    support_stiffness_n_m: Annotated[float, Range(gt=0, le=1e6)] = 3000.0
    """Felt support cords under the nodal points, per bar (vertical)."""
    support_damping_ns_m: Annotated[float, Range(ge=0, le=1e4)] = 4.0
    contact_timeconst_s: Annotated[float, Range(gt=0, le=1)] = 0.012
    """MuJoCo soft-contact time constant of mallet head and bar (at least ~8 physics steps:
    stiffer contacts chatter when the thumb presses the mallet onto the bar)."""
    contact_dampratio: Annotated[float, Range(gt=0, le=10)] = 0.6
    """MuJoCo contact damping ratio; below 1 the head rebounds (with the grip's compliance the
    mallet bounces off the bar)."""
    max_contact_force_n: Annotated[float, Range(gt=0, le=1e5)] = 400.0
    """Safety limit on any contact force on the bars (a hard mallet at 3 m/s peaks near
    m v / tau = 300 N; rosewood bars take far more)."""
    rest_after_s: Annotated[float, Range(ge=0, le=1)] = 0.012
    """A mallet still touching a bar this long after impact rests on it and damps it."""
    contact_merge_s: Annotated[float, Range(ge=0, le=0.1)] = 0.0
    """A contact with the bar the mallet just left that begins less than this (s) after the last
    one ended continues it: no impact of its own, and the rest goes on at once. The simulated
    mallet lying on a bar leaves it for 1.7-3.3 ms and lands again every 26-30 ms at 0.30-0.58
    m/s, where the real one stays on the bar (plugin README, "The mallet buzzes on the bar"). 0
    (the default, the model before session 29): every contact is a new one. An option, off:
    adopting it changes every episode after a strike (its sound, and its motion: a merged landing
    makes no slip in the grasp), and ``rest_damping_per_s`` was
    fitted without it (with 0.005 s, ``calibrate_robot.py --contact-merge-s 0.005`` refits it at
    17.4)."""
    rest_damping_per_s: Annotated[float, Range(ge=0, le=1e4)] = 31.7
    """Extra decay rate (1/s) of every partial while the mallet rests on the bar, fitted
    (``scripts/calibrate_robot.py``) so that pressed strikes decay as the real robot's resting
    ones: fundamental 17.9 1/s (median) resting against 1.59 1/s lifted (a pressed simulated
    mallet chatters, resting only part of the time, hence more than their difference)."""

    # --- audio model ----------------------------------------------------------------------------
    sample_rate: Annotated[int, Range(ge=8000, le=192000)] = 44100
    min_impact_speed_m_s: Annotated[float, Range(ge=0, le=10)] = 0.3
    """Contacts slower than this make no sound of their own: the mallet settling, or chattering
    while the thumb presses it onto the bar (its rests damp the bar instead)."""
    mallet_modulus_pa: Annotated[float, Range(gt=0, le=1e12)] = 4.0e9
    """Effective Young's modulus E* of the Hertz contact of mallet head and bar."""
    subsample_onsets: bool = False
    """Impacts at their continuous contact time: the contact's start is interpolated within the
    physics step (from the penetration and the approach speed), and the synthesiser starts the
    partials with the phase they have run by the first sample (``audio.BarSynth``). ``False`` is
    the model before session 20 and still the default (zero phase on a whole sample, contacts on
    the 600 Hz grid), under which B6 sounds 3-6 % softer than the other bars for the same strike.
    Session 20's keep rule for making it the default was not met (plugin README): ``True``
    halves that bias (+4.5 % to +2.3 % over Twinkle's bars) but does not remove it, since a
    44.1 kHz sampling of B6's 10.4 kHz partial still loses more of its peak than the others'.
    ``strike_gain`` is fitted with ``False``."""
    # --- the real robot's sound chain (scripts/calibrate_robot.py -> data/robot_calibration.json;
    # fitted on the authors' recordings of the real hand, not on the human targets) -----------
    noise_db: Annotated[float, Range(ge=-200, le=-20)] = -58.1
    """Recording noise floor (white, RMS dB re full scale): the median floor of the real robot's
    33 non-silent recordings (10-90 %: -63.5 .. -51.7 dB)."""
    noise_spread_db: Annotated[float, Range(ge=0, le=40)] = 5.3
    """Episode-to-episode standard deviation of the noise floor (dB, seeded): the real
    recordings' spread."""
    servo_noise_db: Annotated[float, Range(ge=-200, le=0)] = -45.0
    """Servo (motor) noise while the thumb or wrist moves (white, RMS dB re full scale, a
    Hann-shaped burst over every 30 Hz period in which a joint moves more than
    ``servo_noise_move_deg``): the median of the real recordings' loudest strike-free windows of
    the first 1.5 s (an upper bound: strike tails outside the bar's partials count too)."""
    servo_noise_move_deg: Annotated[float, Range(ge=0, le=90)] = 0.5
    """A joint that moves more than this within a 30 Hz period (degrees) is heard (assumption:
    the servo whines whenever it drives)."""
    strike_gain: Annotated[float, Range(gt=0, le=10)] = 0.968
    """Scale of every impact's sound so that the hardest strike the simulated hand can make
    peaks where the real robot's loudest strike does (0.77)."""

    # --- robot (actuator) ---------------------------------------------------------------------
    thumb_rest_deg: Annotated[float, Range(ge=-90, le=90)] = 15.0
    """Thumb angle at the start of an episode (mallet raised above the bar)."""
    thumb_range_deg: Annotated[tuple[float, float], Range(ge=-90, le=90)] = (-25.0, 40.0)
    """Range of the thumb pitch joint holding the mallet (contact with the bar near -10.7 deg)."""
    thumb_kp: Annotated[float, Range(gt=0, le=1e4)] = 12.0
    """Thumb position-servo stiffness (N m/rad)."""
    thumb_kv: Annotated[float, Range(ge=0, le=1000)] = 0.30
    """Thumb servo damping (N m s/rad)."""
    thumb_max_torque_nm: Annotated[float, Range(gt=0, le=100)] = 1.6
    thumb_deadband_deg: Annotated[float, Range(ge=0, le=45)] = 2.5
    """Under-actuation: the thumb drive ignores target changes smaller than this (degrees)."""
    thumb_sticky_deadband_deg: Annotated[float, Range(ge=0, le=45)] = 4.0
    """The larger deadband in the sticky angle band (the thumb is worse at certain angles)."""
    thumb_sticky_band_deg: Annotated[tuple[float, float], Range(ge=-90, le=90)] = (-5.0, 20.0)
    thumb_deadband_spread: Annotated[float, Range(ge=0, le=1)] = 0.15
    """Relative per-episode spread of the thumb's deadband (seeded): the thumb is not reliable."""
    thumb_friction_nm: Annotated[float, Range(ge=0, le=10)] = 0.08
    """Coulomb friction of the thumb joint (N m)."""
    thumb_noise_deg: Annotated[float, Range(ge=0, le=45)] = 0.7
    """Standard deviation of the thumb's execution error per command (degrees, seeded)."""
    wrist_noise_rad: Annotated[float, Range(ge=0, le=1)] = 0.003
    """Standard deviation of the wrist's execution error per command (rad, seeded; assumption:
    a tenth of Table II's smallest move, the wrist being the precise joint)."""
    servo_latency_s: Annotated[float, Range(ge=0, le=1)] = 0.068
    """Mean delay from a command to the servo acting on it (s): the real robot's earliest
    strikes sound later than the simulated hand's fastest by this much (strike-to-sound
    latency, ``scripts/calibrate_robot.py``)."""
    servo_latency_jitter_s: Annotated[float, Range(ge=0, le=1)] = 0.01
    """Episode-to-episode standard deviation of the servo latency (s, seeded; assumption: ROS
    and serial-bus scheduling jitter of a few ms to a 30 Hz period)."""
    encoder_noise_deg: Annotated[float, Range(ge=0, le=45)] = 0.3
    """Standard deviation of the joint encoders' reading (degrees; the wrist's in the same
    angle, seeded per observation; assumption: the Psyonic thumb's position feedback
    resolves about 0.3 degree)."""
    strike_threshold_sd_deg: Annotated[float, Range(ge=0, le=45)] = 4.0
    """Trial-to-trial spread of the angle at which the mallet meets the bar (degrees, seeded
    per episode): the mallet sits at a different angle in the grasp each time, so a move near
    the threshold strikes in some trials and not in others (the paper's thumb problem, Sec.
    V-B; assumption: a quarter of a -20 deg move)."""
    mallet_slip_sd_deg: Annotated[float, Range(ge=0, le=45)] = 1.5
    """At every impact the mallet turns in the grasp by a random angle of this standard
    deviation (degrees, seeded; assumption)."""
    grip_stiffness_nm: Annotated[float, Range(gt=0, le=1e4)] = 12.0
    """Compliance of the fingers and shaft holding the mallet (N m/rad about the thumb axis)."""
    grip_damping_nms: Annotated[float, Range(ge=0, le=1000)] = 0.08
    """Damping of the grip (N m s/rad)."""
    wrist_kp: Annotated[float, Range(gt=0, le=1e4)] = 40.0
    """Wrist servo stiffness (N m/rad): precise, slower than the thumb."""
    wrist_kv: Annotated[float, Range(ge=0, le=1000)] = 2.0
    wrist_range: Annotated[tuple[float, float], Range(ge=-1.5708, le=1.5708)] = (-0.2, 0.3)
    """Range of the wrist joint (rad) in thumb-wrist control."""
    arm_move_s: Annotated[float, Range(gt=0, le=10)] = 0.6
    """Duration of the predefined arm motion from one bar to another (minimum jerk)."""

    # --- rewards (Eq. 3-8, Table III) ---------------------------------------------------------
    weight_step: Annotated[float, Range(ge=0, le=1e4)] = 0.1
    weight_amplitude: Annotated[float, Range(ge=0, le=1e4)] = 10.0
    weight_amplitude_double: Annotated[float, Range(ge=0, le=1e4)] = 30.0
    weight_shape: Annotated[float, Range(ge=0, le=1e4)] = 0.5
    weight_timing: Annotated[float, Range(ge=0, le=1e4)] = 10.0
    weight_times: Annotated[float, Range(ge=0, le=1e4)] = 10.0
    weight_movement: Annotated[float, Range(ge=0, le=1e4)] = 0.005
    strike_jump: Annotated[float, Range(ge=0, le=10)] = 0.1
    """Eq. 3: a step whose peak amplitude rises by more than this over the previous step strikes."""
    timing_scale_s: Annotated[float, Range(gt=0, le=100)] = 0.5
    """Eq. 6: a strike's time error (s) is divided by this, with no cap (the term never goes
    flat); a missing strike counts as an error of ``episode_s``. The paper prints 2 (the
    episode, ``PAPER_TIMING_SCALE_S``); with it a strike 0.4 s late costs only 2 of the reward's
    points and the policy learned strikes 76-512 ms off (README)."""
    shape_scale: Annotated[float, Range(gt=0, le=1e9)] = 1000.0
    """Eq. 7: the accumulated DTW cost of the log filterbanks is divided by this (the authors'
    ``onset_shape_reward``: ``diff / 1000``; the paper gives no normaliser)."""
    shape_cap: Annotated[float, Range(gt=0, le=1e6)] = 20.0
    """Eq. 7: the normalised DTW cost is capped at this (the authors' ``min(diff / 1000, 20)``)."""
    window_s: Annotated[float, Range(gt=0, le=2)] = 0.1
    """Eq. 3: half width of the sliding window W of the reference around the current step."""
    onset_delta: Annotated[float, Range(ge=0, le=10)] = 0.3
    """Eq. 6: peak-picking threshold of the normalised spectral-flux onset envelope."""
    onset_wait_s: Annotated[float, Range(ge=0, le=10)] = 0.1
    """Eq. 6: minimum time between two strikes."""
    strike_min_amplitude: Annotated[float, Range(ge=0, le=10)] = 0.1
    """An onset counts as a strike if the peak amplitude after it exceeds this (Eq. 3's 0.1)."""
    n_mels: Annotated[int, Range(ge=1, le=256)] = 40
    """Mel bands of the evaluator's ``dtw_shape_distance`` (log mel energies compared by DTW).
    Not the reward's: Eq. 7's shape reward, which PPO and the scripted search optimise, uses the
    authors' 26 log filterbank energies (``percepts.log_filterbank``), whatever this is."""

    # --- learner (PPO, Table III) -------------------------------------------------------------
    net_arch: Annotated[tuple[int, ...], Range(ge=1, le=4096, min_items=1, max_items=8)] = (64, 64)
    n_epochs: Annotated[int, Range(ge=1, le=1000)] = 20
    n_steps: Annotated[int, Range(ge=2, le=100000)] = 1000
    batch_size: Annotated[int, Range(ge=2, le=100000)] = 100
    gamma: Annotated[float, Range(ge=0, le=1)] = 0.99
    gae_lambda: Annotated[float, Range(ge=0, le=1)] = 0.95
    ent_coef: Annotated[float, Range(ge=0, le=1)] = 0.01
    learning_rate: Annotated[float, Range(gt=0, le=1)] = 1.0e-2
    """The value that works in simulation; the paper's 0.03 (:data:`PAPER_LEARNING_RATE`)
    diverges (documented in the README with its learning curve)."""
    learning_rate_schedule: Literal["constant", "linear"] = "linear"
    """``"linear"`` anneals the learning rate from ``learning_rate`` to 0 over the training
    (SB3's ``progress_remaining``); ``"constant"`` keeps it (the paper gives a single value)."""
    clip_range: Annotated[float, Range(gt=0, le=10)] = 0.2
    n_envs: Annotated[int, Range(ge=1, le=64)] = 2
    """Training environments: the first in the main process, each other one in a worker
    process (SB3 ``SubprocVecEnv``, ``parallel.py``; 1: the world's own scene, no worker): both
    cores of the machine. ``n_steps`` (Table III's 1000 per update) is split among them; same
    seed, same metrics for a given ``n_envs``."""
    train_steps: Annotated[int, Range(ge=0, le=5000000)] = 120000
    """Environment steps of PPO training (45 steps per 2-s episode: 2666 episodes)."""
    checkpoint_every_steps: Annotated[int, Range(ge=0, le=5000000)] = 5000
    """Every this many training steps (rounded up to whole PPO updates) the deterministic policy
    plays ``checkpoint_episodes`` episodes on a scene of its own and its mean episode reward (the
    audio reward, nothing else) is recorded; the policy that scored best is the one kept. 0 keeps
    the last policy."""
    checkpoint_episodes: Annotated[int, Range(ge=1, le=1000)] = 10
    """Episodes of each checkpoint's deterministic trial."""
    eval_episodes: Annotated[int, Range(ge=1, le=1000)] = 20
    """Evaluation episodes of the trained policy (the performance)."""
    scripted_lead_steps: Annotated[tuple[int, ...], Range(ge=0, le=60, min_items=1, max_items=60)] = (0, 1, 2, 3, 4, 6)
    """Baseline ``--learner scripted``: how many 30 Hz steps before each reference strike the
    open-loop strike starts (grid)."""
    scripted_hold_steps: Annotated[tuple[int, ...], Range(ge=1, le=60, min_items=1, max_items=60)] = (1, 2, 3)
    """Baseline ``scripted``: steps of the down move and as many of the mirrored up move (grid)."""
    scripted_trials: Annotated[int, Range(ge=1, le=100)] = 2
    """Baseline ``scripted``: episodes that score each open-loop candidate (mean reward)."""
    scripted_confirm_top: Annotated[int, Range(ge=0, le=1000)] = 0
    """Baseline ``scripted``: this many candidates of the best screening reward (``scripted_trials``
    episodes each) are scored again on ``scripted_confirm_trials`` fresh episodes, and the best
    of those fresh means is kept (0, the default: the screening's best, as before). Why: with the
    uncertain hand two episodes do not tell a sure strike from one that misses one time in five,
    so the screening's best is often a lucky one (a winner's curse); fresh trials are not biased
    by the choice. Off by default: its keep rule (session 19, ten references x 5 seeds) could not
    be completed (README, "Session 19"); 10 with ``scripted_confirm_trials`` 10 is the setting
    measured there."""
    scripted_confirm_trials: Annotated[int, Range(ge=1, le=100)] = 10
    """Baseline ``scripted``: fresh episodes per confirmed candidate (see ``scripted_confirm_top``)."""
    twinkle: bool = True
    """Play "Twinkle Twinkle Little Star" with the learned strike after evaluation (V-D)."""
    twinkle_notes: Annotated[int, Range(ge=1, le=42)] = 14
    """How many notes of the melody to play (14: the first two phrases; the melody,
    ``learner.TWINKLE``, has 42)."""
    note_interval_s: Annotated[float, Range(gt=0, le=60)] = 2.0
    """One note every 2 s (V-D), in the open-loop demo ``PPOLearner.play_twinkle`` and the
    benchmark's real-robot time only: the Twinkle a run plays and scores is one closed-loop
    ``episode_s`` episode per note, so its notes are ``episode_s`` apart whatever this is."""
    repertoire_peaks: Annotated[tuple[float, ...], Range(gt=0, le=0.95, min_items=1, max_items=8)] = (
        0.3, 0.45, 0.6)
    """Learners ``repertoire`` / ``repertoire_scripted``: the loudness levels of the strike
    repertoire, as the peak amplitude (full scale 1) of each level's reference strike (the
    plugin's human reference scaled to it); one strike is learnt per level. Magnitudes: the
    human recordings' own levels (``amp03``, ``amp045``, ``amp06`` of the paper's and the dev
    recordings), inside the real robot's achievable peaks (0.10-0.77, robot calibration)."""

    def __post_init__(self) -> None:
        if self.control not in ("thumb", "thumb_wrist"):
            raise ConfigError(f"control must be 'thumb' or 'thumb_wrist', got {self.control!r}")
        if not 0 < self.action_s <= self.episode_s:
            raise ConfigError("action_s must lie in (0, episode_s]",
                              hint="the paper acts 1.5 s of a 2 s episode")
        if self.timestep_s <= 0 or self.timestep_s > 0.005:
            raise ConfigError(f"timestep_s must be in (0, 0.005], got {self.timestep_s}")
        if self.strike_note not in self.bar_notes:
            raise ConfigError(f"strike_note {self.strike_note} is not one of the bars {self.bar_notes}")
        if list(self.bar_notes) != sorted(set(self.bar_notes)):
            raise ConfigError("bar_notes must be ascending and unique")
        if self.train_steps < 0 or self.eval_episodes < 1:
            raise ConfigError("train_steps must be >= 0 and eval_episodes >= 1")
        if self.learning_rate_schedule not in ("constant", "linear"):
            raise ConfigError("learning_rate_schedule must be 'constant' or 'linear', "
                              f"got {self.learning_rate_schedule!r}")
        if self.checkpoint_every_steps < 0 or self.checkpoint_episodes < 1:
            raise ConfigError("checkpoint_every_steps must be >= 0 and checkpoint_episodes >= 1")
        if self.scripted_confirm_top < 0 or self.scripted_confirm_trials < 1:
            raise ConfigError("scripted_confirm_top must be >= 0 and scripted_confirm_trials >= 1")
        if (self.scripted_trials < 1 or not self.scripted_lead_steps or not self.scripted_hold_steps
                or min(self.scripted_lead_steps) < 0 or min(self.scripted_hold_steps) < 1):
            raise ConfigError("scripted_trials and scripted_hold_steps must be >= 1, "
                              "scripted_lead_steps >= 0 (and neither grid empty)")
        if self.n_steps < 2 or self.batch_size < 2:
            raise ConfigError("n_steps and batch_size must be at least 2")
        if self.n_envs < 1 or self.n_steps % self.n_envs or self.n_steps // self.n_envs < 2:
            raise ConfigError(f"n_steps ({self.n_steps}) must be a multiple of n_envs "
                              f"({self.n_envs}), at least 2 steps per environment",
                              hint="n_steps is the steps per update over all environments")
        for name in ("thumb_range_deg", "wrist_range", "thumb_sticky_band_deg"):
            low, high = getattr(self, name)
            if not low < high:
                raise ConfigError(f"{name} must be (low, high) with low < high, got {(low, high)}")
        if not self.thumb_range_deg[0] <= self.thumb_rest_deg <= self.thumb_range_deg[1]:
            raise ConfigError(f"thumb_rest_deg {self.thumb_rest_deg} lies outside thumb_range_deg "
                              f"{self.thumb_range_deg}")

    @property
    def control_period_s(self) -> float:
        """Seconds between two position commands (1/30 s)."""
        return 1.0 / self.control_hz

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control period."""
        return max(1, int(round(self.control_period_s / self.timestep_s)))

    @property
    def action_steps(self) -> int:
        """Agent steps per episode: the 45 control periods of the first 1.5 s."""
        return int(round(self.action_s * self.control_hz))

    @property
    def episode_steps(self) -> int:
        """Control periods per episode (60 for 2 s)."""
        return int(round(self.episode_s * self.control_hz))
