"""DRQN and PQN against sb3-contrib's RecurrentPPO on CartPole-v1 with the velocities hidden (a memory task).

Every algorithm gets the same seeds and evaluation: every ``eval_every`` environment steps, training pauses and
the greedy policy plays ``eval_episodes`` episodes on a separately seeded env. Each has its own step budget
(:data:`BUDGETS`: the schedules span it) and, optionally, the same wall-clock budget (``seconds``); wall time
counts training only (evaluation excluded). A run "solves" the task at the first evaluation whose mean
reward reaches ``threshold`` (450 of the maximum 500); the run records the steps and training seconds there.

The model a run reports is its best checkpoint by those periodic evaluations (as SB3's EvalCallback keeps
``best_model``), evaluated again on ``eval_episodes`` new episodes of another seed, so that the reported mean is
not the maximum it was picked by.
"""

from __future__ import annotations

import copy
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
from sb3_drqn.pqn import PQN
from sb3_drqn.wrappers import VecPreviousAction

ALGORITHMS = ("drqn", "pqn", "recurrent_ppo")

#: Step budget: the RL Baselines3 Zoo trains RecurrentPPO on CartPoleNoVel-v1 for 100k steps.
BUDGET = 100_000
#: Each algorithm's step budget: PQN collects steps several times faster, so its schedules span more of them.
BUDGETS = {"drqn": BUDGET, "pqn": 400_000, "recurrent_ppo": BUDGET}
#: Evaluation period (steps) of the benchmark and of the slow test.
EVAL_EVERY = 5_000
#: Each algorithm's evaluation period: about as often in wall-clock time.
EVAL_PERIODS = {"drqn": EVAL_EVERY, "pqn": 20_000, "recurrent_ppo": EVAL_EVERY}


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


def cartpole_envs(n_envs: int, seed: int, previous_action: bool = False) -> VecEnv:
    """``n_envs`` seeded hidden-velocity CartPoles, with the previous action observed if asked."""
    env = make_vec_env(make_cartpole_no_velocity, n_envs=n_envs, seed=seed)
    return VecPreviousAction(env) if previous_action else env


def linear(start: float) -> Callable[[float], float]:
    """A schedule falling linearly from ``start`` to 0 over training (SB3 passes the progress remaining)."""

    def schedule(progress_remaining: float) -> float:
        return start * progress_remaining

    return schedule


#: DRQN settings for this task (the benchmark's and the slow test's): R2D2-style windows of up to 40 trained steps
#: after a 20-step burn-in, replayed from the LSTM state stored while acting, 3-step Double DQN targets, a soft
#: target update. With these, seeds 0, 1 and 2 first reach 450 at 60k, 70k and 65k steps, and each one's best
#: checkpoint scores 500 on new episodes. What made it reliable is the window sampler training on every step
#: equally often: when episodes were drawn uniformly and windows kept inside them, an episode's last steps (where
#: the cart runs off the track) were trained on up to 40 times less often than its middle, and the greedy policy
#: swung by 150-300 between evaluations (seed 0's best 476, seeds 1 and 2 at most 290). Whole episodes from a
#: zero state, a 0.995 or 0.997 discount, 5- or 10-step returns, a lower learning rate, a 128-unit LSTM, inputs
#: scaled ×5, RL-Zoo-DQN-style bursts of updates and the previous action as an input did not help then.
DRQN_CARTPOLE: dict[str, Any] = dict(
    n_envs=8,
    learning_rate=linear(1e-3),
    batch_size=32,
    sampler="window",
    max_len=40,
    burn_in=20,
    stored_state=True,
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

#: PQN settings for this task: 32 envs × 32-step rollouts, 4 epochs × 4 minibatches, Q(λ = 0.65), LayerNorm,
#: rewards scaled by 0.1, the learning rate decayed linearly, ε from 1 to 0.01 over the first 30k steps.
PQN_CARTPOLE: dict[str, Any] = dict(
    n_envs=32,
    learning_rate=linear(1e-3),
    n_steps=32,
    n_epochs=4,
    n_minibatches=4,
    gamma=0.99,
    q_lambda=0.65,
    reward_scale=0.1,
    exploration_initial_eps=1.0,
    exploration_final_eps=0.01,
    exploration_steps=30_000,
    policy_kwargs=dict(layer_norm=True, net_arch=dict(pre_lstm=[64], lstm_hidden=64, value=[64], advantage=[64])),
)

SETTINGS = {"drqn": DRQN_CARTPOLE, "pqn": PQN_CARTPOLE}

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
    final_reward: float  #: mean reward of the last periodic evaluation (the model at the end of training)
    best_step: int  #: steps at the best periodic evaluation (the first of equals)
    best_reward: float  #: mean reward of the best checkpoint, evaluated again on new episodes
    best_std: float
    train_seconds: float  #: wall time of training only
    solved_at: int | None  #: steps at the first evaluation reaching the threshold, None if none did
    solved_seconds: float | None  #: training seconds at that evaluation
    curve: list[tuple[int, float]] = field(default_factory=list)  #: (steps, mean reward) of every evaluation
    seconds: list[float] = field(default_factory=list)  #: training seconds at every evaluation


def make_model(algorithm: str, seed: int, overrides: dict[str, Any] | None = None) -> BaseAlgorithm:
    """A fresh DRQN, PQN or RecurrentPPO with the benchmark's settings (``overrides`` replace some of them).

    Besides the algorithm's arguments, the settings hold ``n_envs`` and, optionally, ``previous_action`` (wrap the
    envs in :class:`~sb3_drqn.wrappers.VecPreviousAction`).
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"Unknown algorithm {algorithm!r}; use one of {ALGORITHMS}.")
    settings = dict(SETTINGS.get(algorithm, RECURRENT_PPO_CARTPOLE))
    settings.update(overrides or {})
    env = cartpole_envs(settings.pop("n_envs"), seed, settings.pop("previous_action", False))
    policy = "MultiInputLstmPolicy" if isinstance(env, VecPreviousAction) else "MlpLstmPolicy"
    model_class = {"drqn": DRQN, "pqn": PQN}.get(algorithm, RecurrentPPO)
    return model_class(policy, env, seed=seed, device="cpu", **settings)


class _PeriodicEvaluation(BaseCallback):
    """Evaluate the greedy policy whenever training passes a multiple of ``every`` steps, and at the end;
    keep a copy of the policy's weights at the best evaluation; stop at ``budget`` seconds of training."""

    def __init__(
        self,
        eval_env: VecEnv,
        every: int,
        episodes: int,
        on_eval: Callable[[int, float], None] | None,
        stop_at: float | None = None,
        budget: float | None = None,
    ):
        super().__init__()
        self.eval_env, self.every, self.episodes, self.on_eval = eval_env, every, episodes, on_eval
        self.stop_at = stop_at  # end training at the first evaluation reaching this mean, if set
        self.budget = budget  # end training after this many seconds of it, if set
        self.curve: list[tuple[int, float]] = []
        self.train_seconds: list[float] = []  # training seconds at each evaluation
        self.best_weights: dict[str, Any] | None = None
        self.seconds = 0.0  # time spent evaluating, left out of the training time
        self.started = time.perf_counter()
        self._next = every

    def training_seconds(self) -> float:
        return time.perf_counter() - self.started - self.seconds

    def _on_training_start(self) -> None:
        self.started = time.perf_counter()

    def _evaluate(self) -> None:
        self.train_seconds.append(self.training_seconds())
        start = time.perf_counter()
        mean, _ = evaluate_policy(self.model, self.eval_env, n_eval_episodes=self.episodes, deterministic=True)
        if not self.curve or mean > max(reward for _, reward in self.curve):
            self.best_weights = copy.deepcopy(self.model.policy.state_dict())
        self.seconds += time.perf_counter() - start
        self.curve.append((self.num_timesteps, float(mean)))
        if self.on_eval is not None:
            self.on_eval(self.num_timesteps, float(mean))

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            self._evaluate()
            if self.stop_at is not None and self.curve[-1][1] >= self.stop_at:
                return False
        return self.budget is None or self.training_seconds() < self.budget

    def _on_training_end(self) -> None:
        if not self.curve or self.curve[-1][0] != self.num_timesteps:
            self._evaluate()


def run(
    algorithm: str,
    total_timesteps: int | None = None,
    seed: int = 0,
    eval_every: int | None = None,
    eval_episodes: int = 20,
    threshold: float = 450.0,
    overrides: dict[str, Any] | None = None,
    on_eval: Callable[[int, float], None] | None = None,
    stop_when_solved: bool = False,
    seconds: float | None = None,
) -> RunResult:
    """Train one algorithm on hidden-velocity CartPole, evaluating every ``eval_every`` steps and at the end.

    Parameters
    ----------
    algorithm
        ``drqn``, ``pqn`` or ``recurrent_ppo``.
    total_timesteps
        Step budget (one ``learn`` call, so that learning-rate and exploration schedules span all of it); None:
        the algorithm's :data:`BUDGETS`.
    seed
        Seeds the model, its training envs, (offset by 10 000) the periodic evaluation env and (offset by
        20 000) the env the best checkpoint is evaluated on again.
    eval_every, eval_episodes
        Evaluation period in steps (None: the algorithm's :data:`EVAL_PERIODS`) and episodes per evaluation
        (greedy actions).
    threshold
        Mean reward that counts as solved.
    overrides
        Settings replacing those of :data:`DRQN_CARTPOLE` / :data:`RECURRENT_PPO_CARTPOLE`.
    on_eval
        Called with (steps, mean reward) after every evaluation (for progress display).
    stop_when_solved
        End training at the first evaluation reaching ``threshold`` (the schedules still span
        ``total_timesteps``, so the run up to there is the same as without stopping).
    seconds
        Wall-clock budget: training stops after this many seconds of it (evaluations excluded), whatever is
        left of the step budget.
    """
    model = make_model(algorithm, seed, overrides)
    previous_action = isinstance(model.get_env(), VecPreviousAction)
    eval_env = cartpole_envs(1, seed + 10_000, previous_action)
    evaluation = _PeriodicEvaluation(
        eval_env,
        eval_every or EVAL_PERIODS[algorithm],
        eval_episodes,
        on_eval,
        threshold if stop_when_solved else None,
        seconds,
    )
    model.learn(total_timesteps or BUDGETS[algorithm], callback=evaluation)
    train_seconds = evaluation.training_seconds()
    solved = next((k for k, (_, mean) in enumerate(evaluation.curve) if mean >= threshold), None)
    best_step, _ = max(evaluation.curve, key=lambda point: point[1])
    model.policy.load_state_dict(evaluation.best_weights)
    test_env = cartpole_envs(1, seed + 20_000, previous_action)
    best_mean, best_std = evaluate_policy(model, test_env, n_eval_episodes=eval_episodes, deterministic=True)
    return RunResult(
        algorithm,
        seed,
        model.num_timesteps,
        evaluation.curve[-1][1],
        best_step,
        float(best_mean),
        float(best_std),
        train_seconds,
        None if solved is None else evaluation.curve[solved][0],
        None if solved is None else evaluation.train_seconds[solved],
        evaluation.curve,
        evaluation.train_seconds,
    )
