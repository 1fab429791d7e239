"""A baseline for Learning Tone (``--learner scripted``): the best fixed open-loop strike.

No PPO and no policy: an open-loop strike is one action per 30 Hz step, the same for every
episode. It rests (no move) except around each strike of the reference recording, where, starting
``lead`` steps before the heard strike time, it moves the thumb (and, in thumb-wrist control, the
wrist) by one of Table I's (II's) moves for ``hold`` steps and back by the mirrored move for as
many steps. :meth:`ScriptedStrike.explore` scores every candidate of the small grid (all leads of
``scripted_lead_steps`` x all holds of ``scripted_hold_steps`` x every non-zero thumb move x every
wrist move) by the plugin's own reward (Eq. 3-8, Table III) over ``scripted_trials`` episodes of
the target (the screening) and keeps the best; with ``scripted_confirm_top`` > 0 (off by
default) it scores that many of the best screened candidates again on ``scripted_confirm_trials``
fresh episodes and keeps the best of those fresh means instead (two episodes of the uncertain hand
do not tell a sure strike from one that often misses: the screening's best alone is often a lucky
draw). Evaluation, Twinkle and the metrics are those of the PPO learner.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from musician.errors import PluginError
from musician.persist import load_model, save_model
from musician.interfaces import RunContext
from musician.types import Audio, Target

from musician_xylophone_psyonic.config import THUMB_MOVES_DEG, WRIST_MOVES_RAD, XylophoneConfig
from musician_xylophone_psyonic.learner import PPOLearner, play_episode

FORMAT = "musician-xylophone-psyonic-scripted-1"
MODEL_FILE = "scripted_strike.json"


def require_control(data: dict[str, Any], control: str, directory: Path) -> None:
    """PluginError unless a saved baseline ``data`` was made for ``control`` (its action space)."""
    if data.get("control") != control:
        raise PluginError(f"{directory} holds a baseline for control {data.get('control')!r}, "
                          f"not {control!r}", hint="load a model made with the same control")


THUMB_REST = THUMB_MOVES_DEG.index(0.0)
WRIST_REST = WRIST_MOVES_RAD.index(0.0)


def mirrored(index: int, moves: tuple[float, ...]) -> int:
    """The index of the move opposite to ``moves[index]`` (the nearest in size)."""
    return int(np.argmin([abs(m + moves[index]) for m in moves]))


@dataclass(frozen=True)
class OpenLoopStrike:
    """One candidate: start ``lead_steps`` before each reference strike, move by the thumb and
    wrist moves of index ``thumb``/``wrist`` for ``hold_steps`` steps, then back as long."""

    lead_steps: int
    hold_steps: int
    thumb: int
    wrist: int

    def actions(self, config: XylophoneConfig, strike_times_s: np.ndarray) -> list[list[int]]:
        """One action per step of the episode's ``action_steps``: ``[thumb]`` or ``[thumb, wrist]``."""
        wrist_control = config.control == "thumb_wrist"
        rest = [THUMB_REST, WRIST_REST] if wrist_control else [THUMB_REST]
        down = [self.thumb, self.wrist] if wrist_control else [self.thumb]
        up = [mirrored(self.thumb, THUMB_MOVES_DEG)] + (
            [mirrored(self.wrist, WRIST_MOVES_RAD)] if wrist_control else [])
        sequence = [list(rest) for _ in range(config.action_steps)]
        times = strike_times_s if len(strike_times_s) else np.zeros(1)
        for t in times:
            start = max(0, int(round(float(t) / config.control_period_s)) - self.lead_steps)
            for j in range(2 * self.hold_steps):
                if start + j < config.action_steps:
                    sequence[start + j] = list(down if j < self.hold_steps else up)
        return sequence


def candidates(config: XylophoneConfig) -> list[OpenLoopStrike]:
    """The grid of open-loop strikes (see the module docstring)."""
    thumbs = [i for i, m in enumerate(THUMB_MOVES_DEG) if m != 0.0]
    wrists = list(range(len(WRIST_MOVES_RAD))) if config.control == "thumb_wrist" else [WRIST_REST]
    return [OpenLoopStrike(lead, hold, thumb, wrist) for lead, hold, thumb, wrist in
            itertools.product(config.scripted_lead_steps, config.scripted_hold_steps, thumbs, wrists)]


def open_loop_actor(sequence: list[list[int]], wrist: bool) -> Any:
    """An actor (observation -> action) that ignores the observation and plays ``sequence``,
    starting over after its last step."""
    step = itertools.count()

    def act(obs: np.ndarray) -> Any:
        action = sequence[next(step) % len(sequence)]
        return np.asarray(action) if wrist else int(action[0])

    return act


def confirm(env: Any, grid: list[OpenLoopStrike], rewards: list[float], top: int, seeds: list[int],
            actions: Any) -> tuple[OpenLoopStrike, float, list[float]]:
    """The second stage of the grid search: the ``top`` candidates of the highest screening
    ``rewards`` (ties: the earlier in ``grid``) each play the fresh episodes ``seeds``
    (``actions(candidate)`` is its action sequence); returns the candidate of the highest mean
    fresh reward (ties: the better screened), that mean, and the fresh means in screening order."""
    order = sorted(range(len(grid)), key=lambda i: (-rewards[i], i))[:top]
    wrist = bool(env.wrist)
    fresh = [float(np.mean([play_episode(env, open_loop_actor(actions(grid[i]), wrist), seed)
                            ["episode_reward"] for seed in seeds])) for i in order]
    k = int(np.argmax(fresh))
    return grid[order[k]], fresh[k], fresh


class ScriptedStrike(PPOLearner):
    """The best open-loop strike of a small grid, scored by the reward on the target."""

    def __init__(self, config: XylophoneConfig, instrument: Any, actuator: Any, extractor: Any) -> None:
        super().__init__(config, instrument, actuator, extractor)
        self.strike: OpenLoopStrike | None = None
        self.sequence: list[list[int]] = []
        self.grid_rewards: list[float] = []
        self.screen_strike: OpenLoopStrike | None = None
        self.confirm_rewards: list[float] = []

    def explore(self, world: Any, target: Target, context: RunContext) -> Any:
        """Score every candidate on the target (``scripted_trials`` episodes each) and keep the best."""
        if target.audio is None:
            raise PluginError("the scripted xylophone strike needs a reference recording",
                              hint="pass --target FILE (a WAV of one or two strikes)")
        self.remember_target(target)
        env = self.make_env(world, target.audio)
        cfg = self.config
        seeds = [int(s) for s in context.rng.integers(2 ** 31 - 1, size=cfg.scripted_trials)]
        grid = candidates(cfg)
        strike_times = env.reference.strikes.times_s
        best, best_reward, rewards = None, -np.inf, []
        with context.progress.task("open-loop grid", total=len(grid)) as advance:
            for candidate in grid:
                sequence = candidate.actions(cfg, strike_times)
                reward = float(np.mean([
                    play_episode(env, open_loop_actor(sequence, env.wrist), seed)["episode_reward"]
                    for seed in seeds]))
                rewards.append(reward)
                if reward > best_reward:
                    best, best_reward = candidate, reward
                advance(1)
        self.screen_strike = best
        episodes = len(grid) * len(seeds)
        if cfg.scripted_confirm_top > 0:
            fresh = [int(s) for s in context.rng.integers(2 ** 31 - 1, size=cfg.scripted_confirm_trials)]
            best, best_reward, self.confirm_rewards = confirm(
                env, grid, rewards, cfg.scripted_confirm_top, fresh,
                lambda candidate: candidate.actions(cfg, strike_times))
            episodes += len(self.confirm_rewards) * len(fresh)
        self.strike, self.grid_rewards = best, rewards
        self.sequence = best.actions(cfg, strike_times)
        self.env_steps = episodes * cfg.action_steps
        return {"candidates": len(grid), "best_reward": best_reward}

    def fit(self, experience: Any, context: RunContext) -> None:
        """Nothing to fit: the best candidate was kept by :meth:`explore`."""
        if not self.sequence:
            raise PluginError("no open-loop strike was chosen", hint="run explore() first")

    def save(self, directory: Path) -> None:
        """``scripted_strike.json``: the chosen candidate and its action sequence."""
        if not self.sequence:
            raise PluginError("no open-loop strike to save", hint="run explore() first")
        save_model(Path(directory) / MODEL_FILE, FORMAT,
                   {"control": self.config.control,
                    "strike": asdict(self.strike) if self.strike else None,
                    "actions": self.sequence, "env_steps": self.env_steps})

    def load(self, directory: Path) -> None:
        """Read :meth:`save`'s file; PluginError for a missing or foreign one."""
        data = load_model(Path(directory) / MODEL_FILE, FORMAT, required=("control", "actions"))
        require_control(data, self.config.control, directory)
        try:
            sequence = [[int(a) for a in step] for step in data["actions"]]
        except (ValueError, TypeError) as exc:
            raise PluginError(f"{directory} holds no scripted xylophone strike: "
                              f"{exc}".splitlines()[0],
                              hint="point to a run directory written by --learner scripted") from None
        self.sequence = sequence
        self.strike = OpenLoopStrike(**data["strike"]) if data.get("strike") else None
        self.env_steps = int(data.get("env_steps", 0))

    def act(self, obs: np.ndarray) -> Any:
        """The open-loop sequence, one step per call (restarted by each evaluation)."""
        return self._actor(obs)

    def episode_actor(self) -> Any:
        """The open-loop sequence from its first step (one per melody note)."""
        return open_loop_actor(self.sequence, self.config.control == "thumb_wrist")

    def evaluation_episodes(self, world: Any, target_audio: Audio, rng: np.random.Generator) -> list[np.ndarray]:
        """The PPO learner's evaluation episodes, played by the open-loop sequence."""
        self._actor = self.episode_actor()
        return super().evaluation_episodes(world, target_audio, rng)

    def plan(self, target: Target) -> list[tuple[float, Any]]:
        """The open-loop strike as ``(start_s, action)`` pairs (the target checked as the PPO
        learner checks it)."""
        if not self.sequence:
            raise PluginError("no open-loop strike", hint="run explore() or load() first")
        self.check_target(target)
        period = self.config.control_period_s
        return [(round(t * period, 6), list(a)) for t, a in enumerate(self.sequence)]

    def report(self) -> dict[str, Any]:
        """The PPO learner's report plus the grid's size and best reward."""
        out = super().report()
        out.update({"scripted_candidates": len(self.grid_rewards),
                    "scripted_best_reward": max(self.grid_rewards) if self.grid_rewards else None,
                    "scripted_strike": asdict(self.strike) if self.strike else None,
                    "scripted_screen_strike": (asdict(self.screen_strike) if self.screen_strike
                                               else None),
                    "scripted_confirm_rewards": list(self.confirm_rewards)})
        return out
