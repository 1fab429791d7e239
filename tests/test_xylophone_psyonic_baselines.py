"""The named learners beside PPO: random, and the paper's and the authors' configurations."""

from __future__ import annotations

import numpy as np
import pytest

from musician.errors import PluginError
from musician.interfaces import RunContext
from musician.progress import SILENT
from musician.types import Audio, Target

from musician_xylophone_psyonic.baselines import (AUTHORS_AMPLITUDE_PRESET, AUTHORS_PRESET, PAPER_PRESET,
                                                  RandomStrikes)
from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.env import read_reference
from musician_xylophone_psyonic.instrument import Xylophone
from musician_xylophone_psyonic.percepts import StrikePercepts
from musician_xylophone_psyonic.robot import PsyonicArm


def _learner_config(learner: str, **settings):
    """The config a run of ``learner`` trains with, given ``--set`` settings."""
    from musician.registry import PluginRegistry
    from musician.runner import resolve_config

    return resolve_config(PluginRegistry().get("xylophone_psyonic"), settings, learner=learner)


def test_presets_are_the_papers_and_the_authors_configurations():
    paper = _learner_config("ppo_paper", train_steps=1000)
    authors = _learner_config("ppo_authors", train_steps=1000)
    assert (paper.learning_rate, paper.learning_rate_schedule, paper.timing_scale_s) == \
        (0.03, "constant", 2.0)
    assert (authors.learning_rate, authors.weight_timing, authors.timing_scale_s) == \
        (0.003, 40.0, 1.0)
    assert paper.train_steps == authors.train_steps == 1000  # the rest as given
    plain = _learner_config("ppo", train_steps=1000)
    assert set(PAPER_PRESET) <= set(vars(plain)) and set(AUTHORS_PRESET) <= set(vars(plain))
    assert (plain.learning_rate, plain.timing_scale_s) == (0.01, 0.5)  # ppo: the config as it is


def test_the_default_learner_is_the_authors_configuration_with_amplitude_weight_30():
    from musician.registry import PluginRegistry

    default = _learner_config("ppo_authors_amp30", train_steps=1000)
    authors = _learner_config("ppo_authors", train_steps=1000)
    assert (authors.weight_amplitude, default.weight_amplitude) == (10.0, 30.0)
    assert default.weight_amplitude == default.weight_amplitude_double  # Table III's double-hit weight
    assert {k: v for k, v in vars(default).items() if k != "weight_amplitude"} == \
        {k: v for k, v in vars(authors).items() if k != "weight_amplitude"}
    assert set(AUTHORS_AMPLITUDE_PRESET) <= set(vars(default))
    info = PluginRegistry().get("xylophone_psyonic")
    assert info.default_learner == "ppo_authors_amp30"
    assert {"ppo", "ppo_authors", "ppo_paper", "scripted", "random"} <= set(info.learners)
    assert _learner_config(None) == _learner_config("ppo_authors_amp30")


def test_a_users_settings_change_a_named_configuration():
    """``--set`` on a key that a named configuration sets takes effect (it was silently reset
    by the preset before session 24); the preset's other settings stay."""
    default = _learner_config("ppo_authors_amp30", learning_rate=0.03, weight_amplitude=12.0)
    assert (default.learning_rate, default.weight_amplitude) == (0.03, 12.0)
    assert (default.weight_timing, default.timing_scale_s) == (40.0, 1.0)


def test_random_baseline_is_seeded_and_sounds_like_chance(tmp_path):
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    config = XylophoneConfig(eval_episodes=3, twinkle=False)
    xylophone, arm = Xylophone(config), PsyonicArm(config)
    world = World(MujocoBackend(), xylophone, arm, seed=0, timestep_s=config.timestep_s)
    target = Target(Audio(read_reference("amp06_013.wav", 44100).astype(np.float32)), ())

    def run(seed: int):
        learner = RandomStrikes(config, xylophone, arm, StrikePercepts(config))
        context = RunContext(seed, np.random.default_rng(seed), SILENT, tmp_path)
        learner.explore(world, target, context)
        learner.fit(None, context)
        return learner, learner.perform(world, learner.plan(target), context)

    first, take = run(0)
    again, take_again = run(0)
    other, take_other = run(1)
    assert np.array_equal(take.audio.samples, take_again.audio.samples)
    assert not np.array_equal(take.audio.samples, take_other.audio.samples)
    assert first.plan(target) == again.plan(target) != other.plan(target)
    first.save(tmp_path)
    loaded = RandomStrikes(config, xylophone, arm, StrikePercepts(config))
    loaded.load(tmp_path)
    assert loaded.plan(target) == first.plan(target)
    with pytest.raises(PluginError):
        loaded.load(tmp_path / "nothing")
    # random actions strike, but not as the reference does: many strikes, wrong loudness
    rewards = [e["episode_reward"] for e in first.report()["eval_episodes"]]
    assert np.mean(rewards) < 0


def test_melody_closed_loop_from_rest_scored_per_note():
    """A firm strike (the first steps of the scripted candidates) on three bars, closed loop
    through the realistic environment: heard at each bar's pitch, unclipped, scored per note."""
    from musician_xylophone_psyonic.env import XylophoneEnv
    from musician_xylophone_psyonic.melody import play_melody, summary

    env = XylophoneEnv("thumb_wrist")
    firm = [(2, 3), (2, 3), (0, 3), (0, 3), (5, 3), (5, 3)]

    def actor():
        steps = iter(firm)
        return lambda obs: next(steps, (2, 3))

    y, scores = play_melody(env, actor, (84, 91, 96), (1, 2, 3), target_peak=0.6,
                            target_time_s=0.2)
    assert len(y) == 3 * 88200
    assert [s.pitch for s in scores] == [84, 91, 96]
    assert all(s.strikes >= 1 for s in scores) and not any(s.clipped for s in scores)
    figures = summary(scores)
    assert figures["melody_one_strike_fraction"] == np.mean([s.strikes == 1 for s in scores])
    assert figures["melody_loudness_error"] == pytest.approx(
        np.mean([abs(s.peak - 0.6) / 0.6 for s in scores]))
    with pytest.raises(ValueError):
        env.reset(seed=0, options={"note": 60})
    env.close()


def _firm_actor():
    """A fresh firm open-loop strike (the scripted candidates' first steps) per episode."""
    firm = [(2, 3), (2, 3), (0, 3), (0, 3), (5, 3), (5, 3)]

    def actor():
        steps = iter(firm)
        return lambda obs: next(steps, (2, 3))
    return actor


def test_arm_height_changes_where_and_how_hard_the_mallet_meets_the_bar():
    """The melody's lift: the same strike with the same draws of the hand, 12 mm lower over G6,
    meets the bar earlier and sounds at another loudness; lift 0 is the trained posture."""
    from musician_xylophone_psyonic.env import XylophoneEnv
    from musician_xylophone_psyonic.learner import play_episode
    from musician_xylophone_psyonic.percepts import detect_strikes

    env = XylophoneEnv("thumb_wrist")
    heard = {}
    for lift in (0.0, -0.012):
        play_episode(env, _firm_actor()(), 2, {"note": 91, "lift_m": lift})
        heard[lift] = detect_strikes(env.episode_audio(), env.sample_rate, env.config)
    play_episode(env, _firm_actor()(), 2, {"note": 91})
    plain = detect_strikes(env.episode_audio(), env.sample_rate, env.config)
    for bad in (0.5, float("nan")):
        with pytest.raises(ValueError, match="lift_m"):
            env.reset(seed=0, options={"note": 91, "lift_m": bad})
    env.close()
    assert len(heard[0.0]) and len(heard[-0.012])
    assert heard[-0.012].times_s[0] < heard[0.0].times_s[0]
    assert abs(heard[-0.012].amplitudes[0] - heard[0.0].amplitudes[0]) > 0.02
    assert plain.amplitudes[0] == heard[0.0].amplitudes[0]


def test_lift_calibration_finds_the_height_that_sounds_at_the_target():
    """calibrate_lifts tries every height on the same trial seeds and keeps the one whose
    strikes sound nearest the target peak (per bar, or one for the melody's bars pooled); the
    melody then plays each bar at its height (the note on the calibration's seed sounds exactly
    there); no trials: every bar at 0."""
    from musician_xylophone_psyonic.env import XylophoneEnv
    from musician_xylophone_psyonic.learner import play_episode
    from musician_xylophone_psyonic.melody import calibrate_lifts, play_melody, trial_error
    from musician_xylophone_psyonic.percepts import detect_strikes

    env = XylophoneEnv("thumb_wrist")
    lifts = (0.0, -0.012, -0.008, 0.004)
    peaks = {}
    for lift in lifts:
        play_episode(env, _firm_actor()(), 7, {"note": 84, "lift_m": lift})
        peaks[lift] = float(detect_strikes(env.episode_audio(), env.sample_rate,
                                           env.config).amplitudes[0])
    assert len(set(peaks.values())) == len(lifts)  # the heights sound differently
    target = peaks[-0.008]
    chosen = calibrate_lifts(env, _firm_actor(), (84, 84, 91), lifts, [7], target, per_bar=True)
    assert set(chosen) == {84, 91} and chosen[84] == -0.008
    # pooled (the default): one height for the whole melody, the same on a single bar
    pooled = calibrate_lifts(env, _firm_actor(), (84, 91), lifts, [7], target)
    assert set(pooled) == {84, 91} and pooled[84] == pooled[91] in lifts
    assert calibrate_lifts(env, _firm_actor(), (84,), lifts, [7], target) == {84: -0.008}
    _, scores = play_melody(env, _firm_actor(), (84,), (7,), target, 0.2, chosen)
    assert scores[0].loudness_error == pytest.approx(0.0, abs=1e-9)
    assert calibrate_lifts(env, _firm_actor(), (84, 91), lifts, [], target) == {84: 0.0, 91: 0.0}
    # a trial that does not strike exactly once counts as a miss
    assert trial_error(np.zeros(88200), env.sample_rate, target, env.config) == 1.0
    env.close()


class _LuckEnv:
    """A stand-in environment for the scripted grid: each candidate (its thumb index, the first
    action's) earns ``reward(candidate, seed)`` for an episode of three steps."""

    wrist = True

    def __init__(self, reward) -> None:
        self.reward = reward

    def reset(self, seed=None, options=None):
        self.seed, self.first, self.t = seed, None, 0
        return np.zeros(4, np.float32), {}

    def step(self, action):
        if self.first is None:
            self.first = int(np.asarray(action)[0])
        self.t += 1
        done = self.t >= 3
        info = {"episode_reward": float(self.reward(self.first, self.seed))} if done else {}
        return np.zeros(4, np.float32), 0.0, done, False, info


def test_scripted_confirmation_keeps_the_sure_strike_not_the_lucky_one():
    from musician_xylophone_psyonic.scripted import OpenLoopStrike, confirm

    grid = [OpenLoopStrike(0, 1, thumb, 3) for thumb in range(3)]
    screened = [10.0, 9.0, 1.0]  # candidate 0 was lucky in its two screening episodes
    # on fresh episodes candidate 0 misses every other time (reward -20), candidate 1 always strikes
    env = _LuckEnv(lambda c, seed: {0: 10.0 if seed % 2 else -20.0, 1: 9.0, 2: 1.0}[c])
    actions = lambda c: [[c.thumb, 3]] * 3  # noqa: E731
    best, reward, fresh = confirm(env, grid, screened, 2, list(range(10)), actions)
    assert best == grid[1] and reward == pytest.approx(9.0)
    assert fresh == pytest.approx([-5.0, 9.0])  # in screening order; the third was not replayed
    best, _, _ = confirm(env, grid, screened, 1, list(range(10)), actions)
    assert best == grid[0]  # with one candidate confirmed, the screening's best


def test_scripted_learner_confirms_its_best_candidates_on_fresh_episodes(tmp_path):
    from musician_xylophone_psyonic.scripted import ScriptedStrike

    small = dict(scripted_lead_steps=(1,), scripted_hold_steps=(2,), scripted_trials=1,
                 twinkle=False, control="thumb")
    y = read_reference("amp043_05.wav", 44100)
    target = Target(audio=Audio(y.astype(np.float32), 44100))
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    picks = {}
    for top in (0, 3):
        config = XylophoneConfig(scripted_confirm_top=top, scripted_confirm_trials=2, **small)
        xylophone, arm = Xylophone(config), PsyonicArm(config)
        world = World(MujocoBackend(), xylophone, arm, seed=0, timestep_s=config.timestep_s)
        learner = ScriptedStrike(config, xylophone, arm, StrikePercepts(config))
        out = learner.explore(world, target, RunContext(0, np.random.default_rng(0), SILENT, tmp_path))
        world.close()
        report = learner.report()
        picks[top] = report
        if top:  # the kept strike is the confirmed candidate of the best fresh mean
            assert out["best_reward"] == max(report["scripted_confirm_rewards"])
        assert report["scripted_candidates"] == 5  # the five non-zero thumb moves
        assert len(report["scripted_confirm_rewards"]) == top
        # the screening's 5 episodes plus 2 fresh ones per confirmed candidate, 45 steps each
        assert learner.env_steps == (5 + 2 * top) * config.action_steps
    # the same screening (the same seeds) either way; without confirmation its best is kept
    assert picks[0]["scripted_screen_strike"] == picks[3]["scripted_screen_strike"] \
        == picks[0]["scripted_strike"]
