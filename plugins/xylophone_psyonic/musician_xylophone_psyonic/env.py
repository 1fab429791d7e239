"""The gymnasium environments of Sec. IV: thumb-control and thumb-wrist-control.

Importing this module registers ``musician/XylophoneThumb-v0`` (Discrete(6), Eq. 1, reference
``amp043_05.wav``) and ``musician/XylophoneThumbWrist-v0`` (MultiDiscrete([6, 7]), Eq. 2,
reference ``amp06_013.wav``); ``gymnasium.make(id, target=path)`` takes another reference.

One episode records 2 s of audio at 44.1 kHz. The agent acts on each of the 45 control periods of
the first 1.5 s; its last step then simulates the remaining 0.5 s with the hand holding still and
adds the end-of-episode rewards. Physics is MuJoCo through the backends plugin's
:class:`~musician_backends.mujoco_backend.MujocoBackend`; audio is synthesised step by step from
the impacts the simulation produced (:class:`~musician_xylophone_psyonic.audio.BarSynth`).

Every reward term is logged in ``info["terms"]`` (unweighted, this step) and, at the end of the
episode, ``info["episode_terms"]`` (unweighted sums over the episode) and ``info["strikes"]``.
The same seed gives the same episode: everything uncertain about the real hand is drawn from
the generator ``reset(seed=...)`` seeds: the thumb's friction and execution errors, the wrist's
execution errors, the servo latency of the episode (commands act ``servo_latency_s`` late),
the encoders' noise in every observation, the angle at which the mallet sits in the grasp (the
strike threshold, different in every trial: the paper's thumb problem), the mallet's slip at
every impact, the episode's noise floor and the servo noise while a joint drives.

A blown-up simulation raises :class:`~musician.errors.SimulationError` (from the backend, or here
for a non-finite observation or reward); PPO never sees a NaN.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from musician.errors import ConfigError, SimulationError

from musician_xylophone_psyonic.audio import BarSynth, noise
from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.rewards import END_TERMS, TERMS, Reference, RewardFunction

DATA_DIR = Path(__file__).parent / "data"
THUMB_ID = "musician/XylophoneThumb-v0"
THUMB_WRIST_ID = "musician/XylophoneThumbWrist-v0"
DEFAULT_TARGETS = {"thumb": "amp043_05.wav", "thumb_wrist": "amp06_013.wav"}


MAX_LIFT_M = 0.03
"""Largest height offset over a bar that ``reset(options={"lift_m": ...})`` accepts (m; a stated
bound, not a measured one: session 16's calibration tried -12 to +4 mm)."""


@lru_cache(maxsize=8)
def hann(n: int) -> np.ndarray:
    """``np.hanning(n)``, computed once per length (read-only)."""
    window = np.hanning(n)
    window.flags.writeable = False
    return window


def read_reference(target: Any, sample_rate: int) -> np.ndarray:
    """Samples of a reference: a path (WAV/FLAC), an Audio, or an array."""
    from musician.audio_io import read_audio
    from musician.types import Audio

    if target is None:
        raise ConfigError("no reference audio given")
    if isinstance(target, Audio):
        return np.asarray(target.samples, np.float64)
    if isinstance(target, (str, Path)):
        path = Path(target)
        if not path.is_absolute() and not path.exists():
            path = DATA_DIR / path
        return np.asarray(read_audio(path, sample_rate).samples, np.float64)
    return np.asarray(target, np.float64)


class XylophoneEnv(gym.Env):
    """Strike the xylophone's B bar so that it sounds like the reference recording.

    Parameters
    ----------
    control:
        ``"thumb"`` or ``"thumb_wrist"`` (overrides ``config.control``).
    target:
        The reference: path, :class:`musician.Audio` or samples (44.1 kHz); default per control.
    config:
        The plugin config (defaults if ``None``).
    backend, instrument, actuator:
        Components of an existing :class:`musician.World` to drive (the learner passes them); if
        ``None`` the environment builds its own MuJoCo scene.
    audio_reward:
        ``False`` skips the audio and every audio reward (only the movement penalty remains): the
        benchmark's measure of what the audio costs.
    """

    metadata = {"render_modes": []}

    def __init__(self, control: str | None = None, target: Any = None,
                 config: XylophoneConfig | None = None, backend: Any = None,
                 instrument: Any = None, actuator: Any = None, audio_reward: bool = True) -> None:
        from dataclasses import replace

        from musician.threads import single_threaded_blas

        single_threaded_blas()
        config = config or XylophoneConfig()
        if control is not None and control != config.control:
            config = replace(config, control=control)
        self.config = config
        if backend is None:
            from musician_backends.mujoco_backend import MujocoBackend

            from musician_xylophone_psyonic.instrument import Xylophone
            from musician_xylophone_psyonic.robot import PsyonicArm

            instrument, actuator = Xylophone(config), PsyonicArm(config)
            backend = MujocoBackend()
            backend.load([instrument.model(), actuator.model()], timestep_s=config.timestep_s)
            self._owns_backend = True
        else:
            self._owns_backend = False
        self.backend, self.instrument, self.actuator = backend, instrument, actuator
        self.sample_rate = int(config.sample_rate)
        target = target if target is not None else DEFAULT_TARGETS[config.control]
        self.reference = Reference.from_audio(read_reference(target, self.sample_rate),
                                              self.sample_rate, config)
        self.rewards = RewardFunction(config, self.reference, self.sample_rate)
        self.wrist = config.control == "thumb_wrist"
        self.audio_reward = bool(audio_reward)
        self.action_space = actuator.action_space
        dim = 4 if self.wrist else 2
        self.observation_space = spaces.Box(-3.0, 3.0, shape=(dim,), dtype=np.float32)
        self.synth = BarSynth(instrument.modes, self.sample_rate, config.rest_damping_per_s,
                               config.subsample_onsets)
        self.n_samples = int(round(config.episode_s * self.sample_rate))
        self.period_samples = int(round(self.sample_rate / config.control_hz))
        self._audio = np.zeros(self.n_samples)
        self._t = 0
        self._sim_rng = np.random.default_rng(0)
        self._episode_terms = dict.fromkeys(TERMS, 0.0)
        self.episode_start_rng: dict | None = None
        """State of :attr:`np_random` when the current episode started; with
        :attr:`episode_actions` (its actions so far) enough to rebuild the episode exactly
        (:meth:`replay_episode`, for resumed training)."""
        self.episode_actions: list = []

    # -- helpers -------------------------------------------------------------------------------

    def _commanded_joints(self) -> np.ndarray:
        """The commanded joint targets in Eq. 4's units (thumb degrees, wrist 10^-2 rad)."""
        if self.wrist:
            return np.array([np.rad2deg(self._command[0]), self._command[1] * 100.0])
        return np.array([np.rad2deg(self._command[0])])

    def _command_move(self, action: Any) -> None:
        """Integrate one action into the commanded targets, within the joints' ranges (what the
        policy asks for; the servo executes it late, noisily, or not at all)."""
        thumb, wrist = self.actuator.decode(action)
        lo, hi = np.deg2rad(self.config.thumb_range_deg)
        self._command[0] = float(np.clip(self._command[0] + thumb, lo, hi))
        if self.wrist:
            self._command[1] = float(np.clip(self._command[1] + wrist, *self.config.wrist_range))

    def _measured_joints(self) -> tuple[float, float]:
        """Thumb and wrist angles as the encoders read them (rad): true angle plus noise."""
        q, w = self.actuator.joint_angles(self.backend)
        sd = np.deg2rad(self.config.encoder_noise_deg)
        if sd > 0:
            q += sd * float(self._sim_rng.standard_normal())
            w += sd * float(self._sim_rng.standard_normal())
        return q, w

    def _observation(self) -> np.ndarray:
        """Eq. 1 (thumb) or Eq. 2 (thumb-wrist)."""
        phase = 2.0 * np.pi * self._t / self.config.action_steps
        s, c = np.sin(phase), np.cos(phase)
        q, w = self._measured
        obs = [q + s, self._q_prev + c]
        if self.wrist:
            obs += [w + s, self._w_prev + c]
        obs = np.asarray(obs, np.float32)
        if not np.all(np.isfinite(obs)):
            raise self._unstable(f"the joint angles are not finite ({q!r}, {w!r})")
        return np.clip(obs, -3.0, 3.0)

    def _unstable(self, detail: str) -> SimulationError:
        """The error of a blown-up episode (never a NaN observation or reward for PPO)."""
        keys = [k for part in (self.instrument.model(), self.actuator.model())
                for k in part.instability_hints]
        return SimulationError(
            f"the xylophone environment became unstable at t = "
            f"{self.backend.time_s - self._t0:.4f} s of the episode: {detail}",
            hint=f"this usually comes from {', '.join(dict.fromkeys(keys))}: lower them or the "
                 "timestep")

    def _simulate_period(self) -> np.ndarray:
        """One control period of physics; returns its audio.

        Written for speed (it runs 60 times an episode, 20 physics steps each): the servo
        commands due in the period are applied at their physics step, the contact tracker runs
        after every step, and the per-step work is bound to locals."""
        backend, tracker, actuator = self.backend, self.instrument.tracker, self.actuator
        _, data = backend.native
        step, update = backend.step, tracker.update
        pending, origin = self._pending, self._t0
        impacts: list = []
        rests: list = []
        t0 = backend.time_s
        q0, w0 = actuator.joint_angles(backend)
        physics_step = self._physics_step
        for _ in range(self.config.steps_per_control):
            while pending and pending[0][0] <= physics_step:
                actuator.apply_move(backend, pending.pop(0)[1])
            step(1)
            physics_step += 1
            new_impacts, new_rests = update(data, float(data.time) - origin)
            if new_impacts:
                actuator.slip(backend, len(new_impacts))
                impacts += new_impacts
            if new_rests:
                rests += new_rests
            if data.ncon:
                self._max_force = max(self._max_force, backend.max_contact_force_n())
        self._physics_step = physics_step
        end_s = backend.time_s - origin
        if not self.audio_reward:
            return np.zeros(0)
        segment = self.synth.advance(end_s, impacts, rests)
        a = int(round((t0 - origin) * self.sample_rate))
        b = min(self.n_samples, a + len(segment))
        self._audio[a:b] = segment[:b - a]
        q1, w1 = actuator.joint_angles(backend)
        moved_deg = np.rad2deg(max(abs(q1 - q0), abs(w1 - w0)))
        if moved_deg > self.config.servo_noise_move_deg:  # the servos are heard while they drive
            burst = noise(self._sim_rng, b - a, self.config.servo_noise_db)
            self._noise[a:b] += burst * hann(b - a)  # a motor winds up and down
        return self._audio[a:b] + self._noise[a:b]

    def _valid_action(self, action: Any) -> bool:
        """``action_space.contains`` of ``action`` as :meth:`step` checks it (the array, or for
        the thumb alone the integer). An array of the space's own dtype and shape (what PPO
        passes, thumb-wrist) is checked against the bounds directly, the same answer with less
        Python per step; anything else goes to gymnasium."""
        space = self.action_space
        if (self.wrist and type(action) is np.ndarray and type(space) is spaces.MultiDiscrete
                and action.dtype == space.dtype and action.shape == space.shape):
            return all(lo <= v < lo + n for v, lo, n in
                       zip(action.tolist(), space.start.tolist(), space.nvec.tolist()))
        return space.contains(np.asarray(action) if self.wrist else int(np.asarray(action)))

    # -- gymnasium API -------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: mallet raised over the B bar (or over the bar of
        ``options["note"]``, and ``options["lift_m"]`` metres above the trained height),
        everything uncertain drawn for it."""
        super().reset(seed=seed)
        self.episode_start_rng = self.np_random.bit_generator.state
        self.episode_actions = []
        self._sim_rng = np.random.default_rng(int(self.np_random.integers(2 ** 63 - 1)))
        self.backend.reset(0)
        self._t0 = self.backend.time_s
        self.instrument.reset(self.backend, self._sim_rng)
        note = (options or {}).get("note")
        if note is not None and note not in self.instrument.notes:
            raise ValueError(f"note {note} is not one of the bars {self.instrument.notes}")
        lift_m = float((options or {}).get("lift_m", 0.0))
        if not abs(lift_m) <= MAX_LIFT_M:  # NaN fails too
            raise ValueError(f"lift_m {lift_m} must lie within +-{MAX_LIFT_M} m of the trained "
                             "height")
        self.actuator.reset(self.backend, self._sim_rng, note=note, lift_m=lift_m)
        self.synth.reset()
        self._audio = np.zeros(self.n_samples)
        floor_db = self.config.noise_db + self.config.noise_spread_db * float(
            self._sim_rng.standard_normal())
        self._noise = noise(self._sim_rng, self.n_samples, floor_db)
        latency_s = max(0.0, self.config.servo_latency_s + self.config.servo_latency_jitter_s
                        * float(self._sim_rng.standard_normal()))
        self._latency_steps = int(round(latency_s / self.config.timestep_s))
        self._pending: list[tuple[int, Any]] = []
        self._physics_step = 0
        self._command = [float(np.deg2rad(self.config.thumb_rest_deg)), 0.0]
        self._t = 0
        self._max_force = 0.0
        self._prev_peak = 0.0
        self._prev_joints = self._commanded_joints()
        self._measured = self._measured_joints()
        self._q_prev, self._w_prev = self._measured
        self._episode_terms = dict.fromkeys(TERMS, 0.0)
        return self._observation(), {}

    def step(self, action: Any):
        """One 30 Hz step; the 45th also records the remaining 0.5 s and ends the episode."""
        if not self._valid_action(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        self.episode_actions.append(np.asarray(action).tolist())
        self._q_prev, self._w_prev = self._measured
        # the servos act on the command after this episode's latency
        self._pending.append((self._physics_step + self._latency_steps, action))
        self._command_move(action)
        start_s = self._t * self.config.control_period_s
        segment = self._simulate_period()
        if self.audio_reward:
            step_term, self._prev_peak = self.rewards.step_reward(self._t, segment, self._prev_peak,
                                                                  start_s)
        else:
            step_term = 0.0
        joints = self._commanded_joints()
        move_term = self.rewards.movement(joints, self._prev_joints)
        self._prev_joints = joints
        terms = {"step": step_term, "movement": move_term}
        self._t += 1
        terminated = self._t >= self.config.action_steps
        info: dict[str, Any] = {}
        if terminated:
            for _ in range(self.config.episode_steps - self.config.action_steps):
                self.actuator.idle_controls(self.backend)
                self._simulate_period()
            if self.audio_reward:
                end_terms, strikes = self.rewards.end_terms(self.episode_audio())
                terms.update(end_terms)
                info["strikes"] = {"times_s": strikes.times_s.tolist(),
                                   "amplitudes": strikes.amplitudes.tolist()}
            else:
                info["strikes"] = {"times_s": [], "amplitudes": []}
        for key, value in terms.items():
            self._episode_terms[key] += value
        reward = self.rewards.weighted(terms)
        if not np.isfinite(reward):
            raise self._unstable(f"the reward is {reward} (terms {terms})")
        info["terms"] = terms
        if terminated:
            info["episode_terms"] = dict(self._episode_terms)
            info["episode_reward"] = self.rewards.weighted(self._episode_terms)
        self._measured = self._measured_joints()
        obs = self._observation()
        return obs, float(reward), terminated, False, info

    def replay_episode(self, start_rng: dict, actions: list, wrapper: Any = None) -> np.ndarray:
        """Rebuild an unfinished episode: ``np_random`` set back to ``start_rng`` (an
        :attr:`episode_start_rng`), reset, and ``actions`` stepped again; returns the observation.
        ``wrapper`` (e.g. SB3's ``Monitor`` around this env) is reset and stepped instead."""
        self.np_random.bit_generator.state = start_rng
        outer = wrapper if wrapper is not None else self
        obs, _ = outer.reset()
        for action in actions:
            obs, _, done, _, _ = outer.step(np.asarray(action) if self.wrist else int(action))
            if done:
                raise ValueError("the replayed actions end the episode")
        return obs

    def episode_audio(self) -> np.ndarray:
        """The 2 s recorded so far (synthesised audio plus the noise floor), float64."""
        return np.clip(self._audio + self._noise, -1.0, 1.0)

    @property
    def max_contact_force_n(self) -> float:
        """Largest mallet-bar force of the episode (N), for evaluators."""
        return self._max_force

    def close(self) -> None:
        """Release the scene if this environment built it."""
        if self._owns_backend:
            self.backend.close()


def register_envs() -> None:
    """Register both environments with gymnasium (idempotent)."""
    for env_id, control in ((THUMB_ID, "thumb"), (THUMB_WRIST_ID, "thumb_wrist")):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="musician_xylophone_psyonic.env:XylophoneEnv",
                         kwargs={"control": control})


register_envs()

__all__ = ["XylophoneEnv", "THUMB_ID", "THUMB_WRIST_ID", "END_TERMS", "register_envs"]
