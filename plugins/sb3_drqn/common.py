"""What :class:`~sb3_drqn.DRQN` and :class:`~sb3_drqn.PQN` share: acting with LSTM state, the ε schedule, and
loading a model trained on index observations as one that takes the table rows themselves."""

from __future__ import annotations

import pathlib
from contextlib import AbstractContextManager, nullcontext
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm, maybe_make_env
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback

from sb3_drqn.policies import RecurrentDuelingQPolicy, check_observation_space
from sb3_drqn.profiling import SectionTimes

Model = TypeVar("Model", bound=BaseAlgorithm)


def checked_env(env: GymEnv | str | None, verbose: int, algorithm: str) -> GymEnv | None:
    """The env (an id made into one), refused unless the Q-network can encode its observations and its actions
    are Discrete."""
    env = maybe_make_env(env, verbose)
    if env is not None:
        check_observation_space(env.observation_space, algorithm)
        if not isinstance(env.action_space, spaces.Discrete):
            raise ValueError(f"{algorithm} needs a Discrete action space, not {env.action_space}.")
    return env


class RecurrentQMixin:
    """Acting of a recurrent Q-learner on SB3's base classes: ``predict`` as sb3-contrib's RecurrentPPO has it,
    a linear ε schedule over environment steps, and the training envs' LSTM state."""

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpLstmPolicy": RecurrentDuelingQPolicy,
        "MultiInputLstmPolicy": RecurrentDuelingQPolicy,
    }

    policy: RecurrentDuelingQPolicy
    n_envs: int
    num_timesteps: int
    _last_obs: Any
    _last_episode_starts: np.ndarray
    _last_lstm_states: tuple[th.Tensor, th.Tensor] | None
    exploration_initial_eps: float
    exploration_final_eps: float
    exploration_steps: int
    exploration_rate: float
    max_grad_norm: float | None
    device: th.device
    _n_updates: int
    gradient_samples: int  #: (step, sequence) pairs that have entered a loss: what the learner has trained on
    timings: SectionTimes | None = None  #: set to time the sections of each iteration (``avos bench learn --profile``)

    def _section(self, name: str) -> AbstractContextManager:
        """A context timing its block under ``name`` in :attr:`timings` (nothing when that is None)."""
        return nullcontext() if self.timings is None else self.timings.section(name)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        envs_reset = reset_num_timesteps or self._last_obs is None
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        if envs_reset or self._last_lstm_states is None:
            self._start_fresh_episodes()
        return result

    def _start_fresh_episodes(self) -> None:
        """The envs were reset: every LSTM state starts from zero."""
        self._last_lstm_states = self._zero_lstm_states(self.n_envs)
        self._last_episode_starts = np.ones(self.n_envs, dtype=bool)

    def _zero_lstm_states(self, n_envs: int) -> tuple[th.Tensor, th.Tensor]:
        layers, hidden = self.policy.q_net.lstm_state_shape
        zeros = th.zeros(layers, n_envs, hidden, device=self.device)
        return zeros, zeros.clone()

    def _update_exploration_rate(self) -> None:
        progress = min(1.0, self.num_timesteps / max(self.exploration_steps, 1))
        eps0, eps1 = self.exploration_initial_eps, self.exploration_final_eps
        self.exploration_rate = eps0 + progress * (eps1 - eps0)

    def _gradient_step(self, loss: th.Tensor, samples: int) -> float:
        """One optimizer step on ``loss`` (gradients clipped to ``max_grad_norm``) over ``samples`` trained steps;
        returns the loss."""
        with self._section("backward"):
            self.policy.optimizer.zero_grad()
            loss.backward()
        with self._section("optimiser"):
            if self.max_grad_norm is not None:
                th.nn.utils.clip_grad_norm_(self.policy.q_net.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += 1
        self.gradient_samples += samples
        return loss.item()

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        q_bias: np.ndarray | None = None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Greedy (``deterministic=True``) or ε-greedy actions and the next LSTM state.

        Same signature and shapes as sb3-contrib's ``RecurrentPPO.predict``: ``state`` is ``(h, c)``, each
        ``(lstm_layers, n_envs, lstm_hidden)`` (None: zeros), ``episode_start`` marks the envs whose state is
        reset. ``q_bias`` (``(n_actions,)``, not in SB3's signature) is added to the Q-values before the greedy
        choice: ``-m`` at one action makes it win only by a margin ``m``.
        """
        epsilon = 0.0 if deterministic else self.exploration_rate
        return self.policy.predict(
            observation, state, episode_start, deterministic, exploration_rate=epsilon, q_bias=q_bias
        )


def load_with_full_observations(
    cls: type[Model], path: str | pathlib.Path, widths: dict[str, int], device: th.device | str = "auto"
) -> Model:
    """Load a model trained on index observations (``lookup_tables``) as one that observes the rows themselves.

    A lookup table only replaces a row number with the row, so the same weights serve an env that emits the rows:
    the loaded model's observation space has a float Box of the row's width for each looked-up key, and it
    needs neither the table files nor the env they index. A model without lookup tables loads unchanged.

    Parameters
    ----------
    cls
        The algorithm class that saved the model (:class:`~sb3_drqn.DRQN` or :class:`~sb3_drqn.PQN`).
    path
        The saved model (``.zip``).
    widths
        Row width of each looked-up observation key (the width of its table).
    device
        Where to load it.
    """
    data, _, _ = load_from_zip_file(path, load_data=True, device=device, print_system_info=False)
    kwargs = dict(data.get("policy_kwargs") or {})
    tables = kwargs.pop("lookup_tables", None) or {}
    missing = sorted(set(tables) - set(widths))
    if missing:
        raise ValueError(f"{path}: give the row width of the looked-up keys {missing}.")
    space = data["observation_space"]
    if tables:
        space = spaces.Dict(
            {
                key: spaces.Box(-np.inf, np.inf, shape=(widths[key],), dtype=np.float32) if key in tables else sub
                for key, sub in space.spaces.items()
            }
        )
    custom: dict[str, Any] = {"observation_space": space, "policy_kwargs": kwargs}
    return cls.load(path, device=device, custom_objects=custom)
