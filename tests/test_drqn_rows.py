"""The ``row_mlp`` option: a 2-d Box key encoded row by row with one shared MLP, pooled over rows."""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_drqn.policies import RecurrentDuelingQNetwork

SPACE = spaces.Dict(
    {
        "rows": spaces.Box(-1.0, 1.0, (6, 3), np.float32),
        "flat": spaces.Box(-1.0, 1.0, (4,), np.float32),
    }
)
ARCH = {"row_mlp": {"rows": [8]}, "branches": {"rows": [16], "flat": [8]}, "lstm_hidden": 8}


def _obs(rows: th.Tensor) -> dict[str, th.Tensor]:
    return {"rows": rows, "flat": th.ones(*rows.shape[:2], 4)}


def test_row_pooling_ignores_row_order_and_sees_row_content():
    th.manual_seed(0)
    net = RecurrentDuelingQNetwork(SPACE, 3, ARCH).eval()
    rows = th.rand(2, 5, 6, 3)  # (seq, batch, rows, features)
    q, _ = net(_obs(rows))
    q_shuffled, _ = net(_obs(rows[:, :, th.randperm(6)]))
    assert th.allclose(q, q_shuffled, atol=1e-6)
    changed = rows.clone()
    changed[:, :, 0] += 0.5
    q_changed, _ = net(_obs(changed))
    assert not th.allclose(q, q_changed, atol=1e-4)


def test_row_pooling_shares_one_mlp_across_rows():
    net = RecurrentDuelingQNetwork(SPACE, 3, ARCH)
    row_params = sum(p.numel() for p in net.row_pools["rows"].parameters())
    assert row_params == 3 * 8 + 8  # one Linear(3, 8), whatever the number of rows
    assert net.branches["rows"][0].in_features == 2 * 8  # max and mean of the row codes


def test_row_mlp_on_a_flat_key_is_refused():
    with pytest.raises(ValueError, match="row_mlp.*'flat'"):
        RecurrentDuelingQNetwork(SPACE, 3, {"row_mlp": {"flat": [8]}})
