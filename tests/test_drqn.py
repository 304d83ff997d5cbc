"""sb3_drqn.DRQN: targets, the SB3 surface (predict, save/load, resume, callbacks), masking, bad input (and the
observation spaces both learners refuse)."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_drqn import DRQN, PQN
from sb3_drqn.benchmark import BUDGET, EVAL_EVERY, make_cartpole_no_velocity, run
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

th.set_num_threads(1)

SMALL_NET = dict(net_arch=dict(pre_lstm=[16], lstm_hidden=16, value=[16], advantage=[16]))


class TwoStepEnv(gym.Env):
    """Two steps, then terminal. Step 0 (obs [1, 0]): action 1 pays 1, action 0 pays 0. Step 1 (obs [0, 1]):
    action 0 pays 2, action 1 pays 0. With discount 0.5: Q(s0) = [0 + 0.5·2, 1 + 0.5·2] = [1, 2] and
    Q(s1) = [2, 0]."""

    observation_space = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
    action_space = spaces.Discrete(2)
    Q = np.array([[1.0, 2.0], [2.0, 0.0]])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([1.0, 0.0], np.float32), {}

    def step(self, action):
        reward = [[0.0, 1.0], [2.0, 0.0]][self.t][int(action)]
        self.t += 1
        return np.array([0.0, 1.0], np.float32), reward, self.t == 2, False, {}


class MaskedEnv(gym.Env):
    """Dict observation with a random allowed-action mask; taking a forbidden action raises."""

    observation_space = spaces.Dict(
        {"x": spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32), "allowed": spaces.MultiBinary(4)}
    )
    action_space = spaces.Discrete(4)

    def _obs(self):
        self.allowed = np.zeros(4, np.int8)
        self.allowed[self.np_random.choice(4, size=int(self.np_random.integers(1, 4)), replace=False)] = 1
        return {"x": self.np_random.uniform(-1, 1, 3).astype(np.float32), "allowed": self.allowed.copy()}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        assert self.allowed[int(action)], f"forbidden action {action} taken under mask {self.allowed}"
        self.t += 1
        done = self.t >= 8
        return (
            self._obs(),
            float(action == 0),
            done,
            False,
            {"is_success": done and self.np_random.random() < 0.5},
        )


def small_drqn(env, **kwargs):
    settings = dict(
        learning_starts=0,
        batch_size=4,
        train_freq=4,
        max_len=5,
        policy_kwargs=SMALL_NET,
        seed=0,
        device="cpu",
    )
    settings.update(kwargs)
    return DRQN("MlpLstmPolicy", env, **settings)


def assert_same_greedy_rollout(model, other, env, seed: int, steps: int) -> None:
    """Both models act greedily on one Dict-observation episode: same actions and LSTM states at every step."""
    obs, _ = env.reset(seed=seed)
    state_a = state_b = None
    start = np.array([True])
    for _ in range(steps):
        batch = {k: v[None] for k, v in obs.items()}
        action_a, state_a = model.predict(batch, state_a, start, deterministic=True)
        action_b, state_b = other.predict(batch, state_b, start, deterministic=True)
        np.testing.assert_array_equal(action_a, action_b)
        np.testing.assert_array_equal(state_a[0], state_b[0])
        obs, *_ = env.step(int(action_a[0]))
        start = np.array([False])


def assert_knows_the_two_step_q_values(model) -> None:
    """The model's Q-values along the two-step episode (s0 then s1) are :attr:`TwoStepEnv.Q`."""
    obs = th.tensor([[[1.0, 0.0]], [[0.0, 1.0]]])
    with th.no_grad():
        q, _ = model.policy.q_net(obs)
    np.testing.assert_allclose(q[:, 0].numpy(), TwoStepEnv.Q, atol=0.05)


def test_td_target_on_the_two_step_problem():
    model = small_drqn(TwoStepEnv(), gamma=0.5, sampler="episode", double_q=False)
    model.learn(40)
    batch = model.replay_buffer.sample(4, "episode")
    with th.no_grad():
        target_q, _ = model.policy.q_net_target(batch.observations)
        online_q, _ = model.policy.q_net(batch.observations)
    targets = model.td_targets(batch, online_q)
    rewards = th.tensor([[0.0, 1.0], [2.0, 0.0]])[th.arange(2)[:, None], batch.actions[:2]]
    # step 0: r + 0.5 · max_a Q_target(s1, a); step 1: r (terminal, no bootstrap)
    assert th.allclose(targets[0], rewards[0] + 0.5 * target_q[1].max(-1).values)
    assert th.allclose(targets[1], rewards[1])
    model.n_steps = 2
    model._setup_model()  # the 2-step return of step 0 reaches the terminal state: no bootstrap at all
    model.learn(40)
    batch = model.replay_buffer.sample(4, "episode")
    targets = model.td_targets(batch, model.policy.q_net(batch.observations)[0])
    rewards = th.tensor([[0.0, 1.0], [2.0, 0.0]])[th.arange(2)[:, None], batch.actions[:2]]
    assert th.allclose(targets[0], rewards[0] + 0.5 * rewards[1])


def test_learns_the_known_q_values_of_the_two_step_problem():
    model = small_drqn(
        TwoStepEnv(),
        gamma=0.5,
        learning_rate=5e-3,
        sampler="episode",
        batch_size=16,
        train_freq=2,
        target_update_interval=10,
        exploration_initial_eps=1.0,
        exploration_final_eps=1.0,
    )
    model.learn(800)
    assert_knows_the_two_step_q_values(model)


def test_burn_in_steps_do_not_enter_the_loss():
    model = small_drqn(make_cartpole_no_velocity(), sampler="window", max_len=4, burn_in=3)
    model.learn(300)
    batch = model.replay_buffer.sample(4, "window", max_len=4, burn_in=3)
    assert (~batch.loss_mask).any()
    th.manual_seed(0)
    loss = model.loss_of(batch)
    untrained = batch.returns.clone()
    untrained[~batch.loss_mask] += 1e3
    th.manual_seed(0)
    assert model.loss_of(batch._replace(returns=untrained)) == loss
    trained = batch.returns.clone()
    trained[batch.loss_mask] += 1e3
    assert model.loss_of(batch._replace(returns=trained)) > loss


def test_predict_carries_the_lstm_state_like_recurrent_ppo():
    env = make_vec_env(make_cartpole_no_velocity, n_envs=3, seed=0)
    model = small_drqn(env)
    obs = env.reset()
    actions, state = model.predict(obs, deterministic=True)
    assert actions.shape == (3,) and state[0].shape == (1, 3, 16) and state[1].shape == (1, 3, 16)
    # the returned state continues the sequence: step by step equals the LSTM run over the whole sequence
    sequence = [obs]
    for _ in range(4):
        obs, *_ = env.step(actions)
        sequence.append(obs)
        actions, state = model.predict(obs, state, np.zeros(3, bool), deterministic=True)
    with th.no_grad():
        q_seq, (h, c) = model.policy.q_net(th.tensor(np.stack(sequence)))
    np.testing.assert_allclose(state[0], h.numpy(), atol=1e-5)
    np.testing.assert_array_equal(actions, q_seq[-1].argmax(-1).numpy())
    # an episode start resets the state of that env only
    _, reset_state = model.predict(obs, state, np.array([True, False, False]), deterministic=True)
    _, fresh_state = model.predict(obs, None, deterministic=True)
    np.testing.assert_allclose(reset_state[0][:, 0], fresh_state[0][:, 0], atol=1e-6)
    assert not np.allclose(reset_state[0][:, 1], fresh_state[0][:, 1])
    # a single (unbatched) observation gives a scalar action
    action, _ = model.predict(obs[0], deterministic=True)
    assert np.ndim(action) == 0


def test_save_load_round_trip_gives_identical_predictions(tmp_path):
    env = MaskedEnv()
    model = small_drqn(env, policy_kwargs=dict(SMALL_NET, action_mask_key="allowed"))
    model.learn(200)
    model.save(tmp_path / "model.zip")
    loaded = DRQN.load(tmp_path / "model.zip", env=env, device="cpu")
    assert_same_greedy_rollout(model, loaded, env, seed=5, steps=10)
    assert loaded.num_timesteps == model.num_timesteps and loaded._n_updates == model._n_updates
    model.save_replay_buffer(tmp_path / "replay.pkl")
    loaded.load_replay_buffer(tmp_path / "replay.pkl")
    assert loaded.replay_buffer.sizes() == model.replay_buffer.sizes()


def test_learn_with_reset_num_timesteps_false_continues_the_same_run():
    env = Monitor(make_cartpole_no_velocity())
    model = small_drqn(env, exploration_steps=1000)
    model.learn(300)
    updates, eps = model._n_updates, model.exploration_rate
    model.learn(300, reset_num_timesteps=False)
    assert model.num_timesteps == 600
    assert model._n_updates == updates + 75  # one update per train_freq = 4 steps, no restart
    assert model.exploration_rate < eps
    # no episode was cut at the boundary between the two learn() calls
    stored = [e.length for e in model.replay_buffer.memories[0]]
    assert stored == env.get_episode_lengths()[: len(stored)]
    model.learn(100)  # a fresh run resets the counters
    assert model.num_timesteps == 100


def test_action_masking_never_chooses_a_forbidden_action():
    env = make_vec_env(MaskedEnv, n_envs=2, seed=0)
    model = small_drqn(
        env,
        policy_kwargs=dict(SMALL_NET, action_mask_key="allowed", advantage_extra_key="allowed"),
        success_fraction=0.5,
        min_episodes=2,
        exploration_initial_eps=0.5,
        exploration_final_eps=0.5,
    )
    model.learn(400)  # MaskedEnv raises on a forbidden action, greedy or random
    assert model._n_updates > 0 and min(model.replay_buffer.sizes()) >= 2
    obs = env.reset()
    for _ in range(50):
        for deterministic in (True, False):
            actions, _ = model.predict(obs, deterministic=deterministic)
            assert obs["allowed"][np.arange(2), actions].all()
        obs, *_ = env.step(actions)


def test_input_noise_and_source_dropout_only_in_training():
    env = MaskedEnv()
    model = small_drqn(env, policy_kwargs=dict(SMALL_NET, input_noise={"x": 0.1}, input_dropout=0.5))
    net = model.policy.q_net
    x = th.ones(200, 3)
    net.train(True)
    noisy = net._regularise("x", x)
    dropped = (noisy == 0).all(dim=-1)
    assert 50 < dropped.sum() < 150  # whole sources dropped, about half the time
    kept = noisy[~dropped] * 0.5  # kept inputs are scaled by 1 / (1 - p)
    assert kept.std() > 0.05 and abs(kept.mean() - 1) < 0.05
    net.train(False)
    assert th.equal(net._regularise("x", x), x)
    assert not model.policy.q_net_target.training


def test_callbacks_logger_and_evaluate_policy(tmp_path):
    env = make_vec_env(make_cartpole_no_velocity, n_envs=2, seed=0)
    model = small_drqn(env, tensorboard_log=str(tmp_path / "tb"), verbose=0)
    eval_cb = EvalCallback(
        make_vec_env(make_cartpole_no_velocity, n_envs=1),
        eval_freq=100,
        n_eval_episodes=2,
        log_path=str(tmp_path / "eval"),
    )
    ckpt_cb = CheckpointCallback(save_freq=100, save_path=str(tmp_path / "ckpt"))
    model.learn(400, callback=[eval_cb, ckpt_cb], log_interval=1, progress_bar=True)
    assert eval_cb.evaluations_timesteps == [200, 400]  # eval_freq counts vec steps of 2 envs
    assert len(list((tmp_path / "ckpt").glob("*.zip"))) == 2
    assert any((tmp_path / "tb").rglob("events.out.tfevents.*"))
    mean, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=3)
    assert mean > 0


@pytest.mark.parametrize(
    "space, named",
    [
        (spaces.Tuple((spaces.Discrete(2), spaces.Discrete(3))), "Tuple"),
        (spaces.Dict({"a": spaces.Dict({"b": spaces.Discrete(2)})}), "key 'a'"),
        (spaces.Text(5), "Text"),
    ],
)
@pytest.mark.parametrize("algorithm", [DRQN, PQN])
def test_an_unsupported_observation_space_is_refused(space, named, algorithm):
    class Env(gym.Env):
        observation_space = space
        action_space = spaces.Discrete(2)

    with pytest.raises(ValueError, match=f"{algorithm.__name__} cannot handle the observation space.*{named}"):
        algorithm("MlpLstmPolicy", Env())


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="Discrete action space"):
        DRQN("MlpLstmPolicy", "Pendulum-v1")
    with pytest.raises(ValueError, match="net_arch keys \\['lstm_size'\\]"):
        DRQN("MlpLstmPolicy", "CartPole-v1", policy_kwargs=dict(net_arch=dict(lstm_size=8)))
    with pytest.raises(ValueError, match="action_mask_key='mask'"):
        DRQN("MultiInputLstmPolicy", MaskedEnv(), policy_kwargs=dict(action_mask_key="mask"))
    with pytest.raises(ValueError, match="sampler='last'"):
        DRQN("MlpLstmPolicy", "CartPole-v1", sampler="last")


@pytest.mark.slow  # over a minute on 2 shared cores: 2 × 56M LSTM parameters
def test_paper_sized_network_runs_an_update():
    # SPEC §4: object branch 165→512→512, two 512 feature branches, FC 1536, 3×1536 LSTM, FC 2048 split
    # 1024/1024 into the streams, allowed actions into the advantage stream, Adam 1e-5, tail sampling, 8+8.
    class PaperEnv(gym.Env):
        observation_space = spaces.Dict(
            {
                "objects": spaces.Box(-1, 1, (33, 5), np.float32),
                "crop": spaces.Box(-10, 10, (64,), np.float32),
                "view": spaces.Box(-10, 10, (64,), np.float32),
                "allowed": spaces.MultiBinary(7),
            }
        )
        action_space = spaces.Discrete(7)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.t = 0
            return self.observation_space.sample() | {"allowed": np.ones(7, np.int8)}, {}

        def step(self, action):
            self.t += 1
            obs = self.observation_space.sample() | {"allowed": np.ones(7, np.int8)}
            return obs, -2.0, self.t == 3, False, {"is_success": self.np_random.random() < 0.5}

    net_arch = dict(
        branches={"objects": [512, 512], "crop": [512], "view": [512]},
        pre_lstm=[1536],
        lstm_hidden=1536,
        lstm_layers=3,
        post_lstm=[],
        value=[1024],
        advantage=[1024],
    )
    policy_kwargs = dict(
        net_arch=net_arch,
        action_mask_key="allowed",
        advantage_extra_key="allowed",
        input_noise={"objects": 0.1, "crop": 0.05, "view": 0.05},
        input_dropout=0.1,
    )
    model = DRQN(
        "MultiInputLstmPolicy",
        PaperEnv(),
        learning_rate=1e-5,
        batch_size=2,
        success_fraction=0.5,
        min_episodes=1,
        gamma=1.0,
        policy_kwargs=policy_kwargs,
        device="cpu",
        seed=0,
    )
    lstm_params = sum(p.numel() for p in model.policy.q_net.lstm.parameters())
    assert model.policy.q_net.lstm.num_layers == 3 and lstm_params > 50_000_000
    model.learn(25)  # one gradient step at step 25 (both memories hold episodes by then)
    assert model._n_updates == 1


def test_a_benchmark_run_can_stop_at_the_first_evaluation_reaching_the_threshold():
    result = run("drqn", 3000, seed=0, eval_every=1000, eval_episodes=2, threshold=15, stop_when_solved=True)
    assert result.steps == result.solved_at == result.curve[-1][0] < 3000
    assert all(mean < 15 for _, mean in result.curve[:-1]) and result.curve[-1][1] >= 15


@pytest.mark.slow  # about 6 minutes on one core: seed 0 first reaches 450 at 60k steps
def test_solves_cartpole_without_velocities():
    # the benchmark's DRQN settings (DRQN_CARTPOLE), budget and evaluations (avos bench drqn-cartpole), stopped at
    # the first evaluation reaching 450; that checkpoint, evaluated again on 20 new greedy episodes, must hold
    result = run("drqn", BUDGET, seed=0, eval_every=EVAL_EVERY, eval_episodes=20, stop_when_solved=True)
    assert result.solved_at is not None and result.steps == result.solved_at <= BUDGET, result
    assert result.best_reward >= 450, result


def test_stored_state_is_the_acting_state_and_starts_the_sampled_windows():
    env = make_vec_env(make_cartpole_no_velocity, n_envs=2, seed=0)
    # learning_starts beyond the run: the weights stay fixed, so the acting states can be recomputed
    model = small_drqn(env, stored_state=True, sampler="window", max_len=4, burn_in=2, learning_starts=10**6)
    model.learn(400)
    q_net = model.policy.q_net
    episodes = list(model.replay_buffer.memories[0])
    assert len(episodes) > 4
    for episode in episodes:
        assert episode.lstm_states.shape == (episode.length, 2, 1, 16)
        np.testing.assert_array_equal(episode.lstm_states[0], 0.0)  # every episode starts from zeros
        with th.no_grad():
            for t in (1, episode.length // 2, episode.length - 1):
                _, (h, c) = q_net(th.as_tensor(episode.observations["obs"][:t, None]))
                np.testing.assert_allclose(episode.lstm_states[t, 0], h[:, 0].numpy(), atol=1e-5)
                np.testing.assert_allclose(episode.lstm_states[t, 1], c[:, 0].numpy(), atol=1e-5)
    # a sampled window replayed from its stored state gives the Q-values of the whole episode run from zero
    batch = model.replay_buffer.sample(8, "window", max_len=4, burn_in=2)
    with th.no_grad():
        q_window, _ = q_net(batch.observations, batch.initial_states)
        for b in range(8):
            first = batch.observations[0, b]
            episode, start = next(
                (e, t)
                for e in episodes
                for t in range(e.length)
                if th.equal(th.as_tensor(e.observations["obs"][t]), first)
                and th.allclose(th.as_tensor(e.lstm_states[t, 0]), batch.initial_states[0][:, b])
            )
            q_full, _ = q_net(th.as_tensor(episode.observations["obs"][:, None]))
            trained = batch.loss_mask[:, b]
            rows = th.arange(len(trained))[trained] + start
            np.testing.assert_allclose(q_window[trained, b].numpy(), q_full[rows, 0].numpy(), atol=1e-5)
    assert not th.equal(batch.initial_states[0], th.zeros_like(batch.initial_states[0]))
    # without the option, nothing is stored and windows start from zeros
    plain = small_drqn(env, sampler="window", max_len=4, burn_in=2)
    plain.learn(200)
    assert plain.replay_buffer.memories[0][0].lstm_states is None
    assert plain.replay_buffer.sample(4, "window", max_len=4, burn_in=2).initial_states is None
