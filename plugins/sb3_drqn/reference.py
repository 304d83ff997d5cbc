"""The learner as it was before it was made fast (issue 31), kept only as the reference of ``avos bench learn
--reference`` (speed) and of the equivalence test (same Q-values and losses); training uses :class:`~sb3_drqn.PQN`.

They are subclasses: the rules are the fast learner's own, and what differs is how a step is computed. Every
gathered table row goes through a lookup key's first Linear layer (not each distinct row once), and the LSTM runs
once per stretch of steps between two episode starts of any env in the batch.
"""

from __future__ import annotations

from typing import ClassVar

import torch as th
from stable_baselines3.common.policies import BasePolicy

from sb3_drqn.policies import LSTMStates, RecurrentDuelingQNetwork, RecurrentDuelingQPolicy, reset_states
from sb3_drqn.pqn import PQN


class ReferenceQNetwork(RecurrentDuelingQNetwork):
    """:class:`RecurrentDuelingQNetwork` computed the earlier way (the same function, up to rounding)."""

    def _flat_inputs(self, obs: dict[str, th.Tensor], lead: tuple[int, ...]) -> dict[str, th.Tensor]:
        parts = super()._flat_inputs(obs, lead)
        return {key: self.lookup.gather(key, x) if key in self.lookup_keys else x for key, x in parts.items()}

    def _branch(self, key: str, x: th.Tensor) -> th.Tensor:
        x = self._regularise(key, x)
        return self.branches[key](self.row_pools[key](x) if key in self.row_pools else x)

    def _recur(
        self, x: th.Tensor, lstm_states: LSTMStates | None, episode_starts: th.Tensor | None
    ) -> tuple[th.Tensor, LSTMStates]:
        if episode_starts is None:
            return self.lstm(x, lstm_states)
        if lstm_states is None:
            zeros = x.new_zeros(self.lstm.num_layers, x.shape[1], self.lstm.hidden_size)
            lstm_states = (zeros, zeros.clone())
        cuts = th.nonzero(episode_starts.detach().reshape(x.shape[0], -1).any(dim=1)).flatten().tolist()
        bounds = sorted({0, *cuts, x.shape[0]})
        outputs = []
        for begin, end in zip(bounds[:-1], bounds[1:], strict=False):
            if begin in cuts:
                lstm_states = reset_states(lstm_states, episode_starts[begin])
            out, lstm_states = self.lstm(x[begin:end], lstm_states)
            outputs.append(out)
        return th.cat(outputs), lstm_states


class ReferencePolicy(RecurrentDuelingQPolicy):
    """:class:`RecurrentDuelingQPolicy` holding :class:`ReferenceQNetwork` s."""

    network_class = ReferenceQNetwork


class ReferencePQN(PQN):
    """:class:`PQN` with :class:`ReferencePolicy`."""

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpLstmPolicy": ReferencePolicy,
        "MultiInputLstmPolicy": ReferencePolicy,
    }
