"""sb3_drqn.lstm: an nn.LSTM reset inside its sequences in one pass, against nn.LSTM cut at every reset."""

import pytest
import torch as th
from sb3_drqn.lstm import lstm_with_resets
from sb3_drqn.policies import reset_states


def cut_at_resets(lstm, x, states, starts):
    """nn.LSTM one step at a time, the state reset before each step where an episode starts."""
    outputs = []
    for t in range(x.shape[0]):
        states = reset_states(states, starts[t])
        out, states = lstm(x[t : t + 1], states)
        outputs.append(out)
    return th.cat(outputs), states


@pytest.mark.parametrize("layers", [1, 2])
def test_outputs_final_state_and_gradients_are_those_of_lstm_cut_at_every_reset(layers):
    gen = th.Generator().manual_seed(0)
    lstm = th.nn.LSTM(4, 3, num_layers=layers).double()
    x = th.randn(7, 5, 4, dtype=th.double, generator=gen, requires_grad=True)
    states = tuple(th.randn(layers, 5, 3, dtype=th.double, generator=gen, requires_grad=True) for _ in range(2))
    starts = (th.rand(7, 5, generator=gen) < 0.3).double()
    assert starts.sum() > 0 and starts.sum(dim=1).min() < 5  # resets in some sequences only
    weight = th.randn(7, 5, 3, dtype=th.double, generator=gen)
    results = []
    for run in (cut_at_resets, lstm_with_resets):
        out, (h, c) = run(lstm, x, states, starts)
        loss = (out * weight).sum() + h.sum() + 2 * c.sum()
        results.append((out, h, c, th.autograd.grad(loss, [x, *states, *lstm.parameters()])))
    (out, h, c, grads), (out2, h2, c2, grads2) = results
    th.testing.assert_close(out2, out)
    th.testing.assert_close(h2, h)
    th.testing.assert_close(c2, c)
    for grad, grad2 in zip(grads, grads2, strict=True):
        th.testing.assert_close(grad2, grad)


def test_unsupported_lstms_are_refused():
    with pytest.raises(ValueError, match="one-way, time-major"):
        lstm_with_resets(th.nn.LSTM(2, 2, bidirectional=True), th.zeros(1, 1, 2), (th.zeros(2, 1, 2),) * 2,
                         th.zeros(1, 1))  # fmt: skip
