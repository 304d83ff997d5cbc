"""Recurrent dueling Q-network and the SB3 policy that holds it (with a target copy for DRQN).

Data path of one step (``net_arch`` keys in brackets)::

    obs[key] ──(input noise, source dropout: training only)──(row MLP + pooling [row_mlp])── branch MLP [branches]
      └─ concat of all branches ── MLP [pre_lstm] ── LSTM [lstm_hidden × lstm_layers]
           ├─ MLP [value] ── Linear → V
           └─ MLP [advantage] ─┬─ Linear → A            Q = V + A − mean(A)
                               └─ (obs[advantage_extra_key] concatenated here, if set; a list: each key)

``row_mlp={key: [sizes]}`` treats a 2-d Box key as a set of rows (DeepSets style): one MLP, shared by all
rows, encodes each row, and the branch gets the max and the mean over rows of those codes. A feature that means
the same in every row (say a flag and a score) is then learned once instead of once per row.

``layer_norm=True`` puts a LayerNorm after every hidden Linear layer (before its activation), as PQN does to learn
without a target network. ``forward(obs, states, episode_starts)`` runs sequences that hold several episodes,
resetting the LSTM state to zeros where one starts (PQN's rollouts); without ``episode_starts`` a sequence is one
episode (DRQN's replay).

With ``auxiliary_key`` set, ``obs[auxiliary_key]`` holds per-step targets, never an input: a linear head predicts
them from the LSTM output (:meth:`RecurrentDuelingQNetwork.q_and_auxiliary`), and a learner adds that prediction's
error to its loss (PQN's ``auxiliary_coef``), so that the recurrent state learns what the targets say (UNREAL-style
auxiliary tasks). The Q-values do not depend on the key, so it may hold anything (zeros) when acting.

``post_lstm`` is an MLP shared by both streams, between the LSTM and the stream MLPs. The paper's "FC 2048
split 1024/1024 into the two streams" is the same function as ``post_lstm=[], value=[1024], advantage=[1024]``
(two 1024-unit layers on the same input), which is how it is written here.

With ``action_mask_key`` set, ``obs[action_mask_key]`` (1 = allowed) sets the Q-value of every forbidden
action to −inf: greedy actions, random ε actions and the max in the TD target never pick a forbidden action.

With ``lookup_tables={key: "rows.npy"}``, ``obs[key]`` is a row number (a Box of shape (1,)) into that file's
2-d array, and the key's branch gets the row itself: an env can emit indices into large embedding tables
instead of copying the embeddings every step. The tables are memory-mapped, held as non-trainable buffers
(moved to the policy's device, shared by the online and target networks) and never saved with the model: a
saved model keeps only the paths, in its ``policy_kwargs``, and reads the files again when loaded.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_flattened_obs_dim, preprocess_obs
from stable_baselines3.common.type_aliases import Schedule
from torch import nn
from torch.nn import functional as F

from sb3_drqn.lstm import lstm_with_resets

#: The key under which a non-Dict observation appears in per-key settings (branches, noise, dropout).
SINGLE_KEY = "obs"

#: Layer sizes used where ``net_arch`` leaves a key out.
DEFAULT_NET_ARCH: dict[str, Any] = {
    "branches": [],
    "row_mlp": {},
    "pre_lstm": [64],
    "lstm_hidden": 64,
    "lstm_layers": 1,
    "post_lstm": [],
    "value": [64],
    "advantage": [64],
}

LSTMStates = tuple[th.Tensor, th.Tensor]
_LEAF_SPACES = (spaces.Box, spaces.Discrete, spaces.MultiDiscrete, spaces.MultiBinary)


def reset_states(lstm_states: LSTMStates, episode_starts: th.Tensor) -> LSTMStates:
    """``(h, c)`` of ``n_envs`` environments with zeros where ``episode_starts`` (float, 1 = new episode) is set."""
    keep = (1.0 - episode_starts).view(1, -1, 1)
    return lstm_states[0] * keep, lstm_states[1] * keep


def epsilon_greedy(q_values: th.Tensor, exploration_rate: float) -> th.Tensor:
    """Greedy actions of ``(n_envs, n_actions)`` Q-values, each replaced with probability ``exploration_rate`` by
    an action drawn uniformly from the allowed ones (those whose Q-value is finite)."""
    actions = q_values.argmax(dim=-1)
    if exploration_rate > 0:
        random_actions = th.multinomial(th.isfinite(q_values).float(), 1).squeeze(-1)
        explore = th.rand(actions.shape, device=actions.device) < exploration_rate
        actions = th.where(explore, random_actions, actions)
    return actions


def masked_max(q_values: th.Tensor) -> th.Tensor:
    """The max over the last axis of Q-values with forbidden actions at −inf; 0 where every action is forbidden
    (such a state has no value)."""
    best = q_values.max(dim=-1).values
    return th.where(th.isfinite(best), best, th.zeros_like(best))


def check_observation_space(observation_space: spaces.Space, algorithm: str = "DRQN") -> None:
    """Refuse an observation space the Q-network cannot encode.

    Parameters
    ----------
    observation_space
        Box, Discrete, MultiDiscrete, MultiBinary, or a flat Dict of those.
    algorithm
        The algorithm named in the message.

    Raises
    ------
    ValueError
        Naming the space (and the key, inside a Dict) that is not supported.
    """
    if isinstance(observation_space, spaces.Dict):
        for key, sub in observation_space.spaces.items():
            if not isinstance(sub, _LEAF_SPACES):
                raise ValueError(
                    f"{algorithm} cannot handle the observation space {observation_space}: key {key!r} is {sub}; "
                    "use Box, Discrete, MultiDiscrete or MultiBinary values in a flat Dict."
                )
    elif not isinstance(observation_space, _LEAF_SPACES):
        raise ValueError(
            f"{algorithm} cannot handle the observation space {observation_space}; use Box, Discrete, "
            "MultiDiscrete, MultiBinary or a flat Dict of those."
        )


def as_dict(obs: Any) -> dict[str, Any]:
    """View an observation (tensor, array or dict) as a dict of named parts."""
    return obs if isinstance(obs, dict) else {SINGLE_KEY: obs}


def _mlp(
    in_dim: int, sizes: list[int], activation_fn: type[nn.Module], layer_norm: bool = False
) -> tuple[nn.Sequential, int]:
    """Linear layers of ``sizes``, each followed by a LayerNorm (if asked) and the activation."""
    layers: list[nn.Module] = []
    for size in sizes:
        layers += [nn.Linear(in_dim, size), *([nn.LayerNorm(size)] if layer_norm else []), activation_fn()]
        in_dim = size
    return nn.Sequential(*layers), in_dim


class LookupTables(nn.Module):
    """Non-trainable row tables, one per observation key, memory-mapped from ``.npy`` files (not saved).

    Parameters
    ----------
    paths
        Observation key → path of a ``.npy`` file holding a 2-d array (rows × width) of a float dtype.
    """

    def __init__(self, paths: dict[str, str]):
        super().__init__()
        self.paths = {key: str(path) for key, path in paths.items()}
        for key, path in self.paths.items():
            try:
                rows = np.load(path, mmap_mode="c")  # copy-on-write: a writable view torch accepts, paged lazily
            except (OSError, ValueError) as exc:
                raise ValueError(f"lookup_tables[{key!r}]: cannot read {path} as a .npy array ({exc}).") from None
            if rows.ndim != 2 or not np.issubdtype(rows.dtype, np.floating):
                raise ValueError(f"lookup_tables[{key!r}]: {path} holds {rows.dtype} {rows.shape}, not 2-d floats.")
            self.register_buffer(key, th.from_numpy(rows), persistent=False)

    def table(self, key: str) -> th.Tensor:
        return self.get_buffer(key)

    def gather(self, key: str, index: th.Tensor) -> th.Tensor:
        """Float32 rows ``(*index.shape[:-1], width)`` of the table of ``key`` at ``index`` (last dim 1)."""
        table = self.table(key)
        rows = th.index_select(table, 0, index.reshape(-1).to(device=table.device, dtype=th.long))
        return rows.float().reshape(*index.shape[:-1], table.shape[1])


class RowPool(nn.Module):
    """One MLP applied to every row of a ``(..., rows, features)`` input, then max and mean over the rows."""

    def __init__(
        self, rows: int, features: int, sizes: list[int], activation_fn: type[nn.Module], layer_norm: bool = False
    ):
        super().__init__()
        self.rows, self.features = rows, features
        self.mlp, width = _mlp(features, sizes, activation_fn, layer_norm)
        self.out_dim = 2 * width

    def forward(self, x: th.Tensor) -> th.Tensor:
        codes = self.mlp(x.reshape(*x.shape[:-1], self.rows, self.features))
        return th.cat([codes.max(dim=-2).values, codes.mean(dim=-2)], dim=-1)


def _per_key(name: str, value: Any, keys: list[str], default: Any) -> dict[str, Any]:
    """Expand a setting given once for all keys, or per key, into a dict over ``keys``."""
    if not isinstance(value, dict):
        return {key: default if value is None else value for key in keys}
    unknown = sorted(set(value) - set(keys))
    if unknown:
        raise ValueError(f"{name} names observation keys {unknown} that are not network inputs {keys}.")
    return {key: value.get(key, default) for key in keys}


class RecurrentDuelingQNetwork(nn.Module):
    """Per-key input branches → FC → LSTM → FC → dueling head (see the module docstring).

    Parameters
    ----------
    observation_space
        The (possibly Dict) observation space.
    n_actions
        Number of discrete actions.
    net_arch
        Layer sizes; keys as in :data:`DEFAULT_NET_ARCH`. ``branches`` is one list for every key or a dict
        ``{key: [sizes]}`` (keys left out are only flattened).
    activation_fn
        Activation after every hidden layer.
    action_mask_key, advantage_extra_key
        Dict keys used as the action mask and as the extra advantage input (a key or a list of keys, concatenated
        in that order); they are not branch inputs.
    input_noise
        σ of the multiplicative Gaussian noise x·(1 + N(0, σ)), one float for every key or ``{key: σ}``.
    input_dropout
        Probability of zeroing a key's whole input (one draw per sample and step), one float or ``{key: p}``;
        kept inputs are scaled by 1/(1 − p) as in ordinary dropout.
    normalize_images
        Divide image observations by 255.
    lookup
        Tables whose keys' observations are row numbers; the branch of such a key gets the row.
    layer_norm
        A LayerNorm after every hidden layer of every MLP, before its activation (PQN's stabiliser).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        n_actions: int,
        net_arch: dict[str, Any] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        action_mask_key: str | None = None,
        advantage_extra_key: str | list[str] | None = None,
        input_noise: float | dict[str, float] | None = None,
        input_dropout: float | dict[str, float] | None = None,
        normalize_images: bool = True,
        lookup: LookupTables | None = None,
        layer_norm: bool = False,
        auxiliary_key: str | None = None,
    ):
        super().__init__()
        check_observation_space(observation_space)
        arch = dict(DEFAULT_NET_ARCH)
        unknown = sorted(set(net_arch or {}) - set(arch))
        if unknown:
            raise ValueError(f"net_arch keys {unknown} are unknown; use some of {sorted(arch)}.")
        arch.update(net_arch or {})
        self.observation_space = observation_space
        self.n_actions = n_actions
        self.normalize_images = normalize_images
        self.action_mask_key = action_mask_key
        extra_keys = [advantage_extra_key] if isinstance(advantage_extra_key, str) else list(advantage_extra_key or [])
        self.advantage_extra_keys = extra_keys

        subspaces = as_dict(
            observation_space.spaces if isinstance(observation_space, spaces.Dict) else observation_space
        )
        self.auxiliary_key = auxiliary_key
        roles = [("action_mask_key", action_mask_key), ("auxiliary_key", auxiliary_key)]
        roles += [("advantage_extra_key", key) for key in extra_keys]
        for role, key in roles:
            if key is not None and (not isinstance(observation_space, spaces.Dict) or key not in subspaces):
                raise ValueError(f"{role}={key!r} is not a key of the Dict observation space {observation_space}.")
        if action_mask_key is not None and get_flattened_obs_dim(subspaces[action_mask_key]) != n_actions:
            raise ValueError(f"action_mask_key {action_mask_key!r} must hold one entry per action ({n_actions}).")
        self.input_keys = [key for key in subspaces if key not in (action_mask_key, auxiliary_key, *extra_keys)]
        if not self.input_keys:
            raise ValueError(f"The observation space {observation_space} leaves no key to feed the network.")
        self.lookup = lookup
        self.lookup_keys = list(lookup.paths) if lookup is not None else []
        input_dims = {key: get_flattened_obs_dim(subspaces[key]) for key in self.input_keys}
        for key in self.lookup_keys:
            _check_lookup_key(key, subspaces, self.input_keys, lookup.table(key))
            input_dims[key] = lookup.table(key).shape[1]

        branch_sizes = _per_key("net_arch['branches']", arch["branches"], self.input_keys, [])
        row_sizes = _per_key("net_arch['row_mlp']", arch["row_mlp"], self.input_keys, None)
        self.row_pools = nn.ModuleDict()
        for key, sizes in row_sizes.items():
            if sizes is None:
                continue
            shape = subspaces[key].shape
            if not isinstance(subspaces[key], spaces.Box) or len(shape) != 2 or key in self.lookup_keys:
                raise ValueError(f"net_arch['row_mlp'] names {key!r}, whose space {subspaces[key]} is no 2-d Box.")
            self.row_pools[key] = RowPool(shape[0], shape[1], list(sizes), activation_fn, layer_norm)
            input_dims[key] = self.row_pools[key].out_dim
        self.noise_sigma = _per_key("input_noise", input_noise, self.input_keys, 0.0)
        self.dropout_p = _per_key("input_dropout", input_dropout, self.input_keys, 0.0)

        def mlp(in_dim: int, sizes: list[int]) -> tuple[nn.Sequential, int]:
            return _mlp(in_dim, list(sizes), activation_fn, layer_norm)

        self.branches = nn.ModuleDict()
        merged_dim = 0
        for key in self.input_keys:
            self.branches[key], out_dim = mlp(input_dims[key], branch_sizes[key])
            merged_dim += out_dim
        self.pre_lstm, lstm_in = mlp(merged_dim, arch["pre_lstm"])
        self.lstm = nn.LSTM(lstm_in, int(arch["lstm_hidden"]), num_layers=int(arch["lstm_layers"]))
        self.post_lstm, latent_dim = mlp(int(arch["lstm_hidden"]), arch["post_lstm"])
        self.value_mlp, value_dim = mlp(latent_dim, arch["value"])
        self.value_out = nn.Linear(value_dim, 1)
        self.advantage_mlp, adv_dim = mlp(latent_dim, arch["advantage"])
        extra_dim = sum(get_flattened_obs_dim(subspaces[key]) for key in extra_keys)
        self.advantage_out = nn.Linear(adv_dim + extra_dim, n_actions)
        self.auxiliary_head = None
        if auxiliary_key is not None:
            self.auxiliary_head = nn.Linear(int(arch["lstm_hidden"]), get_flattened_obs_dim(subspaces[auxiliary_key]))

    @property
    def lstm_state_shape(self) -> tuple[int, int]:
        """(layers, hidden): an env's LSTM state is two arrays of this shape (with an env axis)."""
        return self.lstm.num_layers, self.lstm.hidden_size

    def _flat_inputs(self, obs: dict[str, th.Tensor], lead: tuple[int, ...]) -> dict[str, th.Tensor]:
        """Preprocess (one-hot, image scaling) each key and flatten it to ``(*lead, dim)``; a lookup key stays a
        ``(*lead, 1)`` row number (its branch gathers the rows, :meth:`_branch`)."""
        n = int(np.prod(lead))
        space = self.observation_space
        parts = {}
        for key, value in obs.items():
            if key in self.lookup_keys:
                parts[key] = value.reshape(*lead, 1)
                continue
            sub = space[key] if isinstance(space, spaces.Dict) else space
            value = value.reshape(n, *value.shape[len(lead) :])
            parts[key] = preprocess_obs(value, sub, self.normalize_images).reshape(*lead, -1).float()
        return parts

    def _regularise(self, key: str, x: th.Tensor) -> th.Tensor:
        """Multiplicative Gaussian noise and whole-source dropout, in training mode only."""
        if not self.training:
            return x
        sigma, p = self.noise_sigma[key], self.dropout_p[key]
        if sigma > 0:
            x = x * (1.0 + sigma * th.randn_like(x))
        if p > 0:  # the scale is formed on the (..., 1) mask, so that the input is multiplied once
            keep = (th.rand(x.shape[:-1] + (1,), device=x.device) >= p).to(x.dtype)
            x = x * (keep / (1.0 - p))
        return x

    def _branch(self, key: str, x: th.Tensor) -> th.Tensor:
        """A key's branch output: its flattened input regularised, (for ``row_mlp`` keys) pooled over its rows, and
        through the branch MLP.

        A lookup key's first Linear layer runs on the distinct table rows of the batch only (a rollout sees few
        images, many times), and the result is gathered: the same function, as the lookup and the source dropout
        (a factor per sample) commute with the layer's matrix. With input noise on such a key, every row is
        gathered instead.
        """
        branch = self.branches[key]
        if key in self.lookup_keys:
            if self.noise_sigma[key] > 0 or not len(branch):
                return branch(self._regularise(key, self.lookup.gather(key, x)))
            first = branch[0]
            rows, inverse = th.unique(x.reshape(-1).to(th.long), return_inverse=True)
            projected = F.linear(self.lookup.gather(key, rows.unsqueeze(-1)), first.weight)
            y = self._regularise(key, projected[inverse.to(projected.device)].reshape(*x.shape[:-1], -1))
            return branch[1:](y + first.bias)
        x = self._regularise(key, x)
        return branch(self.row_pools[key](x) if key in self.row_pools else x)

    def forward(
        self,
        obs: th.Tensor | dict[str, th.Tensor],
        lstm_states: LSTMStates | None = None,
        episode_starts: th.Tensor | None = None,
    ) -> tuple[th.Tensor, LSTMStates]:
        """Q-values of a batch of sequences.

        Parameters
        ----------
        obs
            Tensor or dict of tensors shaped ``(seq_len, batch, *obs_shape)``.
        lstm_states
            ``(h, c)`` each ``(lstm_layers, batch, lstm_hidden)``; zeros when None.
        episode_starts
            ``(seq_len, batch)`` float, 1 where a new episode starts: the state is reset to zeros before that
            step, so that a sequence may hold several episodes (PQN's rollouts). None: one episode per sequence.

        Returns
        -------
        q_values, lstm_states
            ``(seq_len, batch, n_actions)`` with forbidden actions at −inf, and the LSTM state after the last
            step.
        """
        parts, lstm_out, lstm_states = self._trunk(obs, lstm_states, episode_starts)
        return self._q_values(parts, lstm_out), lstm_states

    def q_and_auxiliary(
        self,
        obs: th.Tensor | dict[str, th.Tensor],
        lstm_states: LSTMStates | None = None,
        episode_starts: th.Tensor | None = None,
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """As :meth:`forward`, and the auxiliary head's predictions with their targets, both ``(seq_len, batch,
        dim)`` (needs ``auxiliary_key``)."""
        if self.auxiliary_head is None:
            raise ValueError("q_and_auxiliary needs a network built with auxiliary_key.")
        parts, lstm_out, _ = self._trunk(obs, lstm_states, episode_starts)
        return self._q_values(parts, lstm_out), self.auxiliary_head(lstm_out), parts[self.auxiliary_key]

    def _trunk(
        self, obs, lstm_states: LSTMStates | None, episode_starts: th.Tensor | None
    ) -> tuple[dict[str, th.Tensor], th.Tensor, LSTMStates]:
        """Flattened inputs, the LSTM output ``(seq_len, batch, hidden)`` and the final LSTM state."""
        obs = as_dict(obs)
        lead = tuple(next(iter(obs.values())).shape[:2])
        parts = self._flat_inputs(obs, lead)
        merged = th.cat([self._branch(key, parts[key]) for key in self.input_keys], dim=-1)
        lstm_out, lstm_states = self._recur(self.pre_lstm(merged), lstm_states, episode_starts)
        return parts, lstm_out, lstm_states

    def _q_values(self, parts: dict[str, th.Tensor], lstm_out: th.Tensor) -> th.Tensor:
        """The dueling streams on the LSTM output; forbidden actions at −inf."""
        latent = self.post_lstm(lstm_out)
        value = self.value_out(self.value_mlp(latent))
        adv_in = self.advantage_mlp(latent)
        if self.advantage_extra_keys:
            adv_in = th.cat([adv_in, *(parts[key] for key in self.advantage_extra_keys)], dim=-1)
        advantage = self.advantage_out(adv_in)
        q_values = value + advantage - advantage.mean(dim=-1, keepdim=True)
        mask = self.action_mask(parts)
        if mask is not None:
            q_values = q_values.masked_fill(~mask, float("-inf"))
        return q_values

    def _recur(
        self, x: th.Tensor, lstm_states: LSTMStates | None, episode_starts: th.Tensor | None
    ) -> tuple[th.Tensor, LSTMStates]:
        """The LSTM over ``(seq_len, batch, features)``, reset where ``episode_starts`` is set (in one pass, see
        :mod:`sb3_drqn.lstm`)."""
        if episode_starts is None:
            return self.lstm(x, lstm_states)
        if lstm_states is None:
            zeros = x.new_zeros(self.lstm.num_layers, x.shape[1], self.lstm.hidden_size)
            lstm_states = (zeros, zeros.clone())
        return lstm_with_resets(self.lstm, x, lstm_states, episode_starts.detach())

    def action_mask(self, obs: dict[str, th.Tensor]) -> th.Tensor | None:
        """Boolean allowed-action mask ``(*lead, n_actions)`` of flattened inputs; None without a mask key."""
        if self.action_mask_key is None:
            return None
        return obs[self.action_mask_key] > 0.5


def _check_lookup_key(key: str, subspaces: dict, input_keys: list[str], table: th.Tensor) -> None:
    """Refuse a lookup table whose key is no network input, is no (1,) Box, or has too few rows."""
    if key not in input_keys:
        raise ValueError(f"lookup_tables names {key!r}, which is not a network input {input_keys}.")
    space = subspaces[key]
    if not isinstance(space, spaces.Box) or space.shape != (1,):
        raise ValueError(f"lookup_tables[{key!r}]: the observation must be a Box of shape (1,) (a row), not {space}.")
    if space.low.min() < 0 or space.high.max() >= table.shape[0]:
        raise ValueError(
            f"lookup_tables[{key!r}]: the observation's rows {space.low.min():g}..{space.high.max():g} do not "
            f"fit the table's {table.shape[0]} rows; give the table that this env's indices point into."
        )


class RecurrentDuelingQPolicy(BasePolicy):
    """SB3 policy holding the online ``q_net`` and (for :class:`DRQN`) the ``q_net_target``.

    Parameters
    ----------
    observation_space, action_space
        Spaces of the env; the action space must be Discrete.
    lr_schedule
        Learning-rate schedule for the optimizer (over ``q_net`` only).
    net_arch, activation_fn, action_mask_key, advantage_extra_key, input_noise, input_dropout, layer_norm,
    auxiliary_key
        See :class:`RecurrentDuelingQNetwork`.
    target_network
        Keep a target copy of the network (DRQN); :class:`PQN` learns without one (``q_net_target`` is None).
    normalize_images
        Divide image observations by 255.
    lookup_tables
        Observation key → ``.npy`` file of rows: that key's observation is a row number (see the module
        docstring). Only the paths are saved with the model.
    optimizer_class, optimizer_kwargs
        Optimizer (Adam by default) and its extra arguments.
    """

    network_class: type[RecurrentDuelingQNetwork] = RecurrentDuelingQNetwork  #: what q_net (and its target) are

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: dict[str, Any] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        action_mask_key: str | None = None,
        advantage_extra_key: str | list[str] | None = None,
        input_noise: float | dict[str, float] | None = None,
        input_dropout: float | dict[str, float] | None = None,
        normalize_images: bool = True,
        lookup_tables: dict[str, str] | None = None,
        layer_norm: bool = False,
        auxiliary_key: str | None = None,
        target_network: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ):
        if not isinstance(action_space, spaces.Discrete):
            raise ValueError(f"DRQN needs a Discrete action space, not {action_space}.")
        super().__init__(
            observation_space,
            action_space,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )
        self.net_kwargs = dict(
            net_arch=net_arch,
            activation_fn=activation_fn,
            action_mask_key=action_mask_key,
            advantage_extra_key=advantage_extra_key,
            input_noise=input_noise,
            input_dropout=input_dropout,
            normalize_images=normalize_images,
            layer_norm=layer_norm,
            auxiliary_key=auxiliary_key,
        )
        self.target_network = target_network
        self.lookup_tables = dict(lookup_tables) if lookup_tables else None
        lookup = LookupTables(self.lookup_tables) if self.lookup_tables else None  # one copy for both networks

        def network() -> RecurrentDuelingQNetwork:
            return self.network_class(observation_space, int(action_space.n), **self.net_kwargs, lookup=lookup)

        self.q_net = network()
        self.q_net_target = network() if target_network else None
        if self.q_net_target is not None:
            self.q_net_target.load_state_dict(self.q_net.state_dict())
            self.q_net_target.eval()  # set_training_mode() never switches it: no noise or dropout in targets
        self.optimizer = self.optimizer_class(self.q_net.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    @property
    def lstm_hidden_state_shape(self) -> tuple[int, int, int]:
        """``(lstm_layers, 1, lstm_hidden)``, as sb3-contrib's recurrent policies name it."""
        layers, hidden = self.q_net.lstm_state_shape
        return layers, 1, hidden

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            self.net_kwargs,
            lookup_tables=self.lookup_tables,
            target_network=self.target_network,
            optimizer_class=self.optimizer_class,
            optimizer_kwargs=self.optimizer_kwargs,
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        """Train mode (noise and dropout on) for the online network only."""
        if self.q_net.training != mode:  # Module.train() walks every submodule: skip it when nothing changes
            self.q_net.train(mode)
        self.training = mode

    def step(
        self, obs: th.Tensor | dict[str, th.Tensor], lstm_states: LSTMStates, episode_starts: th.Tensor
    ) -> tuple[th.Tensor, LSTMStates]:
        """Q-values of one step of ``n_envs`` environments, resetting the LSTM state where an episode starts.

        Parameters
        ----------
        obs
            Tensor or dict of tensors shaped ``(n_envs, *obs_shape)``.
        lstm_states
            ``(h, c)`` each ``(lstm_layers, n_envs, lstm_hidden)``.
        episode_starts
            ``(n_envs,)`` float, 1 where ``obs`` is the first observation of an episode.
        """
        states = reset_states(lstm_states, episode_starts)
        obs = {key: value.unsqueeze(0) for key, value in as_dict(obs).items()}
        q_values, states = self.q_net(obs, states)
        return q_values[0], states

    def act(
        self,
        obs: th.Tensor | dict[str, th.Tensor],
        lstm_states: LSTMStates,
        episode_starts: th.Tensor,
        exploration_rate: float = 0.0,
        q_bias: th.Tensor | None = None,
    ) -> tuple[th.Tensor, LSTMStates]:
        """ε-greedy actions; the LSTM state advances on every step, whichever action is taken.

        A random action is uniform over the allowed actions (all actions without a mask key). ``q_bias``
        (``(n_actions,)``), when given, is added to the Q-values before the greedy choice.
        """
        q_values, states = self.step(obs, lstm_states, episode_starts)
        if q_bias is not None:
            q_values = q_values + q_bias
        return epsilon_greedy(q_values, exploration_rate), states

    def _predict(self, observation: Any, deterministic: bool = True) -> th.Tensor:
        # One step from a zero state; recurrent callers go through predict()/act().
        n = next(iter(as_dict(observation).values())).shape[0]
        layers, hidden = self.q_net.lstm_state_shape
        zeros = th.zeros(layers, n, hidden, device=self.device)
        return self.act(observation, (zeros, zeros), th.ones(n, device=self.device))[0]

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        exploration_rate: float = 0.0,
        q_bias: np.ndarray | None = None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Actions and the next LSTM state, with the same arguments and shapes as sb3-contrib's RecurrentPPO.

        Parameters
        ----------
        observation
            One observation or a batch of ``n_envs``.
        state
            ``(h, c)`` numpy arrays ``(lstm_layers, n_envs, lstm_hidden)``; zeros when None.
        episode_start
            ``(n_envs,)`` bools: reset the state of those envs before this step.
        deterministic
            Unused by the policy itself (it is greedy); :meth:`DRQN.predict` passes ``exploration_rate``
            instead.
        exploration_rate
            Probability of a random (allowed) action per env.
        q_bias
            ``(n_actions,)`` added to every env's Q-values before the greedy choice (e.g. a margin an action must
            win by); None: plain argmax.
        """
        self.set_training_mode(False)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        n_envs = next(iter(as_dict(obs_tensor).values())).shape[0]
        if state is None:
            layers, hidden = self.q_net.lstm_state_shape
            state = (np.zeros((layers, n_envs, hidden), np.float32),) * 2
        if episode_start is None:
            episode_start = np.zeros(n_envs, dtype=bool)
        with th.no_grad():
            states = tuple(th.as_tensor(np.asarray(s), dtype=th.float32, device=self.device) for s in state)
            starts = th.as_tensor(np.asarray(episode_start), dtype=th.float32, device=self.device).reshape(-1)
            bias = None if q_bias is None else th.as_tensor(q_bias, dtype=th.float32, device=self.device)
            actions, states = self.act(obs_tensor, states, starts, exploration_rate, bias)
        actions = actions.cpu().numpy()
        if not vectorized_env:
            actions = actions.squeeze(axis=0)
        return actions, (states[0].cpu().numpy(), states[1].cpu().numpy())
