"""The fast PQN learner computes what the reference learner (the implementation before it was made fast) computes:
with one seed, the same acting Q-values, losses and weights, up to float rounding."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_drqn import PQN
from sb3_drqn.reference import ReferencePQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

th.set_num_threads(1)

ROWS, WIDTH, ACTIONS = 12, 6, 3
NET = dict(branches={"row": [8], "x": [8]}, pre_lstm=[16], lstm_hidden=16, value=[16], advantage=[16])


class ChainEnv(gym.Env):
    """``row`` indexes a table (a lookup key), ``x`` is a plain input, ``allowed`` masks action 2 on odd rows.
    Action 0 pays 1 on even rows, action 1 on odd ones; action 2 ends the episode; episodes last 2 to 6 steps,
    some cut by truncation, so that episodes start at different steps in different envs."""

    action_space = spaces.Discrete(ACTIONS)
    observation_space = spaces.Dict(
        {
            "row": spaces.Box(0, ROWS - 1, (1,), np.int64),
            "x": spaces.Box(-1.0, 1.0, (2,), np.float32),
            "allowed": spaces.Box(0, 1, (ACTIONS,), np.float32),
        }
    )

    def _obs(self):
        self.row = int(self.np_random.integers(ROWS))
        allowed = np.array([1, 1, self.row % 2 == 0], np.float32)
        x = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        return {"row": np.array([self.row]), "x": x, "allowed": allowed}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.length = 0, int(self.np_random.integers(2, 7))
        return self._obs(), {}

    def step(self, action):
        reward = float(int(action) == self.row % 2)
        self.t += 1
        terminated = int(action) == 2
        return self._obs(), reward, terminated, not terminated and self.t == self.length, {}


class Record(BaseCallback):
    """Each rollout's acting Q-values and the previous update's mean loss."""

    def __init__(self):
        super().__init__()
        self.values, self.losses = [], []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        self.values.append(self.model.rollout.values.clone())
        self.losses.append(self.model.logger.name_to_value.get("train/loss"))


@pytest.fixture
def table_file(tmp_path):
    table = np.random.default_rng(0).standard_normal((ROWS, WIDTH)).astype(np.float16)
    np.save(tmp_path / "rows.npy", table)
    return str(tmp_path / "rows.npy")


def trained(cls, table: str, **net):
    env = make_vec_env(ChainEnv, n_envs=6, seed=3)
    policy_kwargs = dict(
        net_arch=NET,
        layer_norm=True,
        lookup_tables={"row": table},
        action_mask_key="allowed",
        input_dropout={"row": 0.3, "x": 0.2},
        **net,
    )
    model = cls("MultiInputLstmPolicy", env, n_steps=8, n_epochs=2, n_minibatches=2, learning_rate=1e-3,
                exploration_steps=200, policy_kwargs=policy_kwargs, seed=0, device="cpu")  # fmt: skip
    record = Record()
    model.learn(6 * 8 * 5, callback=record)
    return model, record


@pytest.mark.parametrize("noise", [None, {"row": 0.1}], ids=["dropout", "noise"])
def test_same_q_values_losses_and_weights_as_the_reference(table_file, noise):
    model, record = trained(PQN, table_file, input_noise=noise)
    reference, expected = trained(ReferencePQN, table_file, input_noise=noise)
    assert type(reference.policy.q_net).__name__ == "ReferenceQNetwork"
    assert len(record.values) == len(expected.values) == 5
    for values, reference_values in zip(record.values, expected.values, strict=True):
        th.testing.assert_close(values, reference_values, rtol=1e-4, atol=1e-5)
    assert None not in record.losses[1:]
    np.testing.assert_allclose(record.losses[1:], expected.losses[1:], rtol=1e-4)
    for (name, weight), reference_weight in zip(
        model.policy.q_net.state_dict().items(), reference.policy.q_net.state_dict().values(), strict=True
    ):
        th.testing.assert_close(weight, reference_weight, rtol=1e-4, atol=1e-5, msg=name)
    assert not th.equal(model.policy.q_net.branches["row"][0].weight, initial_weight(table_file))


def initial_weight(table: str) -> th.Tensor:
    """The first layer of the row branch before any update (to check that training moved it)."""
    model = PQN("MultiInputLstmPolicy", make_vec_env(ChainEnv, n_envs=6, seed=3), n_steps=8,
                policy_kwargs=dict(net_arch=NET, layer_norm=True, lookup_tables={"row": table},
                                   action_mask_key="allowed"), seed=0, device="cpu")  # fmt: skip
    return model.policy.q_net.branches["row"][0].weight.detach()
