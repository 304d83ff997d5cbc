"""Episode replay for DRQN: whole episodes, each step stored once, sampled as padded sequences.

An episode of T steps keeps T + 1 observations (the last is the final observation, which a time-limit
truncation bootstraps from), T actions and T rewards, plus each step's n-step return, computed once when the
episode ends. Episodes go to one memory, or with ``success_fraction`` set to two (successful / unsuccessful by
``info["is_success"]`` at the episode's end), each holding at most ``capacity`` episodes (oldest dropped
first).

With ``lstm_state_shape`` set, each step also keeps the LSTM state the agent acted on it with (R2D2's stored
state), and every sampled sequence is replayed from the stored state of its first replayed step instead of from
zeros. The state is stored once per step, float32, 2 × layers × hidden numbers a step.

Samplers (each sequence starts from a zero LSTM state, or from its stored state):

- ``tail``: the last L steps of each episode, L uniform in 1..max_len, one L per batch (the paper's).
- ``window``: up to max_len consecutive steps, preceded by up to ``burn_in`` steps that only warm up the LSTM
  state and are not trained on (R2D2-style). Every stored step is equally likely to be trained on, the first
  and the last of an episode too: an episode is drawn in proportion to the number of max_len-windows that
  overlap it (length + max_len - 1), the window uniformly among those, clipped at the episode's ends. (With
  episodes drawn uniformly and windows kept inside them, a long episode's last step, where a failure is
  learnt, would be trained on max_len times less often than its middle steps.)
- ``episode``: whole episodes.

Sequences are padded at their end to a common length; ``loss_mask`` is True exactly on the trained steps.
"""

from __future__ import annotations

from collections import deque
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces

from sb3_drqn.policies import SINGLE_KEY, as_dict

SAMPLERS = ("tail", "window", "episode")


class Episode(NamedTuple):
    """One finished episode (``T`` steps)."""

    observations: dict[str, np.ndarray]  #: key -> (T + 1, *shape)
    actions: np.ndarray  #: (T,) int64
    rewards: np.ndarray  #: (T,) float32
    returns: np.ndarray  #: (T,) n-step discounted reward sums
    bootstrap_steps: np.ndarray  #: (T,) m = min(n, T - t): the target bootstraps from observation t + m
    bootstrap_discounts: np.ndarray  #: (T,) gamma**m, or 0 where t + m is a true terminal state
    success: bool
    lstm_states: np.ndarray | None = None  #: (T, 2, layers, hidden): (h, c) fed into each step, if stored

    @property
    def length(self) -> int:
        return len(self.actions)


class EpisodeBatch(NamedTuple):
    """Time-major padded sequences: every array is ``(seq_len, batch, ...)``."""

    observations: th.Tensor | dict[str, th.Tensor]
    actions: th.Tensor  #: long
    returns: th.Tensor  #: n-step return of the step at each position
    bootstrap_index: th.Tensor  #: long, position (in the same sequence) of the observation to bootstrap from
    bootstrap_discounts: th.Tensor
    loss_mask: th.Tensor  #: bool, True on the steps the loss is computed on
    initial_states: tuple[th.Tensor, th.Tensor] | None = None  #: stored (h, c), each (layers, batch, hidden)


def n_step_targets(
    rewards: np.ndarray, terminated: bool, gamma: float, n_steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n-step returns of one episode.

    Parameters
    ----------
    rewards
        (T,) rewards.
    terminated
        True when the episode ended in a terminal state (no bootstrap from its final observation), False
        when it was truncated.
    gamma, n_steps
        Discount and n.

    Returns
    -------
    returns, bootstrap_steps, bootstrap_discounts
        For each step t: the sum of gamma**k r[t+k] over k < m with m = min(n, T - t); m; and gamma**m, or 0
        when t + m = T and the episode terminated.
    """
    length = len(rewards)
    steps = np.minimum(n_steps, length - np.arange(length))
    returns = np.zeros(length, dtype=np.float64)
    for k in range(n_steps):
        valid = steps > k
        idx = np.arange(length)[valid] + k
        returns[valid] += gamma**k * rewards[idx]
    discounts = gamma ** steps.astype(np.float64)
    if terminated:
        discounts[np.arange(length) + steps == length] = 0.0
    return returns.astype(np.float32), steps.astype(np.int64), discounts.astype(np.float32)


class EpisodeReplayBuffer:
    """Whole-episode replay with optional balancing by outcome.

    Parameters
    ----------
    observation_space, action_space
        Spaces of the env.
    n_envs
        Number of parallel envs whose steps :meth:`add` receives.
    capacity
        Episodes kept per memory.
    gamma, n_steps
        Discount and n for the n-step returns stored with each episode.
    success_fraction
        None: one memory. A float in [0, 1]: two memories (successful, unsuccessful) and that fraction of
        every batch drawn from the successful one (the paper: 0.5, i.e. 8 + 8).
    min_episodes
        :meth:`ready` is True once every memory in use holds at least this many episodes (the paper: 48).
    seed
        Seed of the sampling generator.
    lstm_state_shape
        ``(layers, hidden)`` of the agent's LSTM to store its acting state with every step (then :meth:`add`
        needs ``lstm_states``); None stores none and replays from zeros.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        n_envs: int = 1,
        capacity: int = 7500,
        gamma: float = 0.99,
        n_steps: int = 1,
        success_fraction: float | None = None,
        min_episodes: int = 1,
        seed: int | None = None,
        lstm_state_shape: tuple[int, int] | None = None,
    ):
        if success_fraction is not None and not 0.0 <= success_fraction <= 1.0:
            raise ValueError(f"success_fraction must be in [0, 1] or None, not {success_fraction}.")
        if n_steps < 1:
            raise ValueError(f"n_steps must be at least 1, not {n_steps}.")
        self.observation_space = observation_space
        self.action_space = action_space
        self.keys = list(observation_space.spaces) if isinstance(observation_space, spaces.Dict) else [SINGLE_KEY]
        self.n_envs = n_envs
        self.capacity = capacity
        self.gamma = gamma
        self.n_steps = n_steps
        self.success_fraction = success_fraction
        self.min_episodes = min_episodes
        self.lstm_state_shape = lstm_state_shape
        self.rng = np.random.default_rng(seed)
        n_memories = 1 if success_fraction is None else 2
        self.memories: list[deque[Episode]] = [deque(maxlen=capacity) for _ in range(n_memories)]
        self.reset_in_progress()

    # ----------------------------------------------------------------- storing
    def reset_in_progress(self) -> None:
        """Forget the unfinished episodes (call when the envs are reset outside :meth:`add`)."""
        self._steps: list[list[tuple[dict[str, np.ndarray], int, float, np.ndarray | None]]] = [
            [] for _ in range(self.n_envs)
        ]

    def add(
        self,
        obs: np.ndarray | dict[str, np.ndarray],
        actions: np.ndarray,
        rewards: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
        lstm_states: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Record one VecEnv step: ``obs`` is what ``actions`` were taken on (the previous step's result).

        An env's episode is closed when ``dones`` says so; its final observation is
        ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` tells truncation from
        termination, as SB3's VecEnvs report them. ``lstm_states`` is the ``(h, c)`` the actions were chosen
        with, each ``(layers, n_envs, hidden)`` (zeros where an episode starts); needed exactly when the buffer
        stores states.
        """
        if (lstm_states is None) != (self.lstm_state_shape is None):
            raise ValueError(
                "lstm_states must be given exactly when the buffer stores states "
                f"(lstm_state_shape={self.lstm_state_shape})."
            )
        obs = as_dict(obs)
        states = None if lstm_states is None else np.stack([np.asarray(s, np.float32) for s in lstm_states])
        for i in range(self.n_envs):
            step_obs = {key: np.array(obs[key][i]) for key in self.keys}
            step_state = None if states is None else states[:, :, i].copy()
            self._steps[i].append((step_obs, int(actions[i]), float(rewards[i]), step_state))
            if dones[i]:
                final = as_dict(infos[i]["terminal_observation"])
                self._close(i, {key: np.asarray(final[key]) for key in self.keys}, infos[i])

    def _close(self, env_index: int, final_obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        steps = self._steps[env_index]
        self._steps[env_index] = []
        observations = {key: np.stack([s[0][key] for s in steps] + [final_obs[key]]) for key in self.keys}
        rewards = np.array([s[2] for s in steps], dtype=np.float32)
        terminated = not info.get("TimeLimit.truncated", False)
        returns, boot_steps, boot_discounts = n_step_targets(rewards, terminated, self.gamma, self.n_steps)
        success = bool(info.get("is_success", False))
        episode = Episode(
            observations,
            np.array([s[1] for s in steps], dtype=np.int64),
            rewards,
            returns,
            boot_steps,
            boot_discounts,
            success,
            None if self.lstm_state_shape is None else np.stack([s[3] for s in steps]),
        )
        self.memories[0 if self.success_fraction is None or success else 1].append(episode)

    # ---------------------------------------------------------------- sampling
    def sizes(self) -> list[int]:
        """Episodes in each memory (successful first when balanced)."""
        return [len(memory) for memory in self.memories]

    def ready(self) -> bool:
        """Whether every memory that a batch draws from holds ``min_episodes`` episodes."""
        return all(size >= max(self.min_episodes, 1) for size in self._used_sizes())

    def _used_sizes(self) -> list[int]:
        if self.success_fraction == 1.0:
            return self.sizes()[:1]
        if self.success_fraction == 0.0:
            return self.sizes()[1:]
        return self.sizes()

    def _draw_episodes(self, batch_size: int, sampler: str, max_len: int) -> list[Episode]:
        if self.success_fraction is None:
            counts = [batch_size]
        else:
            n_success = int(round(batch_size * self.success_fraction))
            counts = [n_success, batch_size - n_success]
        episodes = []
        for memory, count in zip(self.memories, counts, strict=True):
            if not count:
                continue
            if sampler == "window":
                windows = np.array([e.length for e in memory], np.float64) + max_len - 1
                drawn = self.rng.choice(len(memory), size=count, p=windows / windows.sum())
            else:
                drawn = self.rng.integers(len(memory), size=count)
            episodes += [memory[j] for j in drawn]
        return episodes

    def _segments(
        self, episodes: list[Episode], sampler: str, max_len: int, burn_in: int
    ) -> list[tuple[Episode, int, int, int]]:
        """(episode, first replayed step, first trained step, end of trained steps) of each sequence."""
        if sampler == "tail":
            tail = int(self.rng.integers(1, max_len + 1))
            return [(e, max(0, e.length - tail), max(0, e.length - tail), e.length) for e in episodes]
        if sampler == "window":
            segments = []
            for e in episodes:
                start = int(self.rng.integers(1 - max_len, e.length))  # any window overlapping the episode
                begin, end = max(start, 0), min(start + max_len, e.length)
                segments.append((e, max(0, begin - burn_in), begin, end))
            return segments
        if sampler == "episode":
            return [(e, 0, 0, e.length) for e in episodes]
        raise ValueError(f"Unknown sampler {sampler!r}; use one of {SAMPLERS}.")

    def sample(
        self,
        batch_size: int,
        sampler: str = "tail",
        max_len: int = 30,
        burn_in: int = 0,
        device: th.device | str = "cpu",
    ) -> EpisodeBatch:
        """Draw ``batch_size`` sequences (episodes drawn uniformly with replacement within each memory).

        Parameters
        ----------
        batch_size
            Number of sequences.
        sampler
            ``tail``, ``window`` or ``episode`` (see the module docstring).
        max_len
            Longest tail (``tail``) or window (``window``); unused by ``episode``.
        burn_in
            Steps replayed before a window without training on them (``window`` only).
        device
            Where the tensors go.
        """
        if not self.ready():
            raise RuntimeError(f"The replay holds {self.sizes()} episodes; it needs {self.min_episodes} per memory.")
        segments = self._segments(self._draw_episodes(batch_size, sampler, max_len), sampler, max_len, burn_in)
        # A sequence spans its replayed steps and the observations its last trained steps bootstrap from.
        spans = [min(end - 1 + self.n_steps, e.length) - first + 1 for e, first, _, end in segments]
        seq_len = max(spans)
        shape = (seq_len, len(segments))
        obs = {
            key: np.zeros(shape + segments[0][0].observations[key].shape[1:], segments[0][0].observations[key].dtype)
            for key in self.keys
        }
        actions = np.zeros(shape, np.int64)
        returns = np.zeros(shape, np.float32)
        boot_index = np.zeros(shape, np.int64)
        boot_discount = np.zeros(shape, np.float32)
        loss_mask = np.zeros(shape, bool)
        initial = None  # (2, layers, batch, hidden): the stored (h, c) at each sequence's first replayed step
        if self.lstm_state_shape is not None:
            initial = np.stack([e.lstm_states[first] for e, first, _, _ in segments]).transpose(1, 2, 0, 3).copy()
        for b, ((e, first, train_from, end), span) in enumerate(zip(segments, spans, strict=True)):
            for key in self.keys:
                obs[key][:span, b] = e.observations[key][first : first + span]
            n_actions = min(span, e.length - first)
            actions[:n_actions, b] = e.actions[first : first + n_actions]
            trained = slice(train_from - first, end - first)
            returns[trained, b] = e.returns[train_from:end]
            boot_index[trained, b] = np.arange(train_from, end) - first + e.bootstrap_steps[train_from:end]
            boot_discount[trained, b] = e.bootstrap_discounts[train_from:end]
            loss_mask[trained, b] = True

        def tensor(x: np.ndarray) -> th.Tensor:
            return th.as_tensor(x, device=device)

        obs_t = {key: tensor(value) for key, value in obs.items()}
        return EpisodeBatch(
            obs_t if isinstance(self.observation_space, spaces.Dict) else obs_t[SINGLE_KEY],
            tensor(actions),
            tensor(returns),
            tensor(boot_index),
            tensor(boot_discount),
            tensor(loss_mask),
            None if initial is None else (tensor(initial[0]), tensor(initial[1])),
        )
