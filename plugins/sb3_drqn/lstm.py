"""An ``nn.LSTM`` run over sequences whose state is reset inside them (PQN's rollouts hold many episodes), in one
pass per layer with a hand-written backward.

Cutting the sequences wherever some env starts an episode, as one would with ``nn.LSTM``, means a call per step
in a batch of many envs; here the input projections of all steps (and, in the backward pass, the weight
gradients) are each one large matrix product, and only the recurrent product and the gate arithmetic run step by
step. The gates are PyTorch's (i, f, g, o), so the same parameters serve ``nn.LSTM``.
"""

from __future__ import annotations

import torch as th
from torch import nn
from torch.nn import functional as F


class _LayerWithResets(th.autograd.Function):
    """One LSTM layer over ``(T, B, in)``; before step t the state is multiplied by ``keep[t]`` (0: reset)."""

    @staticmethod
    def forward(ctx, x, h, c, keep, w_ih, w_hh, b_ih, b_hh):
        steps, hidden = x.shape[0], h.shape[-1]
        gates = F.linear(x, w_ih, b_ih + b_hh)  # (T, B, 4H): every step's input projection at once
        cells, tanh_cells, outputs = (x.new_empty(steps, *h.shape) for _ in range(3))
        kept_h, kept_c = x.new_empty(steps, *h.shape), x.new_empty(steps, *h.shape)
        for t in range(steps):
            th.mul(h, keep[t], out=kept_h[t])
            th.mul(c, keep[t], out=kept_c[t])
            g = gates[t]
            g.addmm_(kept_h[t], w_hh.t())
            g[:, : 2 * hidden].sigmoid_()
            g[:, 2 * hidden : 3 * hidden].tanh_()
            g[:, 3 * hidden :].sigmoid_()
            c = th.addcmul(
                g[:, hidden : 2 * hidden] * kept_c[t], g[:, :hidden], g[:, 2 * hidden : 3 * hidden], out=cells[t]
            )
            h = th.mul(g[:, 3 * hidden :], th.tanh(c, out=tanh_cells[t]), out=outputs[t])
        ctx.save_for_backward(x, keep, w_ih, w_hh, gates, tanh_cells, kept_h, kept_c)  # gates: activated
        return outputs, h.clone(), c.clone()

    @staticmethod
    def backward(ctx, d_outputs, d_h, d_c):
        x, keep, w_ih, w_hh, gates, tanh_cells, kept_h, kept_c = ctx.saved_tensors
        steps, hidden = x.shape[0], w_hh.shape[1]
        d_gates = th.empty_like(gates)
        d_h, d_c = d_h.clone(), d_c.clone()  # of the final state; zeros when unused
        for t in reversed(range(steps)):
            i, f, g, o = gates[t].split(hidden, dim=-1)
            tanh_c = tanh_cells[t]
            d_h += d_outputs[t]
            d_c += d_h * o * (1 - tanh_c * tanh_c)
            d_i, d_f, d_g, d_o = d_gates[t].split(hidden, dim=-1)
            th.mul(d_c * g, i * (1 - i), out=d_i)
            th.mul(d_c * kept_c[t], f * (1 - f), out=d_f)
            th.mul(d_c * i, 1 - g * g, out=d_g)
            th.mul(d_h * tanh_c, o * (1 - o), out=d_o)
            d_h = (d_gates[t] @ w_hh) * keep[t]
            d_c = d_c * f * keep[t]
        flat = d_gates.reshape(-1, d_gates.shape[-1])
        d_x = (flat @ w_ih).reshape(x.shape) if ctx.needs_input_grad[0] else None
        d_w_ih = flat.t() @ x.reshape(-1, x.shape[-1])
        d_w_hh = flat.t() @ kept_h.reshape(-1, hidden)
        d_b = flat.sum(dim=0)
        return d_x, d_h, d_c, None, d_w_ih, d_w_hh, d_b, d_b


def lstm_with_resets(
    lstm: nn.LSTM, x: th.Tensor, states: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor
) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
    """``lstm`` over ``x`` ``(T, B, in)`` from ``states`` (each ``(layers, B, H)``), the state of a sequence
    reset to zeros before every step where its ``episode_starts`` ``(T, B)`` is 1.

    Returns the outputs ``(T, B, H)`` and the final ``(h, c)``, as ``nn.LSTM`` does.
    """
    if lstm.bidirectional or lstm.proj_size or not lstm.bias or lstm.batch_first:
        raise ValueError("lstm_with_resets takes a one-way, time-major nn.LSTM with biases and no projection.")
    keep = (1.0 - episode_starts).reshape(*episode_starts.shape, 1).to(x.dtype)
    finals_h, finals_c = [], []
    for layer in range(lstm.num_layers):
        if layer > 0 and lstm.dropout > 0 and lstm.training:
            x = F.dropout(x, lstm.dropout)
        weights = [getattr(lstm, f"{name}_l{layer}") for name in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")]
        x, h, c = _LayerWithResets.apply(x, states[0][layer], states[1][layer], keep, *weights)
        finals_h.append(h)
        finals_c.append(c)
    return x, (th.stack(finals_h), th.stack(finals_c))
