"""The xylophone's fast paths (issue 16, speed) give exactly what the plain code gives.

Each test runs the plugin's code next to a plain re-statement of the same step (written here,
the way the code read before it was made fast) and asserts equality to the bit: a speed-up
that changed one sample of audio, one reward or one sampled action would change the results of
every seeded run.
"""

from __future__ import annotations

import numpy as np
import pytest

from musician_xylophone_psyonic.env import XylophoneEnv


class PlainContactTracker:
    """The contact tracker's update as first written: the head position copied every step."""

    def __init__(self, tracker) -> None:
        self.t = tracker
        self.prev = None

    def update(self, data, time_s):
        t = self.t
        head = data.site_xpos[t._head_site]
        new_impacts, new_rests = [], []
        touching = t.touching(data) if data.ncon else None
        if touching is not None and t._in_contact is None:
            speed = -(head[2] - self.prev[2]) / max(t._dt, 1e-9) if self.prev is not None else 0.0
            t._in_contact = touching
            t._contact_start_s = time_s - t._dt
            if speed >= t.config.min_impact_speed_m_s:
                impact = (t._contact_start_s, touching, float(speed))
                t.impacts.append(impact)
                new_impacts.append(impact)
        elif touching is None and t._in_contact is not None:
            t.contact_durations_s.append(time_s - t._contact_start_s)
            rest_start = t._contact_start_s + t.config.rest_after_s
            if time_s > rest_start:
                t.rests.append((t._in_contact, rest_start, time_s))
            t._in_contact = None
        if t._in_contact is not None:
            rest_start = t._contact_start_s + t.config.rest_after_s
            if time_s > rest_start:
                new_rests.append((t._in_contact, max(rest_start, time_s - t._dt), time_s))
        self.prev = head.copy()
        return new_impacts, new_rests


class PlainEnv(XylophoneEnv):
    """The environment with the control period simulated the plain way."""

    def reset(self, **kwargs):
        out = super().reset(**kwargs)
        self._plain_tracker = PlainContactTracker(self.instrument.tracker)
        return out

    def _simulate_period(self) -> np.ndarray:
        backend = self.backend
        _, data = backend.native
        impacts, rests = [], []
        t0 = backend.time_s
        q0, w0 = self.actuator.joint_angles(backend)
        for _ in range(self.config.steps_per_control):
            while self._pending and self._pending[0][0] <= self._physics_step:
                self.actuator.apply_move(backend, self._pending.pop(0)[1])
            backend.step(1)
            self._physics_step += 1
            new_impacts, new_rests = self._plain_tracker.update(data, backend.time_s - self._t0)
            if new_impacts:
                self.actuator.slip(backend, len(new_impacts))
            impacts += new_impacts
            rests += new_rests
            if data.ncon:
                self._max_force = max(self._max_force, backend.max_contact_force_n())
        end_s = backend.time_s - self._t0
        segment = self.synth.advance(end_s, impacts, rests)
        a = int(round((t0 - self._t0) * self.sample_rate))
        b = min(self.n_samples, a + len(segment))
        self._audio[a:b] = segment[:b - a]
        q1, w1 = self.actuator.joint_angles(backend)
        if np.rad2deg(max(abs(q1 - q0), abs(w1 - w0))) > self.config.servo_noise_move_deg:
            from musician_xylophone_psyonic.audio import noise

            burst = noise(self._sim_rng, b - a, self.config.servo_noise_db)
            self._noise[a:b] += burst * np.hanning(b - a)
        return self._audio[a:b] + self._noise[a:b]


def episode(env, seed: int, actions) -> dict:
    """Observations, rewards, the last info and the audio of one episode."""
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for action in actions:
        obs, reward, done, _, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        if done:
            break
    return {"obs": np.array(observations), "rewards": np.array(rewards), "info": info,
            "audio": env.episode_audio(), "impacts": list(env.instrument.tracker.impacts),
            "rests": list(env.instrument.tracker.rests), "force": env.max_contact_force_n}


def test_the_fast_control_period_gives_the_plain_episode_bit_for_bit():
    """Strikes that bounce, rest on the bar and lift again, and random moves: every
    observation, reward, reward term, strike, contact and audio sample is equal."""
    fast, plain = XylophoneEnv("thumb_wrist"), PlainEnv("thumb_wrist")
    rng = np.random.default_rng(7)
    down, lift = [0, 3], [5, 3]  # -30 deg thumb moves strike; +30 lifts the mallet again
    scripts = [[down, down] + [[2, 3]] * 43,                 # strike and press: the mallet rests
               [down, down, lift, lift] + [[2, 3]] * 41,     # strike and lift
               *[rng.integers(0, [6, 7], size=(45, 2)).tolist() for _ in range(4)]]
    struck = rested = 0
    for k, actions in enumerate(scripts):
        a, b = episode(fast, 100 + k, actions), episode(plain, 100 + k, actions)
        assert np.array_equal(a["obs"], b["obs"]) and np.array_equal(a["rewards"], b["rewards"])
        assert np.array_equal(a["audio"], b["audio"])
        assert a["info"]["episode_terms"] == b["info"]["episode_terms"]
        assert a["info"]["strikes"] == b["info"]["strikes"]
        assert (a["impacts"], a["rests"], a["force"]) == (b["impacts"], b["rests"], b["force"])
        struck += len(a["impacts"]) > 0
        rested += len(a["rests"]) > 0
    assert struck >= 2 and rested >= 1  # the episodes exercised impacts and rests


def policy_pair(action_space):
    """SB3's actor-critic and the fast one, with the same weights (Table III's networks)."""
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.fast_policy import FastActorCriticPolicy
    from musician_xylophone_psyonic.learner import policy_kwargs

    config = XylophoneConfig()
    obs_space = spaces.Box(-3.0, 3.0, shape=(4,), dtype=np.float32)
    torch.manual_seed(0)
    plain = ActorCriticPolicy(obs_space, action_space, lambda _: 3e-4, **policy_kwargs(config))
    fast = FastActorCriticPolicy(obs_space, action_space, lambda _: 3e-4, **policy_kwargs(config))
    fast.load_state_dict(plain.state_dict())
    return plain, fast


def test_the_fast_policy_samples_and_learns_exactly_as_sb3s():
    """Both action spaces: the same sampled actions from the same torch seed, values and
    log-probabilities; in an update, the same log-probabilities, entropies and gradients."""
    import torch
    from gymnasium import spaces

    from musician_xylophone_psyonic.fast_torch import unchecked_distributions

    for action_space in (spaces.MultiDiscrete([6, 7]), spaces.Discrete(6)):
        plain, fast = policy_pair(action_space)
        obs = torch.as_tensor(np.random.default_rng(1).uniform(-3, 3, (100, 4)), dtype=torch.float32)
        with unchecked_distributions(), torch.no_grad():
            for deterministic in (False, True):
                torch.manual_seed(5)
                a = plain(obs[:2], deterministic)
                torch.manual_seed(5)
                b = fast(obs[:2], deterministic)
                assert all(torch.equal(x, y) for x, y in zip(a, b))
            torch.manual_seed(5)
            actions = plain(obs)[0]
            torch.manual_seed(5)
            assert torch.equal(actions, fast(obs)[0])
            assert len(torch.unique(actions)) > 1  # sampled, not one constant action
        actions = actions.float() if isinstance(action_space, spaces.MultiDiscrete) else actions.long()
        grads = []
        for policy in (plain, fast):
            with unchecked_distributions():
                values, log_prob, entropy = policy.evaluate_actions(obs, actions)
            loss = -(log_prob * torch.linspace(-1, 1, 100)).mean() + values.pow(2).mean() \
                - 0.01 * entropy.mean()
            policy.zero_grad()
            loss.backward()
            grads.append([p.grad.clone() for p in policy.parameters()])
            outputs = (values, log_prob, entropy)
            if policy is plain:
                plain_outputs = outputs
        assert all(torch.equal(x, y) for x, y in zip(plain_outputs, outputs))
        assert all(torch.equal(x, y) for x, y in zip(*grads))


def test_environment_0_in_the_main_process_steps_as_sb3s_worker_would():
    """``training_envs``: environment 0 in the main process, the other in a worker, against
    SB3's ``SubprocVecEnv`` with both in workers: the same observations, rewards, episode ends,
    infos (reward terms, strikes, the terminal observation) over two episodes from the same
    seeds, and the same answers to ``get_attr`` / ``env_method`` for each index."""
    from dataclasses import replace

    from stable_baselines3.common.vec_env import SubprocVecEnv

    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.env import read_reference
    from musician_xylophone_psyonic.parallel import EnvFactory, main_first_vec_env

    factory = EnvFactory(XylophoneConfig(), read_reference("amp06_013.wav", 44100).astype(np.float32),
                         44100)
    factories = [replace(factory, rank=i) for i in range(2)]
    actions = np.random.default_rng(3).integers(0, [6, 7], size=(90, 2, 2))
    actions[:2, 0] = actions[45:47, 1] = [0, 3]  # strikes on both environments
    runs = []
    for venv in (SubprocVecEnv(factories, start_method="forkserver"), main_first_vec_env(factories)):
        try:
            venv.seed(11)
            steps = [venv.reset()]
            for a in actions:
                obs, rewards, dones, infos = venv.step(a)
                steps.append((obs, rewards, dones, [dict(i) for i in infos]))
            attrs = (venv.get_attr("episode_actions"), venv.get_attr("rank", indices=[1]),
                     venv.env_method("episode_audio", indices=[1])[0])
            runs.append((steps, attrs))
        finally:
            venv.close()
    (a_steps, a_attrs), (b_steps, b_attrs) = runs
    assert np.array_equal(a_steps[0], b_steps[0])
    ends = 0
    for (o1, r1, d1, i1), (o2, r2, d2, i2) in zip(a_steps[1:], b_steps[1:]):
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        assert o1.dtype == o2.dtype and r1.dtype == r2.dtype and d1.dtype == d2.dtype
        for x, y in zip(i1, i2):
            assert x.keys() == y.keys()
            for key in x:
                if key == "terminal_observation":
                    assert np.array_equal(x[key], y[key])
                else:
                    assert x[key] == y[key]
        ends += int(d1.sum())
    assert ends == 4  # both environments finished both episodes
    assert a_attrs[0] == b_attrs[0] and a_attrs[1] == b_attrs[1] == [1]
    assert np.array_equal(a_attrs[2], b_attrs[2])


def test_lean_adam_steps_exactly_as_torchs_adam():
    """The fast policy's optimiser (one pass over flat buffers) against SB3's torch Adam on the
    same Table III networks: after every one of 60 steps with gradients of many magnitudes and
    a decaying learning rate, the same weights, moments and step counts; also after both
    optimisers load the other's state_dict half way (as a resumed run does); and the kept
    parameter list is the module tree's, in order."""
    import torch
    from gymnasium import spaces

    from musician_xylophone_psyonic.fast_optim import LeanAdam

    plain, fast = policy_pair(spaces.MultiDiscrete([6, 7]))
    assert type(plain.optimizer) is torch.optim.Adam and type(fast.optimizer) is LeanAdam
    assert fast.optimizer.defaults == plain.optimizer.defaults  # SB3's eps 1e-5 and the rest
    assert [id(p) for p in fast.parameters()] == [id(p) for p in torch.nn.Module.parameters(fast)]
    rng = torch.Generator().manual_seed(3)
    for k in range(60):
        grads = [torch.randn(p.shape, generator=rng) * 10.0 ** (4 * torch.rand(1, generator=rng) - 3)
                 for p in plain.parameters()]
        for policy in (plain, fast):
            policy.optimizer.param_groups[0]["lr"] = 0.01 * (1 - k / 60)
            policy.optimizer.zero_grad()
            for p, g in zip(policy.parameters(), grads):
                p.grad = g.clone()
            policy.optimizer.step()
        if k == 30:  # a resumed run: each optimiser takes the other's state
            plain_state = plain.optimizer.state_dict()
            plain.optimizer.load_state_dict(fast.optimizer.state_dict())
            fast.optimizer.load_state_dict(plain_state)
        for p, q in zip(plain.parameters(), fast.parameters()):
            assert torch.equal(p, q)
            a, b = plain.optimizer.state[p], fast.optimizer.state[q]
            assert all(torch.equal(a[n], b[n]) for n in ("step", "exp_avg", "exp_avg_sq"))
    assert float(plain.optimizer.state[next(plain.parameters())]["step"]) == 60
    assert not torch.equal(next(plain.parameters()), policy_pair(spaces.MultiDiscrete([6, 7]))[0]
                           .mlp_extractor.policy_net[0].weight)  # the weights did move


def plain_dtw_accumulated(X, Y):
    """The shape term's DTW as first written: one row at a time, fresh arrays each row."""
    cost = np.sqrt(np.maximum(0.0, (X * X).sum(0)[:, None] + (Y * Y).sum(0)[None, :]
                              - 2.0 * X.T @ Y))
    row = np.cumsum(cost[0])
    for c in cost[1:]:
        diag_up = c + np.minimum(row, np.concatenate(([np.inf], row[:-1])))
        prefix = np.cumsum(c)
        row = prefix + np.minimum.accumulate(diag_up - prefix)
    return float(row[-1])


def test_the_fast_dtw_gives_the_plain_one_bit_for_bit():
    """Eq. 7's accumulated DTW on the features of real episodes (strikes, silence) and on
    random sequences of other lengths (one frame included): the same float, to the bit."""
    from musician_xylophone_psyonic.percepts import dtw_accumulated, log_filterbank

    env = XylophoneEnv("thumb_wrist")
    reference = env.reference.features
    features = []
    for seed, actions in ((1, [[0, 3], [0, 3]] + [[2, 3]] * 43), (2, [[2, 3]] * 45),
                          (3, [[0, 3], [0, 3], [5, 3], [5, 3]] + [[2, 3]] * 41)):
        episode(env, seed, actions)
        features.append(log_filterbank(env.episode_audio(), env.sample_rate))
    rng = np.random.default_rng(4)
    pairs = [(f, reference) for f in features] + [(features[0], features[2])]
    pairs += [(rng.normal(size=(26, n)), rng.normal(size=(26, m)))
              for n, m in ((1, 1), (1, 7), (7, 1), (13, 40), (150, 90))]
    values = [dtw_accumulated(x, y) for x, y in pairs]
    assert values == [plain_dtw_accumulated(x, y) for x, y in pairs]
    assert len(set(values)) == len(values)  # distinct sequences, distinct costs


def test_the_sparse_mel_product_hears_the_same_strikes_and_rewards(monkeypatch):
    """The mel spectrogram through the sparse filterbank equals the dense product to 1e-12
    (another summation order), and on 12 episodes (strikes, presses, random moves) every
    strike heard, every end-of-episode reward term and the evaluator's shape features are as
    with the dense product: the onsets are frame decisions that rounding does not move."""
    from musician_xylophone_psyonic import percepts

    env = XylophoneEnv("thumb_wrist")
    rng = np.random.default_rng(8)
    down, lift = [0, 3], [5, 3]
    scripts = [[down, down] + [[2, 3]] * 43, [down, down, lift, lift] + [[2, 3]] * 41,
               [down, lift, down, lift] + [[2, 3]] * 41]
    scripts += [rng.integers(0, [6, 7], size=(45, 2)).tolist() for _ in range(9)]
    audio = []
    for k, actions in enumerate(scripts):
        episode(env, 200 + k, actions)
        audio.append(env.episode_audio())
    heard = []
    for filters in (percepts.sparse_mel_filters, percepts.mel_filters):  # fast, then plain
        monkeypatch.setattr(percepts, "sparse_mel_filters", filters)
        heard.append([(env.rewards.end_terms(y), percepts.log_mel(y, env.sample_rate, 128))
                      for y in audio])
    struck = 0
    for (fast_terms, fast_mel), (plain_terms, plain_mel) in zip(*heard):
        assert fast_terms[0] == plain_terms[0]
        assert np.array_equal(fast_terms[1].times_s, plain_terms[1].times_s)
        assert np.array_equal(fast_terms[1].amplitudes, plain_terms[1].amplitudes)
        assert np.allclose(fast_mel, plain_mel, rtol=0, atol=1e-12)  # dB, floored at -100
        struck += len(fast_terms[1]) > 0
    assert struck >= 3


@pytest.mark.parametrize("torch_threads", [1, 2])
def test_the_fast_ppo_update_learns_sb3s_weights(torch_threads):
    """Plain SB3 (its PPO, actor-critic and torch's Adam) against the learner's stack (FastPPO's
    update with the lean gradient clipping, the fast policy, LeanAdam), each on its own
    environment from the same seeds, two rollouts and two updates with clipping active: the
    same weights, the same Adam moments, to the bit with two torch threads; with one (the
    learner's own setting, ``PPOLearner.explore``) to float32 rounding (session 19, torch
    2.13.0: weights differ by at most 9e-8, relative 1.6e-6)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        _fast_ppo_against_sb3(torch, exact=torch_threads == 2)
    finally:
        torch.set_num_threads(before)


def _fast_ppo_against_sb3(torch, exact: bool) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    from musician_xylophone_psyonic import fast_ppo
    from musician_xylophone_psyonic.config import XylophoneConfig
    from musician_xylophone_psyonic.fast_policy import FastActorCriticPolicy
    from musician_xylophone_psyonic.fast_torch import unchecked_distributions
    from musician_xylophone_psyonic.learner import policy_kwargs

    totals = []
    lean_clip = fast_ppo.clip_grad_norm

    def recording_clip(parameters, max_norm):
        total = lean_clip(parameters, max_norm)
        totals.append(float(total))
        return total

    config = XylophoneConfig()
    models = []
    for algo, policy in ((PPO, "MlpPolicy"), (fast_ppo.FastPPO, FastActorCriticPolicy)):
        env = XylophoneEnv("thumb_wrist")
        model = algo(policy, env, n_steps=90, batch_size=45, n_epochs=4, learning_rate=0.01,
                     policy_kwargs=policy_kwargs(config), seed=6, device="cpu", verbose=0)
        model.set_logger(Logger(folder=None, output_formats=[]))
        fast_ppo.clip_grad_norm = recording_clip
        try:
            with unchecked_distributions():
                model.learn(total_timesteps=180)
        finally:
            fast_ppo.clip_grad_norm = lean_clip
        models.append(model)
    plain, fast = models
    assert type(fast.policy.optimizer).__name__ == "LeanAdam"
    assert len(totals) == 2 * 4 * 2 and max(totals) > fast.max_grad_norm  # clipping acted
    def same(a, b) -> bool:
        return torch.equal(a, b) if exact else torch.allclose(a, b, rtol=1e-5, atol=1e-7)

    for p, q in zip(plain.policy.parameters(), fast.policy.parameters()):
        assert same(p, q)
        a, b = plain.policy.optimizer.state[p], fast.policy.optimizer.state[q]
        assert all(same(a[n], b[n]) for n in ("step", "exp_avg", "exp_avg_sq"))


def test_step_accepts_exactly_the_actions_the_space_contains():
    """The environment's own action check (fast for PPO's int64 arrays) accepts and refuses
    exactly what gymnasium's ``MultiDiscrete.contains`` does: wrong range, dtype or shape raise
    ValueError, a valid action steps."""
    env = XylophoneEnv("thumb_wrist")
    cases = [np.array([0, 0]), np.array([5, 6]), np.array([6, 0]), np.array([-1, 2]),
             np.array([1, 7]), np.array([1, 2], np.int32), np.array([1, 2], np.uint64),
             np.array([1.0, 2.0]), np.array([1, 2, 3]), [1, 2], np.array([[1, 2]])]
    for action in cases:
        env.reset(seed=0)
        if env.action_space.contains(np.asarray(action)):
            env.step(action)
        else:
            with pytest.raises(ValueError):
                env.step(action)
    env.close()
