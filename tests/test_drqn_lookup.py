"""sb3_drqn's ``lookup_tables`` option: index observations gathered from a memory-mapped table, never saved."""

import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_drqn import DRQN
from sb3_drqn.policies import RecurrentDuelingQNetwork

from tests.test_drqn import assert_same_greedy_rollout

th.set_num_threads(1)

ROWS, WIDTH = 10, 3
NET = dict(net_arch=dict(branches={"row": [8]}, pre_lstm=[16], lstm_hidden=16, value=[16], advantage=[16]))


class RowEnv(gym.Env):
    """``row`` is an index into a table of ROWS rows (``full=True``: the row itself); ``x`` is a plain input.
    Action 1 pays 1 when the row number is even, action 0 when it is odd; five steps an episode."""

    action_space = spaces.Discrete(2)

    def __init__(self, table: np.ndarray | None = None):
        self.table = table
        row = spaces.Box(0, ROWS - 1, (1,), np.int64) if table is None else spaces.Box(-9, 9, (WIDTH,), np.float32)
        self.observation_space = spaces.Dict({"row": row, "x": spaces.Box(-1.0, 1.0, (2,), np.float32)})

    def _obs(self):
        self.row = int(self.np_random.integers(ROWS))
        row = np.array([self.row]) if self.table is None else self.table[self.row].astype(np.float32)
        return {"row": row, "x": self.np_random.uniform(-1, 1, 2).astype(np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        reward = float(int(action) == (self.row % 2 == 0))
        self.t += 1
        return self._obs(), reward, self.t == 5, False, {}


@pytest.fixture
def table_file(tmp_path):
    table = np.random.default_rng(0).standard_normal((ROWS, WIDTH)).astype(np.float16)
    np.save(tmp_path / "rows.npy", table)
    return tmp_path / "rows.npy", table


def drqn(env, path, **kwargs):
    policy_kwargs = dict(NET, lookup_tables={"row": str(path)})
    return DRQN("MultiInputLstmPolicy", env, policy_kwargs=policy_kwargs, min_episodes=2, batch_size=4,
                max_len=5, train_freq=5, seed=0, device="cpu", **kwargs)  # fmt: skip


def test_the_branch_gets_the_table_row(table_file):
    path, table = table_file
    model = drqn(RowEnv(), path)
    full = RecurrentDuelingQNetwork(RowEnv(table).observation_space, 2, NET["net_arch"])
    full.load_state_dict(model.policy.q_net.state_dict())  # same weights: the table is no parameter
    index = th.tensor([[[3], [7]], [[0], [9]]])  # (seq 2, batch 2, 1)
    x = th.rand(2, 2, 2)
    q_index, _ = model.policy.q_net({"row": index, "x": x})
    q_full, _ = full({"row": th.from_numpy(table.astype(np.float32))[index[..., 0]], "x": x})
    th.testing.assert_close(q_index, q_full)
    assert model.policy.q_net.lookup is model.policy.q_net_target.lookup  # one table for both networks


def test_save_keeps_only_the_path_and_load_predicts_the_same(table_file, tmp_path):
    path, _ = table_file
    env = RowEnv()
    model = drqn(env, path)
    model.learn(100)
    assert model._n_updates > 0
    model.save(tmp_path / "model.zip")
    with zipfile.ZipFile(tmp_path / "model.zip") as archive:
        weights = th.load(archive.open("policy.pth"), weights_only=True)
    assert "q_net.branches.row.0.weight" in weights and not [key for key in weights if "lookup" in key]
    loaded = DRQN.load(tmp_path / "model.zip", env=env, device="cpu")
    assert loaded.policy_kwargs["lookup_tables"] == {"row": str(path)}
    assert_same_greedy_rollout(model, loaded, env, seed=3, steps=8)


def test_a_table_replaced_on_disk_is_what_a_loaded_model_reads(table_file, tmp_path):
    path, table = table_file
    model = drqn(RowEnv(), path)
    model.save(tmp_path / "model.zip")
    np.save(path, -table)
    loaded = DRQN.load(tmp_path / "model.zip", device="cpu")
    th.testing.assert_close(loaded.policy.q_net.lookup.table("row"), th.from_numpy(-table))


@pytest.mark.parametrize(
    ("lookup", "message"),
    [
        ({"nothing": "ROWS"}, "not a network input"),
        ({"x": "ROWS"}, "Box of shape (1,)"),
        ({"row": "SHORT"}, "do not fit the table's 4 rows"),
        ({"row": "MISSING"}, "cannot read"),
    ],
)
def test_bad_tables_are_refused(table_file, tmp_path, lookup, message):
    path, table = table_file
    np.save(tmp_path / "short.npy", table[:4])
    files = {"ROWS": str(path), "SHORT": str(tmp_path / "short.npy"), "MISSING": str(tmp_path / "no.npy")}
    kwargs = dict(NET, lookup_tables={key: files[name] for key, name in lookup.items()})
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        DRQN("MultiInputLstmPolicy", RowEnv(), policy_kwargs=kwargs, device="cpu")
