"""Tests of the xylophone_psyonic plugin: physics, audio model, environments, PPO, evaluator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from musician.errors import AudioInputError, PluginError
from musician.types import Audio, NoteEvent, Score

from musician_xylophone_psyonic.config import XylophoneConfig
from musician_xylophone_psyonic.env import THUMB_ID, THUMB_WRIST_ID, XylophoneEnv, read_reference
from musician_xylophone_psyonic.instrument import Xylophone
from musician_xylophone_psyonic.percepts import StrikePercepts, detect_strikes

DATA = Path(__file__).resolve().parents[1] / "plugins/xylophone_psyonic/musician_xylophone_psyonic/data"
HOLD = (2, 3)  # thumb 0 deg, wrist 0 rad


def run_episode(env: XylophoneEnv, actions, seed: int = 0):
    """Play a fixed action sequence (hold afterwards); returns (return, last info)."""
    env.reset(seed=seed)
    total, done, k, info = 0.0, False, 0, {}
    while not done:
        action = actions[k] if k < len(actions) else (HOLD if env.wrist else 2)
        _, reward, done, _, info = env.step(action)
        total += reward
        k += 1
    return total, info


@pytest.fixture(scope="module")
def wrist_env():
    env = XylophoneEnv("thumb_wrist", target=DATA / "amp06_013.wav")
    yield env
    env.close()


def test_reference_recordings_are_heard_as_the_paper_names_them():
    config = XylophoneConfig()
    expected = {"amp043_05.wav": (1, 0.50, 0.43), "amp065_015.wav": (1, 0.15, 0.65),
                "amp045_025.wav": (1, 0.25, 0.45), "amp06_013.wav": (1, 0.13, 0.60),
                "double06.wav": (2, None, 0.58)}
    for name, (count, time_s, amp) in expected.items():
        y = read_reference(DATA / name, 44100)[:88200]
        strikes = detect_strikes(y, 44100, config)
        assert len(strikes) == count, name
        if time_s is not None:
            assert abs(strikes.times_s[0] - time_s) < 0.03, (name, strikes.times_s)
        assert abs(strikes.amplitudes.max() - amp) < 0.1, (name, strikes.amplitudes)


def test_calibration_matches_the_recordings():
    cal = json.loads((DATA / "calibration.json").read_text())
    assert abs(cal["measured_summary"]["fundamental_hz"] - 1989) < 5
    ratios = cal["model"]["ratios"]
    assert abs(ratios[1] - 2.70) < 0.05 and abs(ratios[-1] - 5.23) < 0.05
    decay = cal["model"]["decay_per_s"]
    assert decay[0] < decay[1] and decay[0] < decay[-1]  # higher partials decay faster
    # the model's peak range covers the recorded peaks
    peaks = cal["model_figures"]["peak_at_speed"]
    low, high = cal["measured_summary"]["peak_range"]
    assert min(peaks.values()) < low and max(peaks.values()) > high


def test_audio_model_pitch_brightness_and_velocity():
    config = XylophoneConfig()
    xylophone = Xylophone(config)
    rng = np.random.default_rng(0)
    hear = StrikePercepts(config)
    score = Score(tuple(NoteEvent(0.3 + i, n, 90.0) for i, n in enumerate((84, 95, 96))))
    heard = hear.extract(xylophone.render(score, rng))
    assert [e.pitch for e in heard] == [84, 95, 96]
    assert all(abs(e.onset_s - n.onset_s) < 0.02 for e, n in zip(heard, score))
    # faster strikes are louder and brighter (Hertz contact is shorter)
    soft = xylophone.modes.amplitudes(95, 1.0)
    hard = xylophone.modes.amplitudes(95, 3.0)
    assert hard[0] > 2.5 * soft[0]
    assert hard[-1] / hard[0] > soft[-1] / soft[0]
    with pytest.raises(AudioInputError):
        hear.extract(Audio.silence(1.0))


def test_both_environments_pass_check_env_and_are_deterministic():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    for env_id in (THUMB_ID, THUMB_WRIST_ID):
        env = gym.make(env_id)
        check_env(env.unwrapped, skip_render_check=True)
        assert env.observation_space.shape == ((2,) if env_id == THUMB_ID else (4,))
        env.close()
    env = XylophoneEnv("thumb_wrist")
    rng = np.random.default_rng(5)
    actions = [tuple(int(x) for x in rng.integers(0, (6, 7))) for _ in range(45)]
    first = run_episode(env, actions, seed=11)
    first_audio = env.episode_audio().copy()
    second = run_episode(env, actions, seed=11)
    assert first[0] == second[0]
    assert np.array_equal(first_audio, env.episode_audio())  # same seed, same audio
    assert first[1]["episode_terms"] == second[1]["episode_terms"]
    run_episode(env, actions, seed=12)
    assert not np.array_equal(first_audio, env.episode_audio())  # another seed, another take
    env.close()


def test_strike_physics_bounce_rest_and_thumb_underactuation(wrist_env):
    env = wrist_env
    # a hard strike that lifts at once sounds once, loudly, near the reference time
    _, info = run_episode(env, [HOLD, HOLD, (0, 3), (0, 3), (5, 3), (5, 3)])
    assert len(info["strikes"]["times_s"]) == 1
    assert 0.45 < info["strikes"]["amplitudes"][0] < 0.95
    # a softer strike (-20, -10, -10 deg) is quieter
    _, soft = run_episode(env, [HOLD, HOLD, (0, 3), (1, 3), (1, 3), (5, 3), (5, 3)])
    assert soft["strikes"]["amplitudes"][0] < info["strikes"]["amplitudes"][0] - 0.1
    # two strikes 0.5 s apart are heard as two
    two = [HOLD, (0, 3), (0, 3), (5, 3), (5, 3)] + [HOLD] * 10 + [(0, 3), (0, 3), (5, 3), (5, 3)]
    _, double = run_episode(env, two)
    assert len(double["strikes"]["times_s"]) == 2
    # pressing the mallet into the bar rests on it: the sound dies faster than a free ring
    run_episode(env, [HOLD, (0, 3), (0, 3), (5, 3), (5, 3)])
    free_tail = np.abs(env.episode_audio()[int(1.5 * 44100):]).max()
    run_episode(env, [HOLD, (0, 3), (0, 3), (0, 3)])
    pressed_tail = np.abs(env.episode_audio()[int(1.5 * 44100):]).max()
    assert pressed_tail < 0.5 * free_tail
    assert env.instrument.tracker.rests
    # the mallet bounces: with the thumb held at the bar, the head leaves and meets it again
    run_episode(env, [HOLD, (0, 3), (1, 3), HOLD, HOLD, (5, 3), (5, 3)])
    assert len(env.instrument.tracker.contact_durations_s) >= 2
    # the thumb does not execute a 1-degree move but executes Table I's 5-degree move
    env.reset(seed=0)
    arm, backend = env.actuator, env.backend
    q0 = arm.joint_angles(backend)[0]
    arm.move_thumb(backend, np.deg2rad(1.0))
    for _ in range(60):
        backend.step(1)
    assert abs(arm.joint_angles(backend)[0] - q0) < np.deg2rad(0.3)
    arm.move_thumb(backend, np.deg2rad(10.0))
    for _ in range(120):
        backend.step(1)
    assert arm.joint_angles(backend)[0] - q0 > np.deg2rad(7.0)


def test_short_ppo_training_beats_a_random_policy(tmp_path):
    from musician.interfaces import RunContext
    from musician.progress import SILENT
    from musician.types import Target
    from musician.world import World
    from musician_backends.mujoco_backend import MujocoBackend

    from musician_xylophone_psyonic.learner import PPOLearner
    from musician_xylophone_psyonic.robot import PsyonicArm

    config = XylophoneConfig(train_steps=4000, n_steps=500, eval_episodes=6, twinkle=True,
                             twinkle_notes=3, learning_rate=3e-3, checkpoint_every_steps=1000,
                             checkpoint_episodes=2)
    xylophone, arm = Xylophone(config), PsyonicArm(config)
    world = World(MujocoBackend(), xylophone, arm, seed=0, timestep_s=config.timestep_s)
    learner = PPOLearner(config, xylophone, arm, StrikePercepts(config))
    target = Audio(read_reference(DATA / "amp06_013.wav", 44100).astype(np.float32))
    context = RunContext(0, np.random.default_rng(0), SILENT, tmp_path)
    learner.explore(world, Target(target, ()), context)
    learner.fit(None, context)
    curve = learner.report()["learning_curve"]
    assert len(curve) >= 80 and learner.report()["env_steps"] >= 4000
    # the kept policy is the checkpoint whose deterministic trials earned the most reward
    checkpoints = learner.report()["checkpoints"]
    assert len(checkpoints) >= 4
    best = max(c["mean_reward"] for c in checkpoints)
    assert learner.checkpoints.trial_reward(learner.policy) == pytest.approx(best)
    assert learner.report()["selected_env_steps"] in [c["env_steps"] for c in checkpoints]
    # the trained (deterministic) policy against a uniformly random one, same seeds
    env = learner.make_env(world, target)
    trained, random_returns = [], []
    rng = np.random.default_rng(1)
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        done, total = False, 0.0
        while not done:
            obs, r, done, _, _ = env.step(learner.act(obs))
            total += r
        trained.append(total)
        random_returns.append(run_episode(env, [tuple(int(x) for x in rng.integers(0, (6, 7)))
                                                for _ in range(45)], seed=seed)[0])
    assert np.mean(trained) > np.mean(random_returns) + 3.0, (trained, random_returns)
    # save / load: weights only, same plan; an empty directory is refused
    learner.save(tmp_path)
    fresh = PPOLearner(config, xylophone, arm, StrikePercepts(config))
    fresh.load(tmp_path)
    assert fresh.plan(Target(target, ())) == learner.plan(Target(target, ()))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(PluginError):
        fresh.load(empty)
    # performance: the evaluation episodes, and Twinkle played closed loop with the learned
    # strike, scored note by note
    take = learner.perform(world, learner.plan(Target(target, ())), context)
    assert take.audio.duration_s == pytest.approx(6 * 2.0)
    assert learner.artifacts()["twinkle"].duration_s == pytest.approx(3 * 2.0)
    notes = learner.report()["melody_notes"]
    assert [n["note"] for n in notes] == [84, 84, 91]
    assert all(n["pitch"] == n["note"] for n in notes if n["strikes"])
    assert 0.0 <= learner.report()["melody_loudness_error"] <= 1.0
    # the arm reaches each bar of the melody: a firm strike sounds C6 C6 G6
    firm = [(k / 30, a) for k, a in enumerate([[2, 3], [0, 3], [0, 3], [5, 3], [5, 3]])]
    heard = StrikePercepts(config).extract(learner.play_twinkle(world, firm))
    assert [e.pitch for e in heard] == [84, 84, 91]
    assert np.allclose(np.diff([e.onset_s for e in heard]), 2.0, atol=0.02)


def test_timing_reward_scale_without_cap():
    """Eq. 6 with the default 0.5 s scale: a strike late by d costs d / 0.5, with no cap."""
    from musician_xylophone_psyonic.rewards import Reference, RewardFunction

    y = read_reference(DATA / "amp045_025.wav", 44100)[:88200]
    for scale_s, delay_s, expected in ((2.0, 0.2, 0.9), (0.5, 0.2, 0.6), (0.5, 0.8, -0.6)):
        config = XylophoneConfig(timing_scale_s=scale_s)
        rewards = RewardFunction(config, Reference.from_audio(y, 44100, config), 44100)
        late = np.concatenate([np.zeros(int(delay_s * 44100)), y])[:88200]
        terms, strikes = rewards.end_terms(late)
        assert len(strikes) == 1
        assert abs(terms["timing"] - expected) < 0.05, (scale_s, delay_s, terms["timing"])
        assert rewards.end_terms(y)[0]["timing"] == pytest.approx(1.0)


def test_twinkle_notes_past_the_melodys_end_are_refused_not_cut():
    """``--set twinkle_notes=100`` was accepted and played the melody's 42 notes without a word
    (config.json said 100): the key's range ends at the melody's length."""
    from musician.config import build_config
    from musician.errors import ConfigError
    from musician_xylophone_psyonic.learner import TWINKLE

    whole = build_config(XylophoneConfig, {"twinkle_notes": str(len(TWINKLE))})
    assert whole.twinkle_notes == len(TWINKLE) == 42
    with pytest.raises(ConfigError, match="twinkle_notes"):
        build_config(XylophoneConfig, {"twinkle_notes": str(len(TWINKLE) + 1)})


def test_a_seed_above_two_to_the_32_trains(tmp_path):
    """The core accepts seeds in [0, 2^63); stable-baselines3 seeds numpy's legacy generator,
    which takes 32-bit seeds only: a PPO run with seed 2^40 trains (with a 32-bit seed derived
    from it) instead of failing in its learner, and seeds below 2^32 are SB3's as before."""
    from musician.registry import PluginRegistry
    from musician.runner import run

    from musician_xylophone_psyonic.learner import sb3_seed
    from musician_xylophone_psyonic.plugin import CHECK_OVERRIDES

    assert sb3_seed(0) == 0 and sb3_seed(2 ** 32 - 1) == 2 ** 32 - 1
    derived = {sb3_seed(2 ** 40 + k) for k in range(3)}
    assert len(derived) == 3 and all(0 <= s < 2 ** 32 for s in derived)
    overrides = {k: json.dumps(v) if isinstance(v, list) else str(v) for k, v in CHECK_OVERRIDES.items()}
    out, result = run(PluginRegistry(), "xylophone_psyonic", [overrides], seed=2 ** 40,
                      out_dir=tmp_path / "run")
    assert json.loads((out / "meta.json").read_text())["status"] == "finished"
    assert 0.0 <= result.metrics["amplitude_error"] <= 1.0


def test_contact_merge_keeps_a_mallet_that_lands_again_at_once_resting_not_striking():
    """The simulated mallet lying on a bar leaves it for a step and lands again at 0.3-0.6 m/s
    (plugin README, "The mallet buzzes on the bar"). By default (``contact_merge_s`` 0) that
    landing is a new impact and the damping starts again ``rest_after_s`` into it; with
    ``contact_merge_s`` it continues the last contact: no impact, and the rest goes on at once.
    A landing after a longer flight strikes either way."""
    from dataclasses import replace
    from types import SimpleNamespace

    import mujoco

    from musician_xylophone_psyonic.instrument import HEAD_GEOM, HEAD_SITE, bar_name

    def landings(merge_s: float, start_step: int = 0):
        env = XylophoneEnv("thumb", config=replace(XylophoneConfig(), contact_merge_s=merge_s))
        env.reset(seed=0)
        tracker, (model, _) = env.instrument.tracker, env.backend.native
        head = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, HEAD_GEOM)
        bar = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{bar_name(95)}_geom")
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, HEAD_SITE)
        dt = float(model.opt.timestep)
        tracker.reset_state()
        # (touching?, head height m) per physics step: a 3 m/s strike, 20 steps on the bar, one
        # step off and a landing at 0.4 m/s, 20 steps on, then 30 steps in the air and 0.4 m/s
        lift = 0.4 * dt  # one step of a 0.4 m/s landing (m)
        flight = [lift * k for k in range(1, 16)] + [lift * k for k in range(15, 0, -1)]
        heights = [0.01, 0.005] + [0.0] * 20 + [lift, 0.0] + [0.0] * 20 + flight + [0.0] * 5
        touching = [False, False] + [True] * 20 + [False, True] + [True] * 20 + \
            [False] * len(flight) + [True] * 5
        rests, time_s = [], float(start_step) * dt
        for z, on in zip(heights, touching):
            time_s += dt  # accumulated as mj_step does: (t + dt) - dt may fall 1 ulp short of t
            xpos = np.zeros((model.nsite, 3))
            xpos[site, 2] = z
            contacts = [SimpleNamespace(geom1=head, geom2=bar, dist=-1e-4)] if on else []
            data = SimpleNamespace(ncon=len(contacts), contact=contacts, site_xpos=xpos)
            rests += tracker.update(data, time_s)[1]
        env.close()
        return [round(v, 2) for _, _, v in tracker.impacts], sum(b - a for _, a, b in rests), dt

    for start_step in range(0, 1200, 7):  # the one-step flight ends at every kind of float time
        speeds, _, _ = landings(0.0, start_step)
        assert speeds == [3.0, 0.4, 0.4], start_step  # off: the strike and both landings strike
    speeds, rested_s, dt = landings(0.0)
    assert speeds == [3.0, 0.4, 0.4]  # the strike, the landing after one step, the one after 50 ms
    merged_speeds, merged_rested_s, _ = landings(0.005)
    assert merged_speeds == [3.0, 0.4]  # the landing after one step continues the rest
    rest_after = XylophoneConfig().rest_after_s
    assert merged_rested_s == pytest.approx(rested_s + rest_after, abs=1.5 * dt)
