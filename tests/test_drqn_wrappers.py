"""VecPreviousAction: the previous action as an input, and DRQN on the wrapped env."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from sb3_drqn import DRQN, PREVIOUS_ACTION_KEY, VecPreviousAction
from stable_baselines3.common.vec_env import DummyVecEnv

torch.set_num_threads(1)


def cartpoles(n):
    envs = DummyVecEnv([lambda: gym.make("CartPole-v1") for _ in range(n)])
    envs.seed(0)
    return envs


def test_each_observation_carries_the_action_that_led_to_it():
    inner = cartpoles(3)
    env = VecPreviousAction(inner)
    assert set(env.observation_space.spaces) == {"obs", PREVIOUS_ACTION_KEY}
    obs = env.reset()
    assert obs[PREVIOUS_ACTION_KEY].shape == (3, 2) and not obs[PREVIOUS_ACTION_KEY].any()
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(200):
        actions = rng.integers(2, size=3)
        obs, _, dones, infos = env.step(actions)
        for i in range(3):
            expected = np.eye(2, dtype=np.float32)[actions[i]]
            if dones[i]:
                ended += 1
                final = infos[i]["terminal_observation"]
                assert np.array_equal(final[PREVIOUS_ACTION_KEY], expected)
                assert final["obs"].shape == (4,)
                assert not obs[PREVIOUS_ACTION_KEY][i].any()  # a new episode starts with no previous action
            else:
                assert np.array_equal(obs[PREVIOUS_ACTION_KEY][i], expected)
    assert ended > 3


def test_wrapping_twice_or_a_continuous_action_space_is_refused():
    env = VecPreviousAction(cartpoles(1))
    with pytest.raises(ValueError, match="already has a key 'previous_action'"):
        VecPreviousAction(env)
    with pytest.raises(ValueError, match="Discrete action space"):
        VecPreviousAction(DummyVecEnv([lambda: gym.make("Pendulum-v1")]))


def test_drqn_trains_and_predicts_on_the_wrapped_env(tmp_path):
    env = VecPreviousAction(cartpoles(2))
    net = dict(pre_lstm=[16], lstm_hidden=16, value=[16], advantage=[16])
    model = DRQN("MultiInputLstmPolicy", env, policy_kwargs=dict(net_arch=net), train_freq=4, seed=0, device="cpu")
    model.learn(400)
    assert model.replay_buffer.sizes()[0] > 0
    stored = model.replay_buffer.memories[0][0]
    # the stored episode's previous actions are its actions shifted by one step, zeros first
    shifted = stored.observations[PREVIOUS_ACTION_KEY][1:].argmax(axis=1)
    assert not stored.observations[PREVIOUS_ACTION_KEY][0].any() and np.array_equal(shifted, stored.actions)
    model.save(tmp_path / "m.zip")
    loaded = DRQN.load(tmp_path / "m.zip", device="cpu")
    obs = env.reset()
    a, state = model.predict(obs, None, np.ones(2, bool), deterministic=True)
    b, state_b = loaded.predict(obs, None, np.ones(2, bool), deterministic=True)
    assert np.array_equal(a, b) and np.allclose(state[0], state_b[0])
