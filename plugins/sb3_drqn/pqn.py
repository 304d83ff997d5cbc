"""PQN: batched recurrent Q(λ) without a replay buffer or a target network (Gallici et al., ICLR 2025).

One iteration::

    rollout   n_steps ε-greedy steps of all n_envs envs; the online network (no noise, no dropout) gives each
              step's action and the masked max Q-value of each observation
    targets   Q(λ) returns, computed backwards over the rollout (see :func:`q_lambda_returns`)
    update    n_epochs × n_minibatches: the envs shuffled and split into minibatches; each minibatch is the whole
              rollout of its envs, replayed through the LSTM (BPTT) from the state the rollout started with,
              the state reset wherever an episode starts inside it; loss between Q(s, a) and the returns

The network is :class:`~sb3_drqn.policies.RecurrentDuelingQNetwork` (the same as DRQN's), usually with
``layer_norm=True`` in ``policy_kwargs``, which is what keeps Q-learning stable without a target network. How
the LSTM state travels (``_last_lstm_states``, ``predict(obs, state, episode_start, deterministic)``) is as in
:class:`~sb3_drqn.DRQN` and sb3-contrib's RecurrentPPO.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import obs_as_tensor, safe_mean
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F

from sb3_drqn.common import RecurrentQMixin, checked_env
from sb3_drqn.policies import (
    RecurrentDuelingQPolicy,
    as_dict,
    epsilon_greedy,
    masked_max,
)

SelfPQN = TypeVar("SelfPQN", bound="PQN")

LOSSES = {"huber": F.smooth_l1_loss, "mse": F.mse_loss}


def q_lambda_returns(
    rewards: th.Tensor,
    values: th.Tensor,
    terminated: th.Tensor,
    truncated: th.Tensor,
    final_values: th.Tensor,
    last_values: th.Tensor,
    gamma: float,
    q_lambda: float,
) -> th.Tensor:
    """Q(λ) returns of a rollout, computed backwards (Peng's Q(λ), as PQN uses it).

    ``G_t = r_t + γ · ((1 − λ) · max_a Q(s_{t+1}, a) + λ · G_{t+1})`` inside an episode; ``G_t = r_t`` where the
    episode terminated at step t; ``G_t = r_t + γ · max_a Q(s_final, a)`` where it was truncated (s_final is
    the observation it was cut at); past the rollout's end, ``G_T = max_a Q(s_T, a)``.

    Parameters
    ----------
    rewards, terminated, truncated
        ``(n_steps, n_envs)``: the reward of each step, and whether the episode ended there by termination or
        truncation.
    values
        ``(n_steps, n_envs)``: the masked max Q-value of each step's observation.
    final_values
        ``(n_steps, n_envs)``: the masked max Q-value of the observation a truncated episode was cut at
        (read where ``truncated`` is set).
    last_values
        ``(n_envs,)``: the masked max Q-value of the observation after the rollout's last step.
    gamma, q_lambda
        Discount and λ (0: one-step Q-learning targets; 1: Monte-Carlo returns cut at the rollout's end).
    """
    returns = th.empty_like(rewards)
    next_return, next_value = last_values, last_values
    for t in reversed(range(rewards.shape[0])):
        inside = (1 - q_lambda) * next_value + q_lambda * next_return
        bootstrap = th.where(truncated[t], final_values[t], inside)
        bootstrap = th.where(terminated[t], th.zeros_like(bootstrap), bootstrap)
        returns[t] = rewards[t] + gamma * bootstrap
        next_return, next_value = returns[t], values[t]
    return returns


@dataclass
class Rollout:
    """One rollout of ``n_steps`` × ``n_envs``, on the algorithm's device.

    ``observations`` is keyed as :func:`~sb3_drqn.policies.as_dict` names an observation's parts (a non-Dict
    observation is ``{"obs": ...}``), which is also a form the network takes.
    """

    observations: dict[str, th.Tensor]  #: key → (n_steps, n_envs, *shape)
    episode_starts: th.Tensor  #: (n_steps, n_envs) float: the step's observation starts an episode
    actions: th.Tensor  #: (n_steps, n_envs) int64
    rewards: th.Tensor  #: (n_steps, n_envs), scaled
    values: th.Tensor  #: (n_steps, n_envs): masked max Q of the step's observation
    terminated: th.Tensor  #: (n_steps, n_envs) bool
    truncated: th.Tensor  #: (n_steps, n_envs) bool
    final_values: th.Tensor  #: (n_steps, n_envs): masked max Q of a truncated episode's last observation
    initial_states: tuple[th.Tensor, th.Tensor] | None = None  #: LSTM state before the first step

    @classmethod
    def empty(cls, observation_space: spaces.Space, n_steps: int, n_envs: int, device: th.device) -> Rollout:
        subspaces = as_dict(
            observation_space.spaces if isinstance(observation_space, spaces.Dict) else observation_space
        )
        observations = {
            key: th.zeros(
                (n_steps, n_envs, *sub.shape), dtype=th.as_tensor(np.zeros(0, sub.dtype)).dtype, device=device
            )
            for key, sub in subspaces.items()
        }

        def zeros(dtype: th.dtype = th.float32) -> th.Tensor:
            return th.zeros((n_steps, n_envs), dtype=dtype, device=device)

        return cls(observations, zeros(), zeros(th.long), zeros(), zeros(), zeros(th.bool), zeros(th.bool), zeros())


class PQN(RecurrentQMixin, BaseAlgorithm):
    """Parallelised Q-learning with a recurrent dueling Q-network: rollouts of many envs, Q(λ) targets, epochs of
    minibatches over envs, no replay buffer and no target network.

    Parameters
    ----------
    policy
        ``"MlpLstmPolicy"`` / ``"MultiInputLstmPolicy"`` (both :class:`RecurrentDuelingQPolicy`, built without a
        target network) or a class.
    env
        Gymnasium env, VecEnv or registered id; PQN wants many envs (hundreds), e.g. a batched VecEnv.
    learning_rate
        Adam learning rate: a float, or a schedule of the remaining progress (for PQN's linear decay,
        ``stable_baselines3.common.utils.LinearSchedule(lr, 0.0, 1.0)``).
    n_steps
        Steps of every env per rollout; the LSTM is trained through all of them (BPTT).
    n_epochs
        Passes over each rollout.
    n_minibatches
        Minibatches per pass: the envs are shuffled and split into this many groups, so that every env's
        rollout is trained on once per pass.
    gamma
        Discount.
    q_lambda
        λ of the Q(λ) returns.
    reward_scale
        Rewards are multiplied by this before they enter the returns.
    loss
        ``"mse"`` (PQN's) or ``"huber"``.
    max_grad_norm
        Gradient-norm clipping; None for none.
    auxiliary_coef
        Weight of the auxiliary head's mean squared error in the loss, for a policy with ``auxiliary_key`` (its
        targets are that observation key; see :mod:`sb3_drqn.policies`).
    exploration_initial_eps, exploration_final_eps, exploration_steps
        ε decays linearly from the first to the second over this many environment steps (summed over envs).
    policy_kwargs
        Arguments of the policy (``net_arch``, ``layer_norm``, ``action_mask_key``, ``advantage_extra_key``,
        ``lookup_tables``, ``input_noise``, ``input_dropout``, ...).
    stats_window_size, tensorboard_log, verbose, seed, device
        As in every SB3 algorithm; ``device="auto"`` trains on the GPU when there is one.
    """

    policy: RecurrentDuelingQPolicy

    def __init__(
        self,
        policy: str | type[RecurrentDuelingQPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        n_steps: int = 32,
        n_epochs: int = 4,
        n_minibatches: int = 4,
        gamma: float = 0.99,
        q_lambda: float = 0.65,
        reward_scale: float = 1.0,
        loss: str = "mse",
        max_grad_norm: float | None = 10.0,
        auxiliary_coef: float = 1.0,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.01,
        exploration_steps: int = 100_000,
        policy_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        env = checked_env(env, verbose, "PQN")
        if loss not in LOSSES:
            raise ValueError(f"loss={loss!r} is unknown; use one of {sorted(LOSSES)}.")
        for name, value in (("n_steps", n_steps), ("n_epochs", n_epochs), ("n_minibatches", n_minibatches)):
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, not {value!r}.")
        if not 0.0 <= q_lambda <= 1.0:
            raise ValueError(f"q_lambda must lie in [0, 1], not {q_lambda}.")
        super().__init__(
            policy,
            env,
            learning_rate,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            support_multi_env=True,
            seed=seed,
            supported_action_spaces=(spaces.Discrete,),
        )
        if env is not None and n_minibatches > self.n_envs:
            raise ValueError(f"n_minibatches={n_minibatches} exceeds the {self.n_envs} envs it splits.")
        self.n_steps = n_steps
        self.n_epochs = n_epochs
        self.n_minibatches = n_minibatches
        self.gamma = gamma
        self.q_lambda = q_lambda
        self.reward_scale = reward_scale
        self.loss = loss
        self.max_grad_norm = max_grad_norm
        self.auxiliary_coef = auxiliary_coef
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.exploration_steps = exploration_steps
        self.exploration_rate = exploration_initial_eps
        self._last_lstm_states: tuple[th.Tensor, th.Tensor] | None = None
        self._n_updates = 0
        self.gradient_samples = 0
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        kwargs = {**self.policy_kwargs, "target_network": False}
        self.policy = self.policy_class(self.observation_space, self.action_space, self.lr_schedule, **kwargs)
        self.policy = self.policy.to(self.device)
        self.rollout = Rollout.empty(self.observation_space, self.n_steps, self.n_envs, self.device)
        self._update_exploration_rate()

    # ------------------------------------------------------------------ acting
    def _final_values(self, infos: list[dict], truncated: np.ndarray) -> th.Tensor:
        """Masked max Q of the observations truncated episodes were cut at (0 elsewhere), each from the LSTM
        state its episode had reached."""
        values = th.zeros(self.n_envs, device=self.device)
        envs = np.flatnonzero(truncated)
        if len(envs):
            finals = [as_dict(infos[i]["terminal_observation"]) for i in envs]
            obs = obs_as_tensor({key: np.stack([final[key] for final in finals]) for key in finals[0]}, self.device)
            index = th.as_tensor(envs, device=self.device)
            states = tuple(s[:, index] for s in self._last_lstm_states)
            q_values, _ = self.policy.step(obs, states, th.zeros(len(envs), device=self.device))
            values[index] = masked_max(q_values)
        return values

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback) -> bool:
        """Fill :attr:`rollout` with ``n_steps`` ε-greedy steps of every env; False when a callback stops."""
        rollout = self.rollout
        self.policy.set_training_mode(False)
        rollout.initial_states = tuple(s.clone() for s in self._last_lstm_states)
        callback.on_rollout_start()
        for t in range(self.n_steps):
            with th.no_grad(), self._section("acting forward"):
                obs = as_dict(obs_as_tensor(self._last_obs, self.device))
                starts = th.as_tensor(self._last_episode_starts, dtype=th.float32, device=self.device)
                q_values, self._last_lstm_states = self.policy.step(obs, self._last_lstm_states, starts)
                actions = epsilon_greedy(q_values, self.exploration_rate)
            with self._section("env step"):
                new_obs, rewards, dones, infos = env.step(actions.cpu().numpy())
                self.num_timesteps += env.num_envs
                truncated = dones & np.array([bool(info.get("TimeLimit.truncated", False)) for info in infos])
            with th.no_grad(), self._section("truncation values"):
                rollout.final_values[t] = self._final_values(infos, truncated)
            with self._section("rollout copies"):
                for key, value in obs.items():
                    rollout.observations[key][t] = value
                rollout.episode_starts[t] = starts
                rollout.actions[t] = actions
                rollout.values[t] = masked_max(q_values)
                rollout.rewards[t] = th.as_tensor(rewards, dtype=th.float32, device=self.device) * self.reward_scale
                rollout.truncated[t] = th.as_tensor(truncated, device=self.device)
                rollout.terminated[t] = th.as_tensor(dones & ~truncated, device=self.device)

            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            self._last_obs = new_obs
            self._last_episode_starts = dones
            self._update_current_progress_remaining(self.num_timesteps, self._total_timesteps)
            self._update_exploration_rate()
        callback.on_rollout_end()
        return True

    def learn(
        self: SelfPQN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "PQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfPQN:
        """Train for ``total_timesteps`` env steps (with ``reset_num_timesteps=False``: continue the run), in
        whole rollouts; logs every ``log_interval`` iterations."""
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        assert self.env is not None
        iteration = 0
        while self.num_timesteps < total_timesteps:
            if not self.collect_rollouts(self.env, callback):
                break
            iteration += 1
            if log_interval is not None and iteration % log_interval == 0:
                self.dump_logs(iteration)  # before train(), as SB3's on-policy algorithms: its loss stays readable
            self.train()
        callback.on_training_end()
        return self

    # ---------------------------------------------------------------- learning
    def rollout_returns(self) -> th.Tensor:
        """The Q(λ) returns ``(n_steps, n_envs)`` of the current :attr:`rollout`."""
        rollout = self.rollout
        with th.no_grad():
            obs = as_dict(obs_as_tensor(self._last_obs, self.device))
            starts = th.as_tensor(self._last_episode_starts, dtype=th.float32, device=self.device)
            q_values, _ = self.policy.step(obs, self._last_lstm_states, starts)
            last_values = masked_max(q_values)
        return q_lambda_returns(
            rollout.rewards,
            rollout.values,
            rollout.terminated,
            rollout.truncated,
            rollout.final_values,
            last_values,
            self.gamma,
            self.q_lambda,
        )

    def minibatches(self) -> list[th.Tensor]:
        """One pass's env groups: a random permutation of the envs split into ``n_minibatches`` parts."""
        order = th.randperm(self.n_envs, device=self.device)
        return list(th.tensor_split(order, self.n_minibatches))

    def train(self) -> None:
        """``n_epochs`` passes of minibatch updates over the current rollout."""
        rollout = self.rollout
        with self._section("Q(λ) returns"):
            returns = self.rollout_returns()
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        net = self.policy.q_net
        losses, auxiliary = [], []
        for _ in range(self.n_epochs):
            for envs in self.minibatches():
                with self._section("minibatch copies"):
                    obs = {key: value[:, envs] for key, value in rollout.observations.items()}
                    states = tuple(s[:, envs] for s in rollout.initial_states)
                    starts = rollout.episode_starts[:, envs]
                with self._section("BPTT forward"):
                    if net.auxiliary_head is None:
                        q_values, _ = net(obs, states, starts)
                        extra = 0.0
                    else:
                        q_values, predicted, target = net.q_and_auxiliary(obs, states, starts)
                        extra = F.mse_loss(predicted, target)
                        auxiliary.append(extra.item())
                    taken = q_values.gather(-1, rollout.actions[:, envs].unsqueeze(-1)).squeeze(-1)
                    loss = LOSSES[self.loss](taken, returns[:, envs]) + self.auxiliary_coef * extra
                losses.append(self._gradient_step(loss, taken.numel()))
        self.policy.set_training_mode(False)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))
        if auxiliary:
            self.logger.record("train/auxiliary_loss", float(np.mean(auxiliary)))
        self.logger.record("train/q_values", float(rollout.values.mean()))

    def dump_logs(self, iteration: int = 0) -> None:
        """SB3's rollout and time logs, and ε."""
        elapsed = max((time.time_ns() - self.start_time) / 1e9, sys.float_info.epsilon)
        self.logger.record("time/iterations", iteration, exclude="tensorboard")
        if self.ep_info_buffer:
            self.logger.record("rollout/ep_rew_mean", safe_mean([info["r"] for info in self.ep_info_buffer]))
            self.logger.record("rollout/ep_len_mean", safe_mean([info["l"] for info in self.ep_info_buffer]))
        if self.ep_success_buffer:
            self.logger.record("rollout/success_rate", safe_mean(self.ep_success_buffer))
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
        self.logger.record("time/fps", int((self.num_timesteps - self._num_timesteps_at_start) / elapsed))
        self.logger.record("time/time_elapsed", int(elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)

    # ------------------------------------------------------------ save / load
    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_last_lstm_states", "rollout"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []
