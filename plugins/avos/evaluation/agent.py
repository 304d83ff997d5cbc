"""The trained agent as an evaluation policy: method ``ours:RUN`` (greedy DRQN or PQN, LSTM state kept per
episode)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from avos import AvosError
from avos.env import EnvConfig, SearchTables, Task
from avos.env.inputs import AUXILIARY_KEY, TARGET_KEY, VISITED_KEY, VisitCounts, target_row
from avos.env.play import BatchPolicy
from avos.env.rules import DECLARE, NUM_ACTIONS


def agent_files(run: Path) -> tuple[Path, Path]:
    """The model file and the run folder (config, ``run.json``) of ``ours:RUN``: ``RUN/model.zip``, or a seed
    folder's ``best.zip`` with its parent's config."""
    if (run / "model.zip").is_file():
        return run / "model.zip", run
    if (run / "best.zip").is_file() and (run.parent / "config.yaml").is_file():
        return run / "best.zip", run.parent
    raise AvosError(
        f"{run / 'model.zip'}: no trained model; give a run folder written by `avos train` (ours:RUN) or one of "
        "its seed folders (ours:RUN/seed_0)."
    )


class DrqnPolicy:
    """Greedy actions of the agent saved in ``RUN/model.zip``, its LSTM state carried through the episode.

    An agent trained on index observations (``train.observation: index``) is loaded as one that takes the
    embeddings themselves, so it runs on any store of its embedding width.

    ``wants_to_declare`` feeds the observation through the network too (the state moves on) and is true
    when the greedy action is ``declare``. With a ``declare_margin``, ``declare`` is the greedy action only when
    its Q-value beats every other action's by that much (the plain argmax, the paper's rule, at 0). An agent
    trained with its previous action as an input (``net.previous_action``) gets the move that brought the robot to
    its pose: its own choice, or the oracle's in the termination protocol; one trained with the target's row or
    the visited poses as inputs gets them as :class:`~avos.env.inputs.VecAgentInputs` computes them in training.

    Parameters
    ----------
    run
        The training run folder (holding ``model.zip``, the kept seed, and ``config.yaml``), or one of its seed
        folders ``RUN/seed_K`` (that seed's ``best.zip``).
    tables
        The store the agent will see; its embedding width must match the model's.
    declare_margin
        How much ``declare``'s Q-value must beat the best other action's, in the env's reward units (negative:
        declares more readily).
    """

    def __init__(self, run: Path, tables: SearchTables, declare_margin: float = 0.0):
        # torch loads only when the agent is evaluated
        from sb3_drqn import load_with_full_observations
        from sb3_drqn.wrappers import PREVIOUS_ACTION_KEY, one_hot

        from avos.training import declare_bias, run_algorithm

        path, root = agent_files(Path(run))
        self.name = f"ours:{run}"
        run_info = root / "run.json"
        trained_on = json.loads(run_info.read_text()).get("proposals") if run_info.is_file() else None
        store_proposals = tables.info.get("proposals")
        if trained_on and trained_on != store_proposals:
            raise AvosError(
                f"{run_info}: the agent was trained on {trained_on!r} proposals, the store {tables.path} holds "
                f"{store_proposals!r}; evaluate each agent on a store of its own proposal type (the paper trains one "
                "agent per type)."
            )
        width = tables.embedding_dim
        self.model = load_with_full_observations(run_algorithm(root), path, {"view": width, "crop": width}, "cpu")
        space = self.model.observation_space
        want = space["view"].shape[0]
        if want != tables.embedding_dim:
            raise AvosError(
                f"{path}: the model reads embeddings of width {want}, the store {tables.path} has "
                f"{tables.embedding_dim}; evaluate on a store built with the model's embedding model."
            )
        self.declare_margin = declare_margin
        self._bias = declare_bias(self.model, declare_margin)
        self._dtypes = {key: space[key].dtype for key in space.spaces}
        self._tables = tables
        self._previous_key = PREVIOUS_ACTION_KEY if PREVIOUS_ACTION_KEY in space.spaces else None
        self._one_hot = one_hot
        self._target = TARGET_KEY in space.spaces
        self._visits = VisitCounts(tables.next_pose, 1) if VISITED_KEY in space.spaces else None
        self._auxiliary = (
            np.zeros((1, *space[AUXILIARY_KEY].shape), np.float32) if AUXILIARY_KEY in space.spaces else None
        )
        self.reset({}, np.random.default_rng())

    def reset(self, info: dict, rng: np.random.Generator) -> None:
        self._state, self._start = None, True
        self._pose, self._chosen = -1, -1  # the pose it last acted at, and the action it chose there
        if self._visits is not None:
            self._visits.restart(np.array([0]))

    def _pose_of(self, info: dict) -> int:
        return self._tables.image_index(self._tables.scan_index(info["scan"]), info["image"])

    def _previous_action(self, pose: int) -> int:
        """The move from the last pose to ``pose``: the chosen one if it leads there, else the one that does."""
        if self._start:
            return -1
        reached = self._tables.next_pose[self._pose * NUM_ACTIONS : (self._pose + 1) * NUM_ACTIONS]
        if reached[self._chosen] == pose:
            return self._chosen
        return int(np.flatnonzero(reached == pose)[0])

    def act(self, obs: dict, info: dict) -> int:
        batch = {key: np.asarray(value, dtype=self._dtypes[key])[None] for key, value in obs.items()}
        pose = self._pose_of(info)
        if self._previous_key is not None:
            batch[self._previous_key] = self._one_hot(np.array([self._previous_action(pose)]), NUM_ACTIONS, 1)
        if self._target:
            batch[TARGET_KEY] = target_row(batch["objects"])
        if self._visits is not None:
            self._visits.visit(np.array([pose]))
            batch[VISITED_KEY] = self._visits.features(np.array([pose]))
        if self._auxiliary is not None:  # training labels: never read by the network, zeros here
            batch[AUXILIARY_KEY] = self._auxiliary
        self._pose = pose
        action, self._state = self.model.predict(
            batch, self._state, episode_start=np.array([self._start]), deterministic=True, q_bias=self._bias
        )
        self._start = False
        self._chosen = int(np.asarray(action).reshape(-1)[0])
        return self._chosen

    def batch_env(self, tasks: list[Task], budget: int) -> VecEnv:
        """One slot per task, as the agent sees them (its input wrappers): for :meth:`batch_policy`, which plays
        the same episodes as ``reset``/``act`` one by one."""
        from avos.training import greedy_env

        return greedy_env(self.model, self._tables, tasks, EnvConfig(budget=budget, verify_checksums=False))

    def batch_policy(self) -> BatchPolicy:
        """The agent's greedy actions on a batch of :meth:`batch_env`'s observations, one forward pass a step."""
        from avos.training import greedy_policy

        return greedy_policy(self.model, self.declare_margin)

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        return self.act(obs, info) == DECLARE
