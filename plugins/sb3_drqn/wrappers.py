"""``VecPreviousAction``: each observation gains the action that led to it, one-hot (zeros at an episode's start).

A recurrent agent that sees only observations cannot tell "I just turned left" from "I just turned right" when
both show the same view, and a greedy one easily settles into undoing its last move forever (left, right, left,
...). R2D2 and its successors feed the previous action into the LSTM for this reason; with this wrapper the
network gets it as one more Dict key (a Box of ``n_actions`` zeros and ones, encoded like any other key).

A non-Dict observation becomes ``{"obs": observation, "previous_action": one_hot}``. To act outside the wrapper
(``predict`` on observations of your own), add the key the same way: zeros on the first step of an episode,
then the one-hot of the action taken.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sb3_drqn.policies import SINGLE_KEY, as_dict

#: The observation key the wrapper adds.
PREVIOUS_ACTION_KEY = "previous_action"


def previous_action_space(observation_space: spaces.Space, n_actions: int) -> spaces.Dict:
    """``observation_space`` as a Dict with the :data:`PREVIOUS_ACTION_KEY` Box of ``n_actions`` added."""
    is_dict = isinstance(observation_space, spaces.Dict)
    parts = dict(observation_space.spaces) if is_dict else {SINGLE_KEY: observation_space}
    if PREVIOUS_ACTION_KEY in parts:
        raise ValueError(f"The observation space already has a key {PREVIOUS_ACTION_KEY!r}; wrap the env only once.")
    parts[PREVIOUS_ACTION_KEY] = spaces.Box(0.0, 1.0, shape=(n_actions,), dtype=np.float32)
    return spaces.Dict(parts)


def one_hot(actions: np.ndarray | None, n_actions: int, n_envs: int) -> np.ndarray:
    """``(n_envs, n_actions)`` float32 one-hot rows of ``actions``; all zeros for None or a negative action."""
    rows = np.zeros((n_envs, n_actions), np.float32)
    if actions is not None:
        actions = np.asarray(actions).reshape(-1)
        taken = actions >= 0
        rows[np.flatnonzero(taken), actions[taken]] = 1.0
    return rows


class VecPreviousAction(VecEnvWrapper):
    """Add the previous action (one-hot) to every observation of a VecEnv with a Discrete action space.

    Parameters
    ----------
    venv
        The VecEnv to wrap; auto-reset and ``infos[i]["terminal_observation"]`` as SB3 has them.
    """

    def __init__(self, venv: VecEnv):
        if not isinstance(venv.action_space, spaces.Discrete):
            raise ValueError(f"VecPreviousAction needs a Discrete action space, not {venv.action_space}.")
        self.n_actions = int(venv.action_space.n)
        super().__init__(venv, observation_space=previous_action_space(venv.observation_space, self.n_actions))
        self._actions: np.ndarray | None = None

    def _with(self, obs: VecEnvObs | Any, previous: np.ndarray) -> dict[str, np.ndarray]:
        return {**as_dict(obs), PREVIOUS_ACTION_KEY: previous}

    def reset(self) -> dict[str, np.ndarray]:
        obs = self.venv.reset()
        self.reset_infos = self.venv.reset_infos
        return self._with(obs, one_hot(None, self.n_actions, self.num_envs))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        previous = one_hot(self._actions, self.n_actions, self.num_envs)
        for i in np.flatnonzero(dones):
            final = infos[i].get("terminal_observation")
            if final is not None:  # the episode's last observation, reached by this action
                infos[i] = {**infos[i], "terminal_observation": self._with(final, previous[i].copy())}
            previous[i] = 0.0  # obs[i] is the first of a new episode
        self.reset_infos = self.venv.reset_infos
        return self._with(obs, previous), rewards, dones, infos
