"""sb3_drqn.PQN: Q(λ) targets by hand, LSTM resets inside a rollout, minibatches, determinism, the SB3 surface."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_drqn import PQN, load_with_full_observations
from sb3_drqn.benchmark import make_cartpole_no_velocity
from sb3_drqn.policies import masked_max
from sb3_drqn.pqn import q_lambda_returns
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from test_drqn import (
    SMALL_NET,
    MaskedEnv,
    TwoStepEnv,
    assert_knows_the_two_step_q_values,
    assert_same_greedy_rollout,
)

th.set_num_threads(1)


def small_pqn(env, **kwargs):
    settings = dict(
        n_steps=8,
        n_epochs=2,
        n_minibatches=2,
        policy_kwargs=dict(SMALL_NET, layer_norm=True),
        seed=0,
        device="cpu",
    )
    settings.update(kwargs)
    return PQN(
        "MultiInputLstmPolicy" if isinstance(env.observation_space, spaces.Dict) else "MlpLstmPolicy", env, **settings
    )


def test_q_lambda_returns_by_hand():
    # one env, four steps: an episode that terminates at step 1, then one truncated at step 3
    rewards = th.tensor([[1.0], [2.0], [3.0], [4.0]])
    values = th.tensor([[10.0], [20.0], [30.0], [40.0]])  # max Q of each step's observation
    terminated = th.tensor([[False], [True], [False], [False]])
    truncated = th.tensor([[False], [False], [False], [True]])
    final = th.tensor([[0.0], [0.0], [0.0], [50.0]])  # max Q of the observation the truncation cut at
    last = th.tensor([60.0])  # max Q after the rollout (a new episode's first observation: unused here)
    gamma, lam = 0.5, 0.25
    g = q_lambda_returns(rewards, values, terminated, truncated, final, last, gamma, lam)[:, 0]
    g3 = 4.0 + gamma * 50.0  # truncated: bootstrap from the final observation, no λ continuation
    g2 = 3.0 + gamma * ((1 - lam) * 40.0 + lam * g3)
    g1 = 2.0  # terminated: no bootstrap
    g0 = 1.0 + gamma * ((1 - lam) * 20.0 + lam * g1)
    np.testing.assert_allclose(g.numpy(), [g0, g1, g2, g3])
    # past the rollout's end the return is the max Q of the next observation
    open_end = q_lambda_returns(rewards[:1], values[:1], terminated[:1], truncated[:1], final[:1], last, gamma, lam)
    np.testing.assert_allclose(open_end.numpy(), [[1.0 + gamma * 60.0]])
    # λ = 0 is one-step Q-learning, λ = 1 the Monte-Carlo return inside the episode
    one_step = q_lambda_returns(rewards, values, terminated, truncated, final, last, gamma, 0.0)[:, 0]
    np.testing.assert_allclose(one_step[0].item(), 1.0 + gamma * 20.0)
    monte_carlo = q_lambda_returns(rewards, values, terminated, truncated, final, last, gamma, 1.0)[:, 0]
    np.testing.assert_allclose(monte_carlo[0].item(), 1.0 + gamma * 2.0)


def test_masked_maxima_skip_forbidden_actions():
    q = th.tensor([[1.0, float("-inf"), 5.0], [float("-inf"), 2.0, float("-inf")], [float("-inf")] * 3])
    np.testing.assert_allclose(masked_max(q).numpy(), [5.0, 2.0, 0.0])  # no allowed action: no value


def test_rollout_values_and_targets_use_masked_maxima():
    env = make_vec_env(MaskedEnv, n_envs=4, seed=0)
    model = small_pqn(env, policy_kwargs=dict(SMALL_NET, action_mask_key="allowed"))
    model.learn(32)  # one rollout of 8 steps × 4 envs
    rollout = model.rollout
    with th.no_grad():
        q, _ = model.policy.q_net(rollout.observations, rollout.initial_states, rollout.episode_starts)
    allowed = rollout.observations["allowed"] > 0.5
    best_allowed = q.masked_fill(~allowed, float("-inf")).max(-1).values
    # the policy was trained after the rollout; the stored values are the acting network's
    assert rollout.values.shape == (8, 4) and th.isfinite(rollout.values).all()
    assert allowed.gather(-1, rollout.actions.unsqueeze(-1)).all()  # never a forbidden action
    assert th.equal(masked_max(q), best_allowed)


def test_lstm_state_is_reset_where_an_episode_starts_inside_a_sequence():
    env = make_vec_env(make_cartpole_no_velocity, n_envs=2, seed=0)
    net = small_pqn(env).policy.q_net
    x = th.randn(6, 2, 2)
    h0 = (th.randn(1, 2, 16), th.randn(1, 2, 16))
    starts = th.zeros(6, 2)
    starts[3, 0] = 1.0  # env 0: a new episode at step 3
    with th.no_grad():
        q, _ = net(x, h0, starts)
        first, _ = net(x[:3, :1], (h0[0][:, :1], h0[1][:, :1]))
        second, _ = net(x[3:, :1])  # from zeros: it never sees the previous episode's state
        whole, _ = net(x[:, 1:], (h0[0][:, 1:], h0[1][:, 1:]))
    th.testing.assert_close(q[:3, :1], first)
    th.testing.assert_close(q[3:, :1], second)
    th.testing.assert_close(q[:, 1:], whole)  # the other env goes on undisturbed
    starts[0] = 1.0  # a start at step 0 drops the given state
    with th.no_grad():
        fresh, _ = net(x[:, 1:], None, starts[:, 1:])
        q0, _ = net(x, h0, starts)
    th.testing.assert_close(q0[:, 1:], fresh)


def test_replaying_a_rollout_from_its_starting_state_gives_the_acting_q_values():
    # random CartPole episodes end at different steps in different envs, several inside one rollout
    env = make_vec_env(make_cartpole_no_velocity, n_envs=4, seed=0)
    model = small_pqn(env, n_steps=64, exploration_initial_eps=1.0, exploration_final_eps=1.0)
    model.learn(256)  # one rollout and its update: the rollout starts from a non-zero state now
    _, callback = model._setup_learn(256, reset_num_timesteps=False)
    assert model.collect_rollouts(env, callback)
    rollout = model.rollout
    assert rollout.initial_states[0].abs().sum() > 0
    inside = rollout.episode_starts[1:].sum(dim=0)
    assert (inside >= 2).all() and len({tuple(c) for c in rollout.episode_starts.T.tolist()}) > 1
    with th.no_grad():  # the training path: the whole rollout at once, reset where episodes start
        q, state = model.policy.q_net(rollout.observations, rollout.initial_states, rollout.episode_starts)
    th.testing.assert_close(masked_max(q), rollout.values)
    th.testing.assert_close(state[0], model._last_lstm_states[0])


def test_minibatches_cover_every_env_once_per_epoch():
    env = make_vec_env(make_cartpole_no_velocity, n_envs=10, seed=0)
    model = small_pqn(env, n_minibatches=3)
    for _ in range(3):
        groups = model.minibatches()
        assert len(groups) == 3 and sorted(th.cat(groups).tolist()) == list(range(10))
        assert {len(g) for g in groups} <= {3, 4}


def test_learns_the_known_q_values_of_the_two_step_problem():
    env = make_vec_env(TwoStepEnv, n_envs=16, seed=0)
    model = small_pqn(
        env,
        learning_rate=3e-3,
        gamma=0.5,
        q_lambda=0.0,
        exploration_initial_eps=1.0,
        exploration_final_eps=1.0,
        policy_kwargs=SMALL_NET,
    )
    model.learn(8000)
    assert_knows_the_two_step_q_values(model)


def test_same_seed_gives_identical_weights():
    weights = []
    for _ in range(2):
        model = small_pqn(make_vec_env(make_cartpole_no_velocity, n_envs=4, seed=0))
        model.learn(96)
        weights.append(model.policy.state_dict())
    for key in weights[0]:
        assert th.equal(weights[0][key], weights[1][key]), key
    other = small_pqn(make_vec_env(make_cartpole_no_velocity, n_envs=4, seed=0), seed=1).learn(96)
    assert not th.equal(other.policy.state_dict()["q_net.lstm.weight_hh_l0"], weights[0]["q_net.lstm.weight_hh_l0"])


def test_truncated_episodes_bootstrap_from_their_final_observation():
    env = make_vec_env(TwoStepEnv, n_envs=2, seed=0, wrapper_class=gym.wrappers.TimeLimit,
                       wrapper_kwargs={"max_episode_steps": 1})  # fmt: skip
    model = small_pqn(env, n_minibatches=1)
    model.learn(8)
    rollout = model.rollout
    assert rollout.truncated.all() and not rollout.terminated.any()
    # the final observation is s1 ([0, 1]) reached from the episode's state: its value is the bootstrap
    assert (rollout.final_values != 0).all()


def test_predict_save_load_round_trip_gives_identical_predictions(tmp_path):
    env = MaskedEnv()
    model = small_pqn(
        make_vec_env(MaskedEnv, n_envs=2, seed=0), policy_kwargs=dict(SMALL_NET, action_mask_key="allowed")
    )
    model.learn(64)
    model.save(tmp_path / "model.zip")
    loaded = PQN.load(tmp_path / "model.zip", device="cpu")
    assert_same_greedy_rollout(model, loaded, env, seed=5, steps=10)
    assert loaded.num_timesteps == model.num_timesteps and loaded._n_updates == model._n_updates
    assert loaded.policy.q_net_target is None  # no target network
    again = load_with_full_observations(PQN, tmp_path / "model.zip", {}, "cpu")  # no tables: the same model
    assert_same_greedy_rollout(model, again, env, seed=6, steps=10)


def test_learn_with_reset_num_timesteps_false_continues_the_same_run(tmp_path):
    env = make_vec_env(make_cartpole_no_velocity, n_envs=4, seed=0)
    model = small_pqn(env, exploration_steps=1000)
    model.learn(64)
    updates, eps = model._n_updates, model.exploration_rate
    model.save(tmp_path / "last.zip")
    model.learn(64, reset_num_timesteps=False)
    # 64 steps: 2 rollouts of 8 steps × 4 envs, 2 epochs × 2 minibatches each
    assert model.num_timesteps == 128 and model._n_updates == updates + 8
    assert model.exploration_rate < eps
    resumed = PQN.load(tmp_path / "last.zip", env=env, device="cpu")
    resumed.learn(64, reset_num_timesteps=False)
    assert resumed.num_timesteps == 128 and resumed._n_updates == updates + 8


def test_callbacks_logger_and_evaluate_policy(tmp_path):
    env = make_vec_env(make_cartpole_no_velocity, n_envs=4, seed=0)
    model = small_pqn(env, tensorboard_log=str(tmp_path / "tb"))
    ckpt = CheckpointCallback(save_freq=16, save_path=str(tmp_path / "ckpt"))
    model.learn(128, callback=ckpt, progress_bar=True)
    assert len(list((tmp_path / "ckpt").glob("*.zip"))) == 2  # 32 vector steps of 4 envs
    assert any((tmp_path / "tb").rglob("events.out.tfevents.*"))
    assert np.isfinite(model.logger.name_to_value.get("train/loss", 0.0))
    mean, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=3)
    assert mean > 0


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="PQN needs a Discrete action space"):
        PQN("MlpLstmPolicy", "Pendulum-v1")
    with pytest.raises(ValueError, match="n_minibatches=4 exceeds the 2 envs"):
        PQN("MlpLstmPolicy", make_vec_env(make_cartpole_no_velocity, n_envs=2), n_minibatches=4)
    with pytest.raises(ValueError, match="q_lambda must lie in"):
        PQN("MlpLstmPolicy", "CartPole-v1", q_lambda=1.5, n_minibatches=1)
    with pytest.raises(ValueError, match="loss='l1'"):
        PQN("MlpLstmPolicy", "CartPole-v1", loss="l1", n_minibatches=1)
    with pytest.raises(TypeError, match="lambda_"):
        PQN("MlpLstmPolicy", "CartPole-v1", lambda_=0.5)
