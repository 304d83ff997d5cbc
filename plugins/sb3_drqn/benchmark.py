"""DRQN against sb3-contrib's RecurrentPPO on CartPole-v1 with the velocities hidden (a memory task).

Both algorithms get the same step budget, seeds and evaluation: every ``eval_every`` environment steps,
training pauses and the greedy policy plays ``eval_episodes`` episodes on a separately seeded env. Wall time
counts training only (evaluation excluded). A run "solves" the task at the first evaluation whose mean
reward reaches ``threshold`` (450 of the maximum 500).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from sb3_drqn.drqn import DRQN

ALGORITHMS = ("drqn", "recurrent_ppo")


class CartPoleNoVelocity(gym.ObservationWrapper):
    """CartPole observing only the cart position and the pole angle (velocities hidden).

    Both are divided by their termination thresholds (2.4 and 12°), so that the episode ends when either
    leaves [-1, 1]: the same fixed scaling for every algorithm, in place of the running normalisation
    (VecNormalize) that the RL Zoo adds for RecurrentPPO.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        base = env.unwrapped
        self.scale = np.array([base.x_threshold, base.theta_threshold_radians], np.float32)
        self.observation_space = gym.spaces.Box(-2.0, 2.0, shape=(2,), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return (observation[[0, 2]] / self.scale).astype(np.float32)


def make_cartpole_no_velocity() -> gym.Env:
    """``CartPole-v1`` (500-step limit) wrapped in :class:`CartPoleNoVelocity`."""
    return CartPoleNoVelocity(gym.make("CartPole-v1"))


def linear(start: float) -> Callable[[float], float]:
    """A schedule falling linearly from ``start`` to 0 over training (SB3 passes the progress remaining)."""

    def schedule(progress_remaining: float) -> float:
        return start * progress_remaining

    return schedule


#: DRQN settings for this task, from short runs (30k–60k steps, seed 0). Whole episodes are replayed from a
#: zero state, as the agent acts: shorter windows (16 or 32 steps after an 8- or 32-step burn-in) learned as
#: fast but their greedy policy was no steadier.
DRQN_CARTPOLE: dict[str, Any] = dict(
    n_envs=8,
    learning_rate=linear(1e-3),
    batch_size=16,
    sampler="episode",
    gamma=0.99,
    n_steps=3,
    train_freq=8,
    tau=0.01,
    target_update_interval=1,
    buffer_size=2000,
    learning_starts=1000,
    exploration_initial_eps=1.0,
    exploration_final_eps=0.01,
    exploration_steps=10_000,
    policy_kwargs=dict(net_arch=dict(pre_lstm=[64], lstm_hidden=64, value=[64], advantage=[64])),
)

#: RecurrentPPO settings of the RL Baselines3 Zoo for CartPoleNoVel-v1 (its VecNormalize replaced by the
#: fixed scaling of :class:`CartPoleNoVelocity`).
RECURRENT_PPO_CARTPOLE: dict[str, Any] = dict(
    n_envs=8,
    n_steps=32,
    batch_size=256,
    gae_lambda=0.8,
    gamma=0.98,
    n_epochs=20,
    ent_coef=0.0,
    learning_rate=linear(1e-3),
    clip_range=linear(0.2),
    policy_kwargs=dict(
        ortho_init=False,
        activation_fn=nn.ReLU,
        lstm_hidden_size=64,
        enable_critic_lstm=True,
        net_arch=dict(pi=[64], vf=[64]),
    ),
)


@dataclass
class RunResult:
    """One algorithm trained with one seed."""

    algorithm: str
    seed: int
    steps: int  #: environment steps trained
    mean_reward: float  #: final evaluation
    std_reward: float
    train_seconds: float  #: wall time of training only
    solved_at: int | None  #: steps at the first evaluation reaching the threshold, None if none did
    curve: list[tuple[int, float]] = field(default_factory=list)  #: (steps, mean reward) of every evaluation


def make_model(algorithm: str, seed: int, overrides: dict[str, Any] | None = None) -> BaseAlgorithm:
    """A fresh DRQN or RecurrentPPO with the benchmark's settings (``overrides`` replace some of them)."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"Unknown algorithm {algorithm!r}; use one of {ALGORITHMS}.")
    settings = dict(DRQN_CARTPOLE if algorithm == "drqn" else RECURRENT_PPO_CARTPOLE)
    settings.update(overrides or {})
    env = make_vec_env(make_cartpole_no_velocity, n_envs=settings.pop("n_envs"), seed=seed)
    if algorithm == "drqn":
        return DRQN("MlpLstmPolicy", env, seed=seed, device="cpu", **settings)
    return RecurrentPPO("MlpLstmPolicy", env, seed=seed, device="cpu", **settings)


class _PeriodicEvaluation(BaseCallback):
    """Evaluate the greedy policy whenever training passes a multiple of ``every`` steps, and at the end."""

    def __init__(self, eval_env: VecEnv, every: int, episodes: int, on_eval: Callable[[int, float], None] | None):
        super().__init__()
        self.eval_env, self.every, self.episodes, self.on_eval = eval_env, every, episodes, on_eval
        self.curve: list[tuple[int, float]] = []
        self.final = (0.0, 0.0)
        self.seconds = 0.0  # time spent evaluating, left out of the training time
        self._next = every

    def _evaluate(self) -> None:
        start = time.perf_counter()
        self.final = evaluate_policy(self.model, self.eval_env, n_eval_episodes=self.episodes, deterministic=True)
        self.seconds += time.perf_counter() - start
        self.curve.append((self.num_timesteps, float(self.final[0])))
        if self.on_eval is not None:
            self.on_eval(self.num_timesteps, float(self.final[0]))

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            self._evaluate()
        return True

    def _on_training_end(self) -> None:
        if not self.curve or self.curve[-1][0] != self.num_timesteps:
            self._evaluate()


def run(
    algorithm: str,
    total_timesteps: int,
    seed: int = 0,
    eval_every: int = 10_000,
    eval_episodes: int = 20,
    threshold: float = 450.0,
    overrides: dict[str, Any] | None = None,
    on_eval: Callable[[int, float], None] | None = None,
) -> RunResult:
    """Train one algorithm on hidden-velocity CartPole, evaluating every ``eval_every`` steps and at the end.

    Parameters
    ----------
    algorithm
        ``drqn`` or ``recurrent_ppo``.
    total_timesteps
        Step budget (one ``learn`` call, so that learning-rate and exploration schedules span all of it).
    seed
        Seeds the model, its training envs and (offset by 10 000) the evaluation env.
    eval_every, eval_episodes
        Evaluation period in steps and episodes per evaluation (greedy actions).
    threshold
        Mean reward that counts as solved.
    overrides
        Settings replacing those of :data:`DRQN_CARTPOLE` / :data:`RECURRENT_PPO_CARTPOLE`.
    on_eval
        Called with (steps, mean reward) after every evaluation (for progress display).
    """
    model = make_model(algorithm, seed, overrides)
    eval_env = make_vec_env(make_cartpole_no_velocity, n_envs=1, seed=seed + 10_000)
    evaluation = _PeriodicEvaluation(eval_env, eval_every, eval_episodes, on_eval)
    start = time.perf_counter()
    model.learn(total_timesteps, callback=evaluation)
    train_seconds = time.perf_counter() - start - evaluation.seconds
    solved_at = next((steps for steps, mean in evaluation.curve if mean >= threshold), None)
    mean, std = evaluation.final
    return RunResult(
        algorithm,
        seed,
        model.num_timesteps,
        float(mean),
        float(std),
        train_seconds,
        solved_at,
        evaluation.curve,
    )
