"""Agent inputs beyond the paper's, as observation keys that wrappers add (named variants, not the paper's inputs).

- ``target`` (:data:`TARGET_KEY`): the target's own row of the ``objects`` matrix (is-target flag, box centre,
  box size, confidence: 5 floats), so that a network can feed it straight into its advantage stream instead of
  finding it only through pooling over all 33 rows. A function of the observation alone.
- ``visited`` (:data:`VISITED_KEY`): for each of the six moves, 1 when it leads to a pose already visited in this
  episode (an impossible move leads back to the current pose, so it counts as visited), and how often the current
  pose has been seen, ``min(count, 10) / 10``: 7 floats. It needs the episode's history, which
  :class:`VisitCounts` keeps per episode slot.
- ``auxiliary`` (:data:`AUXILIARY_KEY`): no input but training labels that the training scans provide, for an
  auxiliary head on the recurrent state: whether the target is declarable here (0/1), and the fewest actions to a
  correct declaration, ``min(d, 20) / 20`` (1 when none is reachable). The network never reads it (its Q-values
  do not depend on it); the evaluation's one-by-one agent gets zeros there.

:class:`VecAgentInputs` adds any of them to a :class:`~avos.env.SearchVecEnv`'s observations; the evaluation's
one-episode-at-a-time agent uses :func:`target_row` and :class:`VisitCounts` directly, so both paths compute the
same inputs.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from avos.dataset.instances import INSTANCE_IDS, NUM_INSTANCES
from avos.env.rules import DECLARE, NUM_ACTIONS

TARGET_KEY = "target"
VISITED_KEY = "visited"
AUXILIARY_KEY = "auxiliary"
AUXILIARY_STEPS = 20  # distances are capped here: beyond, "far"
MOVES = [a for a in range(NUM_ACTIONS) if a != DECLARE]
VISIT_SCALE = 10  # counts above this read as "seen many times"


def target_row(objects: np.ndarray) -> np.ndarray:
    """The target's row of ``objects`` ``[..., 33, 5]`` (the row whose is-target flag, column 0, is set): [..., 5]."""
    row = objects[..., 0].argmax(axis=-1)
    return np.take_along_axis(objects, row[..., None, None], axis=-2)[..., 0, :]


class VisitCounts:
    """How often each slot's episode has been at each pose, and the ``visited`` input that follows from it.

    Parameters
    ----------
    next_pose
        Int64 [N * 7]: the pose each action leads to (:class:`~avos.env.tables.SearchTables`' ``next_pose``).
    n_slots
        Episodes kept apart.
    """

    def __init__(self, next_pose: np.ndarray, n_slots: int):
        self.next_pose = next_pose.reshape(-1, NUM_ACTIONS)[:, MOVES]
        self.counts = np.zeros((n_slots, len(self.next_pose)), dtype=np.uint8)
        self._slots = np.arange(n_slots)

    def restart(self, slots: np.ndarray) -> None:
        """Forget the history of ``slots`` (their episodes start afresh)."""
        self.counts[slots] = 0

    def visit(self, poses: np.ndarray) -> None:
        """Every slot is at ``poses`` [n_slots] now."""
        seen = self.counts[self._slots, poses]
        self.counts[self._slots, poses] = np.minimum(seen.astype(np.int64) + 1, 255)

    def features(self, poses: np.ndarray, slots: np.ndarray | None = None) -> np.ndarray:
        """Float32 [len(poses), 7]: the ``visited`` input of ``slots`` (all by default) at ``poses``."""
        slots = self._slots if slots is None else slots
        ahead = self.counts[slots[:, None], self.next_pose[poses]] > 0
        here = np.minimum(self.counts[slots, poses], VISIT_SCALE) / VISIT_SCALE
        return np.concatenate([ahead, here[:, None]], axis=1).astype(np.float32)


def auxiliary_labels(tables, poses: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Float32 [n, 2]: the ``auxiliary`` labels of targets ``rows`` at ``poses`` (global images of ``tables``)."""
    flat = poses * NUM_INSTANCES + rows
    distance = tables.shortest[flat].astype(np.float64)
    distance[distance < 0] = AUXILIARY_STEPS
    far = np.minimum(distance, AUXILIARY_STEPS) / AUXILIARY_STEPS
    return np.stack([tables.declarable[flat], far], axis=1).astype(np.float32)


def input_spaces(target: bool, visited: bool, auxiliary: bool = False) -> dict[str, spaces.Box]:
    """The observation keys the inputs add, with their spaces."""
    added = {}
    if target:
        added[TARGET_KEY] = spaces.Box(-np.inf, np.inf, shape=(5,), dtype=np.float32)
    if visited:
        added[VISITED_KEY] = spaces.Box(0.0, 1.0, shape=(len(MOVES) + 1,), dtype=np.float32)
    if auxiliary:
        added[AUXILIARY_KEY] = spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
    return added


class VecAgentInputs(VecEnvWrapper):
    """Add the ``target``, ``visited`` and ``auxiliary`` keys to a SearchVecEnv's observations (also to
    ``infos[i]["terminal_observation"]``).

    Parameters
    ----------
    venv
        A :class:`~avos.env.SearchVecEnv` (not wrapped: the wrapper reads its poses and targets).
    target, visited, auxiliary
        Which keys to add.
    """

    def __init__(self, venv: VecEnv, target: bool = False, visited: bool = False, auxiliary: bool = False):
        self.target, self.visited, self.auxiliary = target, visited, auxiliary
        space = spaces.Dict({**venv.observation_space.spaces, **input_spaces(target, visited, auxiliary)})
        super().__init__(venv, observation_space=space)
        self.tables = venv.tables
        self.visits = VisitCounts(venv.tables.next_pose, venv.num_envs) if visited else None

    def _with(self, obs: dict, poses: np.ndarray, rows: np.ndarray, slots: np.ndarray | None = None) -> dict:
        extra = {}
        if self.target:
            extra[TARGET_KEY] = target_row(obs["objects"])
        if self.visited:
            extra[VISITED_KEY] = self.visits.features(poses, slots)
        if self.auxiliary:
            extra[AUXILIARY_KEY] = auxiliary_labels(self.tables, poses, rows)
        return {**obs, **extra}

    def reset(self) -> dict:
        obs = self.venv.reset()
        self.reset_infos = self.venv.reset_infos
        if self.visited:
            self.visits.restart(np.arange(self.num_envs))
            self.visits.visit(self.venv.poses)
        return self._with(obs, self.venv.poses, self.venv.target_rows)

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones)
        # the ended slots have moved on to new episodes: their last poses and targets are in their infos
        last, rows = self.venv.poses.copy(), self.venv.target_rows.copy()
        for i in ended.tolist():
            last[i] = self.tables.image_index(self.tables.scan_index(infos[i]["scan"]), infos[i]["image"])
            rows[i] = INSTANCE_IDS[infos[i]["target"]] - 1
        if self.visited:  # this step's poses count, the ended slots' last ones before their histories go
            self.visits.visit(last)
        for i in ended.tolist():
            one = {k: v[None] for k, v in infos[i]["terminal_observation"].items()}
            added = self._with(one, last[[i]], rows[[i]], np.array([i]))
            infos[i] = {**infos[i], "terminal_observation": {k: v[0] for k, v in added.items()}}
        if self.visited and ended.size:
            self.visits.restart(ended)
            self.visits.counts[ended, self.venv.poses[ended]] = 1  # the new episodes' start poses
        self.reset_infos = self.venv.reset_infos
        return self._with(obs, self.venv.poses, self.venv.target_rows), rewards, dones, infos
