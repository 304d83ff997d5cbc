"""One episode per task, all stepped together in a :class:`~avos.env.SearchVecEnv`: the batched way to play a
policy that acts on whole batches (a network's forward pass), with the records a one-by-one
:class:`~avos.env.SearchEnv` run would give.

Slot ``i`` plays task ``i`` once; after its episode ends the slot restarts (the VecEnv auto-resets) and what it
does then is ignored. A slot's episode therefore depends only on its own task and on the policy's action for that
slot, never on the other slots, as long as the policy's action for a slot depends only on that slot's inputs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from avos.dataset.instances import INSTANCE_IDS, NUM_INSTANCES
from avos.env.rules import DECLARE, NUM_ACTIONS

# (observations, episode starts) -> one action per slot
BatchPolicy = Callable[[dict, np.ndarray], np.ndarray]
# poses -> the move each slot's guide makes from its pose, -1 where it stops
BatchGuide = Callable[[np.ndarray], np.ndarray]


def _one_task_per_slot(venv: VecEnv, caller: str):
    """The :class:`~avos.env.SearchVecEnv` under ``venv``, or a ValueError when it has not one task per slot."""
    base = venv.unwrapped
    if base.tasks is None or len(base.tasks) != venv.num_envs:
        raise ValueError(f"{caller} needs a SearchVecEnv with one task per slot.")
    return base


def play_tasks(venv: VecEnv, policy: BatchPolicy, confidence_steps: int) -> list[dict]:
    """Play each slot's task to its episode's end.

    Parameters
    ----------
    venv
        A :class:`~avos.env.SearchVecEnv` made with ``tasks`` (one per slot: ``n_envs == len(tasks)``), or a VecEnv
        wrapper of one (e.g. ``VecPreviousAction``).
    policy
        Called once a step with the batch of observations and the episode-start flags; returns the actions.
    confidence_steps
        The target's top-box confidence is recorded at the start and after each of this many actions.

    Returns
    -------
    list of dict
        Per task: ``declared``, ``success``, ``steps``, ``reward`` (summed in step order, as floats),
        ``first_in_view`` (first step whose image shows the target, -1 if none), ``confidences``
        (``confidence_steps + 1`` values, the last one repeated after the episode's end) and ``shortest``.
    """
    base = _one_task_per_slot(venv, "play_tasks")
    tasks = base.tasks
    n = venv.num_envs
    rows = np.array([INSTANCE_IDS[t.target] - 1 for t in tasks])
    slots = np.arange(n)
    obs = venv.reset()
    infos = base.reset_infos
    shortest = [info["shortest_path"] for info in infos]
    first_in_view = np.where([info["target_in_view"] for info in infos], 0, -1)
    confidences = np.zeros((n, confidence_steps + 1))
    confidences[:, 0] = obs["objects"][slots, rows, 4]
    reward, steps = np.zeros(n), np.zeros(n, dtype=np.int64)
    declared, success = np.zeros(n, bool), np.zeros(n, bool)
    running = np.ones(n, bool)
    starts = np.ones(n, bool)
    while running.any():
        obs, rewards, dones, infos = venv.step(policy(obs, starts))
        starts = dones
        live = np.flatnonzero(running)
        steps[live] += 1
        reward[live] += rewards[live].astype(np.float64)
        # a slot still in its episode is where the env says; an ended one's last pose is in its final info
        in_view = base.tables.in_view[base.poses * NUM_INSTANCES + rows]
        for i in live.tolist():
            t = int(steps[i])
            seen = infos[i]["target_in_view"] if dones[i] else in_view[i]
            if first_in_view[i] < 0 and seen:
                first_in_view[i] = t
            if t <= confidence_steps:  # an ended slot's own last observation is its terminal one
                objects = infos[i]["terminal_observation"]["objects"] if dones[i] else obs["objects"][i]
                confidences[i, t:] = objects[rows[i], 4]
            if dones[i]:
                declared[i] = not infos[i]["TimeLimit.truncated"]
                success[i] = infos[i]["is_success"]
                running[i] = False
    return [
        {
            "declared": bool(declared[i]),
            "success": bool(success[i]),
            "steps": int(steps[i]),
            "reward": float(reward[i]),
            "first_in_view": int(first_in_view[i]),
            "confidences": confidences[i].tolist(),
            "shortest": shortest[i],
        }
        for i in range(n)
    ]


def play_guided(venv: VecEnv, policy: BatchPolicy, guide: BatchGuide) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Move each slot as ``guide`` says while asking ``policy`` at every pose whether to declare (the termination
    protocol): a slot ends when the policy's action is ``declare``, when the guide stops (-1) or at the budget.

    Parameters
    ----------
    venv
        As for :func:`play_tasks`; the policy sees the guide's moves as its previous actions (``VecPreviousAction``).
    policy
        Called once a step with the batch of observations and the episode-start flags; only ``declare`` or not
        counts.
    guide
        The guide's moves from the slots' current poses (legal moves only).

    Returns
    -------
    declared, steps, last
        Per slot: whether the policy declared, the guide's moves made, and the pose it ended at.
    """
    base = _one_task_per_slot(venv, "play_guided")
    n = venv.num_envs
    obs, starts = venv.reset(), np.ones(n, bool)
    running, declared = np.ones(n, bool), np.zeros(n, bool)
    steps, last = np.zeros(n, dtype=np.int64), base.poses.copy()
    while running.any():
        wants = policy(obs, starts) == DECLARE
        poses = base.poses.copy()
        moves = guide(poses)
        declared |= running & wants
        running &= ~wants & (moves >= 0)
        last = np.where(running, base.tables.next_pose[poses * NUM_ACTIONS + np.maximum(moves, 0)], last)
        obs, _, dones, _ = venv.step(np.where(running, moves, DECLARE))  # ended slots declare: ignored
        steps += running
        running &= ~dones  # at the budget
        starts = dones
    return declared, steps, last
