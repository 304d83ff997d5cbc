"""Where a learner's iteration goes: wall and CPU time per named section, and the floating-point work it does
(``avos bench learn --profile`` and ``--flops``)."""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

import torch as th
from torch.utils.flop_counter import FlopCounterMode


class SectionTimes:
    """Accumulated wall and process-CPU seconds per section name, in the order the sections first ran."""

    def __init__(self) -> None:
        self.wall: dict[str, float] = defaultdict(float)
        self.cpu: dict[str, float] = defaultdict(float)

    @contextmanager
    def section(self, name: str) -> Iterator[None]:
        """Time the ``with`` block under ``name`` (nested sections count in both)."""
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.wall[name] += time.perf_counter() - wall
            self.cpu[name] += time.process_time() - cpu


def _lstm_layer_flops(input_shape, w_ih, w_hh, *args, **kwargs) -> int:
    """One LSTM layer on CPU (``aten.mkldnn_rnn_layer``): the input and recurrent products of every step."""
    return 2 * math.prod(input_shape[:-1]) * (math.prod(w_ih) + math.prod(w_hh))


def _lstm_layer_backward_flops(input_shape, w_ih, w_hh, *args, **kwargs) -> int:
    """Its backward pass: the gradients of the inputs and state, and of both weights (twice the forward's)."""
    return 2 * _lstm_layer_flops(input_shape, w_ih, w_hh)


def flop_counter() -> FlopCounterMode:
    """torch's :class:`~torch.utils.flop_counter.FlopCounterMode` (matrix products and convolutions, forward and
    backward), taught the CPU kernel of ``nn.LSTM``, which it does not count by itself."""
    aten = th.ops.aten
    return FlopCounterMode(
        display=False,
        custom_mapping={
            aten.mkldnn_rnn_layer: _lstm_layer_flops,
            aten.mkldnn_rnn_layer_backward: _lstm_layer_backward_flops,
        },
    )


def matmul_peak(sizes: tuple[int, ...] = (256, 512, 1024), seconds: float = 1.0) -> float:
    """FLOP/s of the fastest float32 square matrix product of ``sizes``, on torch's current threads: what the
    learner's products could reach at best on this machine."""
    best = 0.0
    for n in sizes:
        a, b = th.randn(n, n), th.randn(n, n)
        a @ b  # warm-up
        count, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            a @ b
            count += 1
        best = max(best, 2 * n**3 * count / elapsed)
    return best
