"""The search task's actions, constants and reward rules (docs/guides/task.md, "The task" and "Rewards"), shared by both
environments.

The reward of a step depends only on four booleans: is the action ``declare``, does the move exist, was
the pose before the step declarable, is the pose after it declarable. :func:`reward_table` evaluates the
rules once for all 16 cases, so both environments look rewards up instead of re-implementing the rules.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from avos.config import Strict

ACTION_NAMES: tuple[str, ...] = (
    "declare",
    "forward",
    "backward",
    "left",
    "right",
    "rotate_ccw",
    "rotate_cw",
)  # the store's ``moves`` columns are actions 1..6
NUM_ACTIONS = len(ACTION_NAMES)
DECLARE = 0


class Rewards(Strict):
    """The reward constants of docs/guides/task.md ("Rewards"), in the order the rules apply (each later rule
    overrides)."""

    step: float = -2.0  # 1. every action
    enter: float = 10.0  # 2. a move from a non-declarable into a declarable pose
    leave: float = -10.0  # 2. a move from a declarable into a non-declarable pose
    stay: float = 0.0  # 2. a move between two declarable poses (reference code)
    illegal: float = -5.0  # 3. a move whose pointer is empty: the robot stays put
    declare_correct: float = 50.0  # 4. declare in a declarable pose
    declare_wrong: float = -50.0  # 4. declare anywhere else


class EnvConfig(Strict):
    """Settings of :class:`~avos.env.SearchEnv` and :class:`~avos.env.SearchVecEnv`.

    ``proposals`` and ``embedding_model``, when set, must match the feature store (else an error names it).
    """

    budget: int = Field(125, ge=1)  # actions per episode; the episode is truncated after this many
    rewards: Rewards = Rewards()
    proposals: str | None = None  # expected proposal type of the store ("gt", "rpn", ...); None: any
    embedding_model: str | None = None  # expected store.json "embedding_model"; None: any
    verify_checksums: bool = True  # check every array's SHA-256 against its manifest when loading
    # dtype of the view and crop observations; float16 (the store's own) halves their memory and copying
    embedding_dtype: Literal["float32", "float16"] = "float32"


def reward_for(declare: bool, legal: bool, was_declarable: bool, is_declarable: bool, rewards: Rewards) -> float:
    """The reward of one step by the rules of docs/guides/task.md ("Rewards"), applied in order, each later one
    overriding.

    Parameters
    ----------
    declare
        The action is ``declare``.
    legal
        The move exists (always true for ``declare`` and the rotations).
    was_declarable, is_declarable
        Whether the pose before and after the step is declarable for the episode's target.
    rewards
        The constants.
    """
    reward = rewards.step
    if not declare:
        if is_declarable and not was_declarable:
            reward = rewards.enter
        elif was_declarable and not is_declarable:
            reward = rewards.leave
        elif was_declarable and is_declarable:
            reward = rewards.stay
        if not legal:
            reward = rewards.illegal
    else:
        reward = rewards.declare_correct if was_declarable else rewards.declare_wrong
    return reward


def reward_code(declare, legal, was_declarable, is_declarable):
    """Index into :func:`reward_table` (works on Python bools and on NumPy bool arrays alike)."""
    return declare * 8 + legal * 4 + was_declarable * 2 + is_declarable * 1


def reward_table(rewards: Rewards) -> np.ndarray:
    """Float32 [16]: :func:`reward_for` of every case, indexed by :func:`reward_code`."""
    table = np.empty(16, dtype=np.float32)
    for code in range(16):
        bits = [bool(code >> shift & 1) for shift in (3, 2, 1, 0)]
        table[code] = reward_for(*bits, rewards=rewards)
    return table
