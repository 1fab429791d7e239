"""PPO-Clip from audio rewards alone (Sec. IV-D, Table III), the evaluation episodes, and Twinkle.

* :meth:`PPOLearner.explore` builds the environment on the world's MuJoCo scene and trains
  stable-baselines3's PPO for ``train_steps`` environment steps; every episode's reward terms are
  logged (the learning curve of Fig. 5/7), the learning rate decays linearly (by default), and
  :class:`CheckpointSelector` keeps the policy whose deterministic trial episodes earned the most
  reward. PPO is on-policy, so rollouts and updates interleave: the policy is trained here and
  :meth:`fit` only keeps its weights.
* :meth:`save` writes the policy's ``state_dict`` with ``torch.save`` and a JSON description;
  :meth:`load` reads them back with ``torch.load(weights_only=True)`` (no unpickling of objects).
* :meth:`plan` is the learned strike: the deterministic policy rolled out on the commanded
  joint targets (what the policy intends when every move executes exactly), one action per 30 Hz
  step.
* :meth:`perform` plays ``eval_episodes`` closed-loop episodes of the deterministic policy on the
  simulated robot (the performance the evaluator scores, episodes concatenated), then
  "Twinkle Twinkle Little Star" closed loop: for each note the hand is back at rest over the
  note's bar and the policy strikes from its measured joint angles, one note every 2 s (V-D),
  scored per note (loudness error, timing, one strike, pitch, clipping); kept as
  ``audio/twinkle.wav``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from musician.domains import narrow_seed
from musician.errors import PluginError, TargetError
from musician.interfaces import Learner, RunContext
from musician.targets import require_playable
from musician.types import Audio, Take, Target

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.resume import CHECKPOINT_FILE, TrainingCheckpoint, training_digest

POLICY_FILE = "policy.pt"
META_FILE = "policy.json"
FORMAT = "musician-xylophone-psyonic-ppo-1"
TWINKLE = (84, 84, 91, 91, 93, 93, 91, 89, 89, 88, 88, 86, 86, 84,
           91, 91, 89, 89, 88, 88, 86, 91, 91, 89, 89, 88, 88, 86,
           84, 84, 91, 91, 93, 93, 91, 89, 89, 88, 88, 86, 86, 84)
"""Twinkle Twinkle Little Star in C (C6 = 84): C C G G A A G, F F E E D D C, ..."""


def policy_kwargs(config: XylophoneConfig) -> dict:
    """The actor and critic networks of Table III (``net_arch``, tanh)."""
    import torch

    arch = list(config.net_arch)
    return {"net_arch": {"pi": arch, "vf": arch}, "activation_fn": torch.nn.Tanh}


def new_policy(config: XylophoneConfig, observation_space: Any, action_space: Any) -> Any:
    """A fresh SB3 actor-critic of :func:`policy_kwargs` for these spaces (its optimiser at
    ``config.learning_rate``)."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    return ActorCriticPolicy(observation_space, action_space, lambda _: config.learning_rate,
                             **policy_kwargs(config))


def play_episode(env: Any, act: Callable[[np.ndarray], Any], seed: int,
                 options: dict | None = None) -> dict[str, Any]:
    """One episode of ``env`` from ``reset(seed=seed, options=options)`` (``{"note": n}``: from
    rest over bar ``n``) with ``act`` (observation -> action); returns the last step's ``info``
    (episode reward, terms, strikes); the episode's audio is then ``env.episode_audio()``."""
    obs, _ = env.reset(seed=int(seed), options=options)
    done, info = False, {}
    while not done:
        action = act(obs)
        if not env.wrist:  # Discrete: one integer (a policy gives a 0-d or 1-element array)
            action = int(np.asarray(action).reshape(-1)[0])
        obs, _, done, _, info = env.step(action)
    return info


def deterministic_actor(policy: Any) -> Callable[[np.ndarray], Any]:
    """The deterministic action of an SB3 ``policy`` for one observation."""
    return lambda obs: policy.predict(np.asarray(obs, np.float32), deterministic=True)[0]


class EpisodeLog:
    """Per-episode reward terms gathered from the environment's ``info`` (a SB3 callback)."""

    def __init__(self) -> None:
        self.episodes: list[dict[str, float]] = []

    def state(self) -> dict:
        """What a resumed run needs (JSON-serialisable)."""
        return {"episodes": [dict(e) for e in self.episodes]}

    def load_state(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state`."""
        self.episodes = [dict(e) for e in state["episodes"]]

    def callback(self):
        """A stable-baselines3 callback appending each finished episode's terms."""
        from stable_baselines3.common.callbacks import BaseCallback

        log = self

        class _Log(BaseCallback):
            def _on_step(self) -> bool:
                for info in self.locals.get("infos", []):
                    if "episode_terms" in info:
                        entry = {k: float(v) for k, v in info["episode_terms"].items()}
                        entry["reward"] = float(info["episode_reward"])
                        entry["strikes"] = float(len(info["strikes"]["times_s"]))
                        log.episodes.append(entry)
                return True

        return _Log()


class CheckpointSelector:
    """Keeps the best policy seen during training, judged by what the robot hears.

    Every ``checkpoint_every_steps`` the deterministic policy plays ``checkpoint_episodes``
    episodes on a scene of its own (the same episode seeds at every checkpoint, drawn once from
    the run's seed) and its mean episode reward is recorded; :meth:`restore_best` loads the
    weights of the best one. The trial episodes are not counted as training steps. Given the
    training ``workers`` (a ``SubprocVecEnv``), they play the trial episodes between them, in
    parallel, with the same rewards (:mod:`~musician_xylophone_psyonic.trials`); with workers of
    :func:`~musician_xylophone_psyonic.parallel.main_first_vec_env` a due trial is played by the
    worker processes during the next PPO update and recorded before the rollout after it
    (:meth:`consider_if_due`), which gives the same history and checkpoint.
    """

    def __init__(self, config: XylophoneConfig, target_audio: Audio, seed: int,
                 workers: Any = None) -> None:
        self.config = config
        self.target_audio = target_audio
        self.workers = workers
        rng = np.random.default_rng([int(seed), 0x5EED])
        self.seeds = [int(s) for s in rng.integers(2 ** 31 - 1, size=config.checkpoint_episodes)]
        self.history: list[dict[str, float]] = []
        self.best_reward = -np.inf
        self.best_steps = 0
        self._best_state: dict | None = None
        self._env: Any = None
        self._last_steps = 0
        self._pending: dict | None = None
        """A due trial kept for the workers: ``env_steps``, the weights, whether it was sent."""

    def trial_reward(self, policy: Any) -> float:
        """Mean episode reward of the deterministic ``policy`` over the trial episodes."""
        from musician_xylophone_psyonic.env import XylophoneEnv

        if self.workers is not None:
            from musician_xylophone_psyonic.trials import trial_rewards_in_workers

            return float(np.mean(trial_rewards_in_workers(self.workers, policy, self.seeds)))
        if self._env is None:
            self._env = XylophoneEnv(target=self.target_audio, config=self.config)
        act = deterministic_actor(policy)
        return float(np.mean([play_episode(self._env, act, seed)["episode_reward"]
                              for seed in self.seeds]))

    def consider(self, policy: Any, env_steps: int) -> None:
        """Score ``policy`` now and keep its weights if it is the best so far."""
        self._record(self.trial_reward(policy), env_steps, policy.state_dict())

    def _record(self, reward: float, env_steps: int, state: dict) -> None:
        """Add a trial's mean reward to the history; keep ``state`` (a copy) if it is the best."""
        self.history.append({"env_steps": float(env_steps), "mean_reward": float(reward)})
        if reward > self.best_reward:
            self.best_reward, self.best_steps = float(reward), int(env_steps)
            self._best_state = {k: v.detach().clone() for k, v in state.items()}

    def _defers(self) -> bool:
        """True when the training workers can play a trial while the main process updates
        (:func:`~musician_xylophone_psyonic.trials.send_trial_to_workers`)."""
        return (self.workers is not None and hasattr(self.workers, "send_to_workers")
                and int(self.workers.num_envs) > 1)

    def consider_if_due(self, policy: Any, env_steps: int) -> None:
        """Once ``checkpoint_every_steps`` have passed since the last trial: :meth:`consider`
        now, or, with workers that can play it during the next update, keep the weights for
        :meth:`send_pending` and :meth:`collect_pending` (the same rewards, history and
        checkpoint kept)."""
        if env_steps - self._last_steps >= self.config.checkpoint_every_steps:
            self._last_steps = env_steps
            if self._defers():
                self._pending = {"env_steps": int(env_steps), "sent": False,
                                 "state": {k: v.detach().clone()
                                           for k, v in policy.state_dict().items()}}
            else:
                self.consider(policy, env_steps)

    def send_pending(self) -> None:
        """Hand the kept trial to the worker processes (after a rollout: they play it while
        the main process runs the update)."""
        if self._pending is not None and not self._pending["sent"]:
            from musician_xylophone_psyonic.trials import send_trial_to_workers

            send_trial_to_workers(self.workers, self._pending["state"], self.seeds)
            self._pending["sent"] = True

    def collect_pending(self) -> None:
        """Record the kept trial's rewards (played now if it was not handed out yet, e.g. in a
        resumed run)."""
        if self._pending is None:
            return
        from musician_xylophone_psyonic.trials import collect_trial

        self.send_pending()
        pending, self._pending = self._pending, None
        rewards = collect_trial(self.workers, len(self.seeds))
        self._record(float(np.mean(rewards)), pending["env_steps"], pending["state"])

    def state(self) -> tuple[dict, dict | None]:
        """What a resumed run needs: JSON-serialisable figures and the best weights (or None);
        a kept trial's weights are :meth:`pending_state`."""
        pending = self._pending["env_steps"] if self._pending is not None else None
        return ({"history": [dict(h) for h in self.history], "best_reward": self.best_reward,
                 "best_steps": self.best_steps, "last_steps": self._last_steps,
                 "pending_steps": pending},
                self._best_state)

    def pending_state(self) -> dict | None:
        """The weights of the trial kept for the workers, not yet recorded (or None)."""
        return self._pending["state"] if self._pending is not None else None

    def load_state(self, figures: Mapping[str, Any], best_state: dict | None,
                   pending_state: dict | None = None) -> None:
        """Continue from :meth:`state` (and :meth:`pending_state`)."""
        self.history = [dict(h) for h in figures["history"]]
        self.best_reward = float(figures["best_reward"])
        self.best_steps = int(figures["best_steps"])
        self._last_steps = int(figures["last_steps"])
        self._best_state = best_state
        pending = figures.get("pending_steps")
        if pending is not None and pending_state is None:
            raise ValueError("the checkpoint names a pending trial but holds no weights for it")
        self._pending = (None if pending is None else
                         {"env_steps": int(pending), "sent": False, "state": pending_state})

    def restore_best(self, policy: Any) -> None:
        """Load the best weights into ``policy`` (no-op if nothing was scored)."""
        if self._best_state is not None:
            policy.load_state_dict(self._best_state)

    def callback(self):
        """A stable-baselines3 callback scoring the policy after every ``checkpoint_every_steps``."""
        from stable_baselines3.common.callbacks import BaseCallback

        selector = self

        class _Checkpoint(BaseCallback):
            def _on_step(self) -> bool:
                return True

            def _on_rollout_start(self) -> None:
                # called after each PPO update (and once before the first rollout)
                selector.collect_pending()
                selector.consider_if_due(self.model.policy, int(self.model.num_timesteps))

            def _on_rollout_end(self) -> None:
                selector.send_pending()  # the workers play it during the update

            def _on_training_end(self) -> None:
                selector.collect_pending()

        return _Checkpoint()

    def close(self) -> None:
        """Release the trial scene and forget the training workers (they close with the
        training; a later trial plays in this process)."""
        self.collect_pending()
        self.workers = None
        if self._env is not None:
            self._env.close()
            self._env = None


def sb3_seed(seed: int) -> int:
    """The seed given to stable-baselines3 for the run's ``seed``: the seed itself below 2^32
    (SB3 seeds numpy's legacy global generator, which takes no larger one), above it a 32-bit
    number derived from it (:func:`musician.domains.narrow_seed`), so every seed the core
    accepts, [0, 2^63), trains."""
    return narrow_seed(seed, 2 ** 32)


class PPOLearner(Learner):
    """Learns the strike with PPO; see the module docstring."""

    def __init__(self, config: XylophoneConfig, instrument: Any, actuator: Any, extractor: Any) -> None:
        self.config = config
        self.instrument = instrument
        self.actuator = actuator
        self._extractor = extractor
        self.policy: Any = None
        self.log = EpisodeLog()
        self.env_steps = 0
        self._twinkle: Audio | None = None
        self._first_episode: Audio | None = None
        self._eval: list[dict[str, Any]] = []
        self._target_source = ""
        self._target_audio: Audio | None = None

    # -- training ------------------------------------------------------------------------------

    def make_env(self, world: Any, target_audio: Audio):
        """The environment on the world's scene with ``target_audio`` as reference."""
        from musician_xylophone_psyonic.env import XylophoneEnv

        return XylophoneEnv(target=target_audio, config=self.config, backend=world.backend,
                            instrument=self.instrument, actuator=self.actuator)

    @staticmethod
    def reward_weights(env: Any) -> dict[str, float]:
        """Table III's weights as the training environment(s) apply them."""
        from musician_xylophone_psyonic.parallel import is_vector

        rewards = env.get_attr("rewards", indices=[0])[0] if is_vector(env) else env.rewards
        return {k: float(v) for k, v in rewards.weights.items()}

    def remember_target(self, target: Target) -> None:
        """Keep the reference recording: the evaluation episodes are scored against it."""
        self._target_source = target.source
        self._target_audio = target.audio

    def explore(self, world: Any, target: Target, context: RunContext) -> Any:
        """Train PPO (Table III) on the reference ``target.audio``."""
        import torch

        if target.audio is None:
            raise PluginError("the xylophone learner needs a reference recording",
                              hint="pass --target FILE (a WAV of one or two strikes)")
        self.remember_target(target)
        torch.manual_seed(context.seed)
        torch.set_num_threads(1)
        from musician_xylophone_psyonic.parallel import training_envs

        cfg = self.config
        env = (self.make_env(world, target.audio) if cfg.n_envs == 1
               else training_envs(cfg, target.audio))
        try:
            self._train(env, target, context)
        finally:
            if cfg.n_envs > 1:
                env.close()  # the worker processes
        return {"episodes": list(self.log.episodes), "env_steps": self.env_steps}

    def _train(self, env: Any, target: Target, context: RunContext) -> None:
        """PPO on ``env`` (one environment or the workers' ``SubprocVecEnv``)."""
        from musician_xylophone_psyonic.fast_ppo import FastPPO as PPO  # SB3's, same results

        cfg = self.config
        self._env = env
        rate = cfg.learning_rate
        learning_rate = (rate if cfg.learning_rate_schedule == "constant"
                         else (lambda remaining: rate * remaining))
        from musician_xylophone_psyonic.fast_policy import FastActorCriticPolicy

        model = PPO(FastActorCriticPolicy, env, learning_rate=learning_rate,
                    n_steps=cfg.n_steps // cfg.n_envs,
                    batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, gamma=cfg.gamma,
                    gae_lambda=cfg.gae_lambda, ent_coef=cfg.ent_coef, clip_range=cfg.clip_range,
                    policy_kwargs=policy_kwargs(cfg), seed=sb3_seed(context.seed), device="cpu",
                    verbose=0)
        from stable_baselines3.common.logger import Logger

        model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-* folder in /tmp
        if cfg.n_envs == 1:
            env.reset(seed=context.seed)
        from musician_xylophone_psyonic.parallel import is_vector

        selector = CheckpointSelector(cfg, target.audio, context.seed,
                                      workers=env if is_vector(env) else None)
        self.checkpoints = selector
        resume = TrainingCheckpoint(Path(context.workdir) / CHECKPOINT_FILE,
                                    training_digest(cfg, context.seed, target.audio))
        if cfg.train_steps > 0:
            resume.restore(model, env, self.log, selector)
            remaining = cfg.train_steps - int(model.num_timesteps)
            with context.progress.task("PPO training", total=cfg.train_steps) as advance:
                from stable_baselines3.common.callbacks import BaseCallback, CallbackList

                class _Advance(BaseCallback):
                    def _on_step(self) -> bool:
                        advance(cfg.n_envs)
                        return True

                advance(int(model.num_timesteps))
                callbacks = [self.log.callback(), _Advance()]
                if cfg.checkpoint_every_steps > 0:
                    callbacks.append(selector.callback())
                callbacks.append(resume.callback(env, self.log, selector))  # after the trial
                if remaining > 0:
                    from musician_xylophone_psyonic.fast_torch import unchecked_distributions

                    with unchecked_distributions():
                        model.learn(total_timesteps=remaining, callback=CallbackList(callbacks),
                                    reset_num_timesteps=int(model.num_timesteps) == 0)
            if selector.history:  # the last policy against the best checkpoint
                selector.consider(model.policy, int(model.num_timesteps))
                selector.restore_best(model.policy)
        selector.close()
        self._reward_weights = self.reward_weights(env)
        self.env_steps = int(model.num_timesteps)
        self.policy = model.policy

    def fit(self, experience: Any, context: RunContext) -> None:
        """Keep the trained policy (PPO trained it during :meth:`explore`)."""
        if self.policy is None:
            raise PluginError("no policy was trained", hint="run explore() first")
        self.policy.set_training_mode(False)

    # -- persistence ---------------------------------------------------------------------------

    def _spaces(self):
        from gymnasium import spaces

        dim = 4 if self.config.control == "thumb_wrist" else 2
        return spaces.Box(-3.0, 3.0, shape=(dim,), dtype=np.float32), self.actuator.action_space

    def _new_policy(self):
        return new_policy(self.config, *self._spaces())

    def save(self, directory: Path) -> None:
        """``policy.pt`` (state_dict tensors only) and ``policy.json`` (what it is)."""
        import torch

        if self.policy is None:
            raise PluginError("no policy to save", hint="train it first")
        directory = Path(directory)
        state = {k: v.detach().cpu().clone() for k, v in self.policy.state_dict().items()}
        torch.save(state, directory / POLICY_FILE)
        meta = {"format": FORMAT, "control": self.config.control,
                "net_arch": list(self.config.net_arch), "env_steps": self.env_steps,
                "train_episodes": len(self.log.episodes), "target": self._target_source}
        (directory / META_FILE).write_text(json.dumps(meta, indent=1), encoding="utf-8")

    def load(self, directory: Path) -> None:
        """Read a policy written by :meth:`save` (``torch.load(weights_only=True)``)."""
        import torch

        directory = Path(directory)
        meta_path, weights = directory / META_FILE, directory / POLICY_FILE
        if not meta_path.is_file() or not weights.is_file():
            raise PluginError(f"no xylophone policy in {str(directory)!r}",
                              hint=f"expected {META_FILE} and {POLICY_FILE} written by save()")
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise PluginError(f"{META_FILE} is not valid JSON: {exc}") from None
        if meta.get("format") != FORMAT:
            raise PluginError(f"{META_FILE} is not a xylophone policy (format {meta.get('format')!r})")
        if meta.get("control") != self.config.control or list(meta.get("net_arch", [])) != list(self.config.net_arch):
            raise PluginError(f"the saved policy is for control={meta.get('control')!r}, "
                              f"net_arch={meta.get('net_arch')}",
                              hint="use the same control and net_arch as when it was trained")
        try:
            state = torch.load(weights, map_location="cpu", weights_only=True)
            policy = self._new_policy()
            policy.load_state_dict(state)
        except Exception as exc:  # unpickling refused, wrong tensors, corrupt file
            raise PluginError(f"{POLICY_FILE} cannot be loaded: {type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''}") from None
        policy.set_training_mode(False)
        self.policy = policy
        self.env_steps = int(meta.get("env_steps", 0))

    # -- acting --------------------------------------------------------------------------------

    def act(self, obs: np.ndarray) -> Any:
        """The deterministic policy's action for one observation."""
        return deterministic_actor(self.policy)(obs)

    def check_target(self, target: Target) -> None:
        """TargetError for a target with neither audio nor notes, or with a note that is not one
        of the bars (the strike imitates the target audio; its notes must be bars)."""
        if target.percepts:
            require_playable(target, self.instrument.notes, "the xylophone")
        elif target.audio is None:
            raise TargetError("the target holds neither audio nor notes",
                              hint="give the recording of a strike to imitate")

    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """The learned strike as ``(start_s, action)`` pairs: the policy rolled out on its own
        commanded joint targets (every move executed exactly). TargetError for a target with
        neither audio nor notes, or with a note that is not one of the bars."""
        from musician_xylophone_psyonic.config import THUMB_MOVES_DEG, WRIST_MOVES_RAD

        if self.policy is None:
            raise PluginError("no policy", hint="train or load one first")
        self.check_target(target)
        cfg = self.config
        lo, hi = np.deg2rad(cfg.thumb_range_deg)
        q = q_prev = np.deg2rad(cfg.thumb_rest_deg)
        w = w_prev = 0.0
        plan = []
        steps = cfg.action_steps
        for t in range(steps):
            phase = 2 * np.pi * t / steps
            obs = [q + np.sin(phase), q_prev + np.cos(phase)]
            if cfg.control == "thumb_wrist":
                obs += [w + np.sin(phase), w_prev + np.cos(phase)]
            action = np.asarray(self.act(np.clip(np.asarray(obs, np.float32), -3, 3))).reshape(-1)
            q_prev, w_prev = q, w
            q = float(np.clip(q + np.deg2rad(THUMB_MOVES_DEG[int(action[0])]), lo, hi))
            if cfg.control == "thumb_wrist":
                w = float(np.clip(w + WRIST_MOVES_RAD[int(action[1])], *cfg.wrist_range))
            plan.append((round(t * cfg.control_period_s, 6), [int(a) for a in action]))
        return plan

    def evaluation_episodes(self, world: Any, target_audio: Audio, rng: np.random.Generator) -> list[np.ndarray]:
        """Audio of ``eval_episodes`` closed-loop episodes of the deterministic policy."""
        env = self.make_env(world, target_audio)
        episodes = []
        self._eval = []
        for _ in range(self.config.eval_episodes):
            info = play_episode(env, self.act, int(rng.integers(2 ** 31 - 1)))
            episodes.append(env.episode_audio())
            self._eval.append({"episode_reward": float(info["episode_reward"]),
                               "max_contact_force_n": float(env.max_contact_force_n)})
        return episodes

    def perform(self, world: Any, plan: list[tuple[float, Any]], context: RunContext) -> Take:
        """Evaluation episodes (the performance) and, if configured, Twinkle."""
        env_target = self._reference_for_perform()
        episodes = self.evaluation_episodes(world, env_target, context.rng)
        self._first_episode = Audio(episodes[0].astype(np.float32), self.instrument.sample_rate)
        if self.config.twinkle:
            self._twinkle, self._melody_scores = self.play_melody(
                world, env_target, TWINKLE[:self.config.twinkle_notes], context.rng)
        audio = Audio(np.concatenate(episodes).astype(np.float32), self.instrument.sample_rate)
        return Take(audio, {}, 0.0, plan)

    def _reference_for_perform(self) -> Audio:
        if self._target_audio is not None:
            return self._target_audio
        from musician_xylophone_psyonic.env import DEFAULT_TARGETS, read_reference

        y = read_reference(DEFAULT_TARGETS[self.config.control], self.instrument.sample_rate)
        return Audio(y.astype(np.float32), self.instrument.sample_rate)

    def episode_actor(self) -> Callable[[np.ndarray], Any]:
        """The actor for one new episode (observation -> action): the deterministic policy."""
        return self.act

    def play_melody(self, world: Any, target_audio: Audio, notes: tuple[int, ...],
                    rng: np.random.Generator) -> tuple[Audio, list]:
        """``notes`` played closed loop with the learned strike, each from rest over its bar,
        one every 2 s, scored per note against the target's strike
        (:mod:`~musician_xylophone_psyonic.melody`)."""
        from musician_xylophone_psyonic.melody import play_melody

        env = self.make_env(world, target_audio)
        strikes = env.reference.strikes
        target_peak = float(strikes.amplitudes[0]) if len(strikes) else 0.5
        target_time = float(strikes.times_s[0]) if len(strikes) else 0.5
        seeds = [int(s) for s in rng.integers(2 ** 31 - 1, size=len(notes))]
        y, scores = play_melody(env, self.episode_actor, notes, seeds, target_peak, target_time)
        return Audio(y.astype(np.float32), self.instrument.sample_rate), scores

    def play_twinkle(self, world: Any, plan: list[tuple[float, Any]]) -> Audio:
        """Open loop, with the arm's predefined motion between bars (the paper's demo): move to
        the bar, replay ``plan``'s actions, one note every 2 s. The scored melody of a run is
        :meth:`play_melody` (closed loop)."""
        from musician_xylophone_psyonic.robot import MoveToBar, Strike

        cfg = self.config
        strike = Strike(tuple(tuple(int(x) for x in np.atleast_1d(a)) for _, a in plan))
        commands: list[tuple[float, Any]] = []
        for i, note in enumerate(TWINKLE[:cfg.twinkle_notes]):
            start = i * cfg.note_interval_s
            commands.append((start, MoveToBar(note)))
            commands.append((start + cfg.arm_move_s + cfg.control_period_s, strike))
        duration = cfg.twinkle_notes * cfg.note_interval_s + 1.0
        world.reset()
        take = world.perform(commands, duration_s=duration)
        return take.audio

    # -- reporting -----------------------------------------------------------------------------

    def report(self) -> dict[str, Any]:
        """Training figures, the learning curve (per-episode reward terms) and the melody's
        per-note scores."""
        from musician_xylophone_psyonic.melody import as_dicts, summary

        checkpoints = getattr(self, "checkpoints", None)
        return {"train_episodes": len(self.log.episodes), "env_steps": self.env_steps,
                "checkpoints": list(checkpoints.history) if checkpoints else [],
                "selected_env_steps": checkpoints.best_steps if checkpoints and
                checkpoints.history else self.env_steps,
                "trial_episodes": len(checkpoints.history) * len(checkpoints.seeds)
                if checkpoints else 0,
                "learning_curve": list(self.log.episodes), "eval_episodes": list(self._eval),
                "melody_notes": as_dicts(getattr(self, "_melody_scores", [])),
                **summary(getattr(self, "_melody_scores", [])),
                "reward_weights": dict(getattr(self, "_reward_weights", {})),
                "episode_s": self.config.episode_s}

    def artifacts(self) -> Mapping[str, Audio]:
        """``twinkle`` (the melody) and ``learned_strike`` (the first evaluation episode)."""
        out: dict[str, Audio] = {}
        if self._first_episode is not None:
            out["learned_strike"] = self._first_episode
        if self._twinkle is not None:
            out["twinkle"] = self._twinkle
        return out
