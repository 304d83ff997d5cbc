"""DRQN: a recurrent dueling (Double) DQN trained on whole-episode replay, on SB3's off-policy base class.

How the LSTM state travels follows sb3-contrib's RecurrentPPO: the algorithm keeps ``_last_lstm_states`` for
its training envs and resets an env's state where ``_last_episode_starts`` is set; ``predict(obs, state,
episode_start, deterministic)`` takes and returns the state the same way. Replayed sequences start from a zero
state, or with ``stored_state=True`` from the state the agent acted with (R2D2), optionally warmed up by burn-in
steps (see :mod:`sb3_drqn.buffers`).
"""

from __future__ import annotations

import io
import pathlib
from typing import Any, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.save_util import load_from_pkl
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import obs_as_tensor, polyak_update
from stable_baselines3.common.vec_env import VecEnv
from torch.nn import functional as F

from sb3_drqn.buffers import SAMPLERS, EpisodeBatch, EpisodeReplayBuffer
from sb3_drqn.common import RecurrentQMixin, checked_env
from sb3_drqn.policies import RecurrentDuelingQPolicy, reset_states

SelfDRQN = TypeVar("SelfDRQN", bound="DRQN")

LOSSES = {"huber": F.smooth_l1_loss, "mse": F.mse_loss}


class DRQN(RecurrentQMixin, OffPolicyAlgorithm):
    """Deep Recurrent Q-Network with a dueling head, Double DQN, n-step returns and episode replay.

    Parameters
    ----------
    policy
        ``"MlpLstmPolicy"`` / ``"MultiInputLstmPolicy"`` (both :class:`RecurrentDuelingQPolicy`) or a class.
    env
        Gymnasium env, VecEnv (any ``n_envs``) or registered id.
    learning_rate
        Adam learning rate (float or schedule of the remaining progress).
    buffer_size
        Episodes kept per replay memory.
    learning_starts
        Environment steps before the first gradient step.
    min_episodes
        Episodes each replay memory must hold before the first gradient step (the paper: 48).
    batch_size
        Sequences per gradient step (the paper: 16).
    sampler, max_len, burn_in
        How sequences are drawn: ``tail`` (the paper's, L uniform in 1..max_len), ``window`` (up to max_len
        steps after up to ``burn_in`` untrained steps, every stored step equally often) or ``episode``; see
        :mod:`sb3_drqn.buffers`.
    stored_state
        Store the acting LSTM state with every step and replay each sequence from the stored state of its first
        step (online and target network alike), R2D2-style; False replays from zeros.
    success_fraction
        None: one replay memory. A float: separate memories for successful and unsuccessful episodes
        (``info["is_success"]`` at the episode's end) and this fraction of each batch successful (the paper:
        0.5).
    tau
        Target update coefficient: 1 copies the online network (hard update), < 1 is a Polyak (soft) update.
    gamma
        Discount (the paper: 1.0).
    train_freq
        Environment steps (summed over all envs) per ``gradient_steps`` gradient steps (the paper: 25 and 1).
    gradient_steps
        Gradient steps each ``train_freq`` environment steps.
    target_update_interval
        Gradient steps between target updates (the paper: 200, with ``tau=1``).
    n_steps
        n of the n-step return.
    double_q
        Choose the bootstrap action with the online network (Double DQN) instead of the target's max.
    loss
        ``"huber"`` or ``"mse"``.
    max_grad_norm
        Gradient-norm clipping; None for none.
    exploration_initial_eps, exploration_final_eps, exploration_steps
        ε decays linearly from the first to the second over this many environment steps (the paper: 0.1,
        0.001, 100k).
    policy_kwargs
        Arguments of the policy (``net_arch``, ``action_mask_key``, ``advantage_extra_key``, ``input_noise``,
        ``input_dropout``, ...).
    stats_window_size, tensorboard_log, verbose, seed, device
        As in every SB3 algorithm; ``device="auto"`` trains on the GPU when there is one.
    """

    policy: RecurrentDuelingQPolicy
    replay_buffer: EpisodeReplayBuffer

    def __init__(
        self,
        policy: str | type[RecurrentDuelingQPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-4,
        buffer_size: int = 7500,
        learning_starts: int = 0,
        min_episodes: int = 1,
        batch_size: int = 16,
        sampler: str = "tail",
        max_len: int = 30,
        burn_in: int = 0,
        stored_state: bool = False,
        success_fraction: float | None = None,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int = 25,
        gradient_steps: int = 1,
        target_update_interval: int = 200,
        n_steps: int = 1,
        double_q: bool = True,
        loss: str = "huber",
        max_grad_norm: float | None = 10.0,
        exploration_initial_eps: float = 0.1,
        exploration_final_eps: float = 0.001,
        exploration_steps: int = 100_000,
        policy_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        env = checked_env(env, verbose, "DRQN")
        if sampler not in SAMPLERS:
            raise ValueError(f"sampler={sampler!r} is unknown; use one of {SAMPLERS}.")
        if loss not in LOSSES:
            raise ValueError(f"loss={loss!r} is unknown; use one of {sorted(LOSSES)}.")
        if not isinstance(train_freq, int) or train_freq < 1:
            raise ValueError(f"train_freq must be a positive number of environment steps, not {train_freq!r}.")
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            n_steps=n_steps,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            support_multi_env=True,
            seed=seed,
            sde_support=False,
            supported_action_spaces=(spaces.Discrete,),
        )
        self.min_episodes = min_episodes
        self.sampler = sampler
        self.max_len = max_len
        self.burn_in = burn_in
        self.stored_state = stored_state
        self.success_fraction = success_fraction
        self.target_update_interval = target_update_interval
        self.double_q = double_q
        self.loss = loss
        self.max_grad_norm = max_grad_norm
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.exploration_steps = exploration_steps
        self.exploration_rate = exploration_initial_eps
        self._last_lstm_states: tuple[th.Tensor, th.Tensor] | None = None
        self._steps_since_train = 0  # environment steps not yet paid for with gradient steps
        self.gradient_samples = 0
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.policy = self.policy_class(
            self.observation_space, self.action_space, self.lr_schedule, **self.policy_kwargs
        )
        self.policy = self.policy.to(self.device)
        self.replay_buffer = EpisodeReplayBuffer(
            self.observation_space,
            self.action_space,
            n_envs=self.n_envs,
            capacity=self.buffer_size,
            gamma=self.gamma,
            n_steps=self.n_steps,
            success_fraction=self.success_fraction,
            min_episodes=self.min_episodes,
            seed=self.seed,
            lstm_state_shape=self.policy.q_net.lstm_state_shape if self.stored_state else None,
        )
        self._update_exploration_rate()

    def _start_fresh_episodes(self) -> None:
        super()._start_fresh_episodes()
        self.replay_buffer.reset_in_progress()  # nothing of the unfinished episodes may be stored

    # ------------------------------------------------------------------ acting
    def collect_rollouts(  # type: ignore[override]
        self, env: VecEnv, callback: BaseCallback, log_interval: int | None = None
    ) -> bool:
        """Step the envs ε-greedily until ``train_freq`` env steps are due; False when a callback stops."""
        self.policy.set_training_mode(False)
        callback.on_rollout_start()
        while self._steps_since_train < self.train_freq:
            with th.no_grad():
                obs_tensor = obs_as_tensor(self._last_obs, self.device)
                starts = th.as_tensor(self._last_episode_starts, dtype=th.float32, device=self.device)
                stored = None  # with stored_state: the state this step acts on (act() resets it the same way)
                if self.stored_state:
                    stored = tuple(s.cpu().numpy() for s in reset_states(self._last_lstm_states, starts))
                actions, self._last_lstm_states = self.policy.act(
                    obs_tensor, self._last_lstm_states, starts, self.exploration_rate
                )
            actions = actions.cpu().numpy()
            new_obs, rewards, dones, infos = env.step(actions)
            self.num_timesteps += env.num_envs
            self._steps_since_train += env.num_envs

            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            self.replay_buffer.add(self._last_obs, actions, rewards, dones, infos, stored)
            self._last_obs = new_obs
            self._last_episode_starts = dones
            self._update_current_progress_remaining(self.num_timesteps, self._total_timesteps)
            self._update_exploration_rate()
            for done in dones:
                if done:
                    self._episode_num += 1
                    if log_interval is not None and self._episode_num % log_interval == 0:
                        self.dump_logs()
        callback.on_rollout_end()
        return True

    def learn(
        self: SelfDRQN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DRQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfDRQN:
        """Train for ``total_timesteps`` env steps (with ``reset_num_timesteps=False``: continue the run)."""
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        assert self.env is not None
        while self.num_timesteps < total_timesteps:
            if not self.collect_rollouts(self.env, callback, log_interval):
                break
            due = self._steps_since_train // self.train_freq
            self._steps_since_train -= due * self.train_freq
            if self.num_timesteps > self.learning_starts and self.replay_buffer.ready():
                self.train(gradient_steps=due * self.gradient_steps, batch_size=self.batch_size)
        callback.on_training_end()
        return self

    # ---------------------------------------------------------------- learning
    def td_targets(self, batch: EpisodeBatch, online_q: th.Tensor) -> th.Tensor:
        """n-step TD targets ``(seq_len, batch)`` of a sampled batch.

        Parameters
        ----------
        batch
            The sampled sequences.
        online_q
            Q-values of the online network on ``batch`` (used to choose the bootstrap action with Double DQN).
        """
        with th.no_grad():
            target_q, _ = self.policy.q_net_target(batch.observations, batch.initial_states)
            if self.double_q:
                best = online_q.detach().argmax(dim=-1, keepdim=True)
                next_values = target_q.gather(-1, best).squeeze(-1)
            else:
                next_values = target_q.max(dim=-1).values
            # A state whose actions are all masked has no value (its discount is 0 anyway).
            next_values = th.where(th.isfinite(next_values), next_values, th.zeros_like(next_values))
            bootstrap = next_values.gather(0, batch.bootstrap_index)
            return batch.returns + batch.bootstrap_discounts * bootstrap

    def loss_of(self, batch: EpisodeBatch) -> th.Tensor:
        """TD loss averaged over the trained steps of ``batch`` (burn-in and padding are left out)."""
        q_values, _ = self.policy.q_net(batch.observations, batch.initial_states)
        targets = self.td_targets(batch, q_values)
        taken = q_values.gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1)
        return LOSSES[self.loss](taken[batch.loss_mask], targets[batch.loss_mask])

    def train(self, gradient_steps: int, batch_size: int = 16) -> None:
        """Do ``gradient_steps`` gradient steps on sampled sequences; update the target net on schedule."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        losses = []
        for _ in range(gradient_steps):
            batch = self.replay_buffer.sample(batch_size, self.sampler, self.max_len, self.burn_in, self.device)
            losses.append(self._gradient_step(self.loss_of(batch), int(batch.loss_mask.sum())))
            if self._n_updates % self.target_update_interval == 0:
                polyak_update(self.policy.q_net.parameters(), self.policy.q_net_target.parameters(), self.tau)
        self.policy.set_training_mode(False)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))

    def dump_logs(self) -> None:
        """SB3's rollout and time logs plus ε and the replay memory sizes."""
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
        for name, size in zip(("successful", "unsuccessful"), self.replay_buffer.sizes(), strict=False):
            label = "episodes" if self.success_fraction is None else f"{name}_episodes"
            self.logger.record(f"replay/{label}", size)
        super().dump_logs()

    # ------------------------------------------------------------ save / load
    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_last_lstm_states"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []

    def load_replay_buffer(self, path: str | pathlib.Path | io.BufferedIOBase, truncate_last_traj: bool = True) -> None:
        """Load an episode replay saved by :meth:`save_replay_buffer` (unfinished episodes are dropped)."""
        buffer = load_from_pkl(path, self.verbose)
        if not isinstance(buffer, EpisodeReplayBuffer):
            raise ValueError(f"{path} does not hold an EpisodeReplayBuffer but a {type(buffer).__name__}.")
        buffer.reset_in_progress()
        self.replay_buffer = buffer
