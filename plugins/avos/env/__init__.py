"""The search task as environments over a feature store: :class:`SearchEnv` (Gymnasium, registered as
``avos/Search-v0``) and :class:`SearchVecEnv` (many episodes at once, stable-baselines3 ``VecEnv``)."""

import gymnasium

from avos.env.lookup import LookupTables, expand_observation
from avos.env.rules import ACTION_NAMES, NUM_ACTIONS, EnvConfig, Rewards
from avos.env.search_env import SearchEnv
from avos.env.tables import SearchTables, load_tables, load_validation_tables
from avos.env.tasks import Task
from avos.env.vec_env import SearchVecEnv

ENV_ID = "avos/Search-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point="avos.env.search_env:SearchEnv")

__all__ = [
    "ACTION_NAMES",
    "ENV_ID",
    "NUM_ACTIONS",
    "EnvConfig",
    "LookupTables",
    "Rewards",
    "SearchEnv",
    "SearchTables",
    "SearchVecEnv",
    "Task",
    "expand_observation",
    "load_tables",
    "load_validation_tables",
]
