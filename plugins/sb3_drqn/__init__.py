"""sb3_drqn: a recurrent dueling DQN (DRQN) for Stable-Baselines3, usable with any Gymnasium env.

>>> from sb3_drqn import DRQN
>>> model = DRQN("MlpLstmPolicy", "CartPole-v1", sampler="window", max_len=20, burn_in=5).learn(10_000)

See :class:`DRQN` for the hyperparameters, :mod:`sb3_drqn.policies` for the network and
:mod:`sb3_drqn.buffers` for the episode replay and its samplers, :mod:`sb3_drqn.wrappers` for the previous action
as an input.
"""

from sb3_drqn.buffers import EpisodeBatch, EpisodeReplayBuffer
from sb3_drqn.drqn import DRQN
from sb3_drqn.policies import RecurrentDuelingQNetwork, RecurrentDuelingQPolicy
from sb3_drqn.wrappers import PREVIOUS_ACTION_KEY, VecPreviousAction

MlpLstmPolicy = MultiInputLstmPolicy = RecurrentDuelingQPolicy

__all__ = [
    "DRQN",
    "EpisodeBatch",
    "EpisodeReplayBuffer",
    "MlpLstmPolicy",
    "MultiInputLstmPolicy",
    "PREVIOUS_ACTION_KEY",
    "RecurrentDuelingQNetwork",
    "RecurrentDuelingQPolicy",
    "VecPreviousAction",
]
