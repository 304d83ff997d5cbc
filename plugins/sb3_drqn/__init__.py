"""sb3_drqn: recurrent dueling Q-learning for Stable-Baselines3, usable with any Gymnasium env.

Two algorithms share one recurrent dueling Q policy: :class:`DRQN` (episode replay, target network) and
:class:`PQN` (many envs, Q(λ) rollouts, no replay, no target network).

>>> from sb3_drqn import DRQN, PQN
>>> from stable_baselines3.common.env_util import make_vec_env
>>> model = DRQN("MlpLstmPolicy", "CartPole-v1", sampler="window", max_len=20, burn_in=5).learn(10_000)
>>> model = PQN("MlpLstmPolicy", make_vec_env("CartPole-v1", 32), policy_kwargs={"layer_norm": True}).learn(10_000)

See :class:`DRQN` and :class:`PQN` for the hyperparameters, :mod:`sb3_drqn.policies` for the network and
:mod:`sb3_drqn.buffers` for the episode replay and its samplers, :mod:`sb3_drqn.wrappers` for the previous action
as an input.
"""

from sb3_drqn.buffers import EpisodeBatch, EpisodeReplayBuffer
from sb3_drqn.common import load_with_full_observations
from sb3_drqn.drqn import DRQN
from sb3_drqn.policies import RecurrentDuelingQNetwork, RecurrentDuelingQPolicy
from sb3_drqn.pqn import PQN
from sb3_drqn.wrappers import PREVIOUS_ACTION_KEY, VecPreviousAction

MlpLstmPolicy = MultiInputLstmPolicy = RecurrentDuelingQPolicy

__all__ = [
    "DRQN",
    "EpisodeBatch",
    "EpisodeReplayBuffer",
    "MlpLstmPolicy",
    "MultiInputLstmPolicy",
    "PQN",
    "PREVIOUS_ACTION_KEY",
    "RecurrentDuelingQNetwork",
    "RecurrentDuelingQPolicy",
    "VecPreviousAction",
    "load_with_full_observations",
]
