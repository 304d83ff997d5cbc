"""The simple baselines of docs/guides/task.md ("Baselines and evaluations"): random, random + threshold (and its
certainty-threshold rule for termination), rotating, random navigation to unvisited poses, and forward.

Policies meant for one subtask only never declare elsewhere: rotating, random-unvisited and forward are for
exploration and approaching, so their ``wants_to_declare`` is always False.
"""

from __future__ import annotations

import numpy as np

from avos.baselines.base import PolicyContext, as_float32, legal_moves, target_confidence
from avos.env.rules import ACTION_NAMES, DECLARE, NUM_ACTIONS

FORWARD, ROTATE_CW = ACTION_NAMES.index("forward"), ACTION_NAMES.index("rotate_cw")
MOVES = np.arange(1, NUM_ACTIONS)


class RandomPolicy:
    """Uniform over the 7 actions; in the termination subtask, declares with probability 0.5.

    The termination protocol asks at every pose of the oracle's path, so the coin is tossed once per episode
    (a fresh toss at each pose would declare far more often than half the time).
    """

    name = "random"

    def __init__(self, context: PolicyContext):
        self.declare_p = context.config.termination_random_p

    def reset(self, info: dict, rng: np.random.Generator) -> None:
        self.rng = rng
        self.declares = bool(rng.random() < self.declare_p)

    def act(self, obs: dict, info: dict) -> int:
        return int(self.rng.integers(NUM_ACTIONS))

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        return self.declares


class ThresholdPolicy:
    """Uniform random moves; declares when the target class's top-box confidence exceeds the threshold.

    Registered twice: ``random-threshold`` for search and ``certainty-threshold`` for termination, where
    only :meth:`wants_to_declare` is scored.
    """

    def __init__(self, context: PolicyContext, name: str = "random-threshold"):
        self.name = name
        self.threshold = as_float32(context.config.threshold)

    def reset(self, info: dict, rng: np.random.Generator) -> None:
        self.rng = rng

    def act(self, obs: dict, info: dict) -> int:
        if self.wants_to_declare(obs, info):
            return DECLARE
        return int(self.rng.choice(MOVES))

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        return target_confidence(obs, info) > self.threshold


class RotatingPolicy:
    """Exploration: turns clockwise ``rotating_turns`` times at the start pose (a full 360° view), then stops
    by returning ``declare`` (0), which ends the episode. Never declares in the termination subtask."""

    name = "rotating"

    def __init__(self, context: PolicyContext):
        self.turns = context.config.rotating_turns

    def reset(self, info: dict, rng: np.random.Generator) -> None:
        self.done = 0

    def act(self, obs: dict, info: dict) -> int:
        if self.done >= self.turns:
            return DECLARE
        self.done += 1
        return ROTATE_CW

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        return False


class RandomUnvisitedPolicy:
    """Exploration: a uniformly random legal move to a pose not visited yet in this episode; any legal move
    when every neighbour has been visited."""

    name = "random-unvisited"

    def __init__(self, context: PolicyContext):
        self.context = context

    def reset(self, info: dict, rng: np.random.Generator) -> None:
        self.rng = rng
        self.features = self.context.scan(info["scan"])
        self.visited = {self.features.image_index(info["image"])}

    def act(self, obs: dict, info: dict) -> int:
        here = self.features.image_index(info["image"])
        self.visited.add(here)
        legal = legal_moves(obs)
        fresh = [a for a in legal if int(self.features.moves[here, a - 1]) not in self.visited]
        choices = fresh or list(legal)
        return int(self.rng.choice(choices)) if choices else ROTATE_CW

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        return False


class ForwardPolicy:
    """Approaching: only forward; where forward is impossible, rotate clockwise. Never declares."""

    name = "forward"

    def __init__(self, context: PolicyContext):
        pass

    def reset(self, info: dict, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: dict, info: dict) -> int:
        return FORWARD if obs["allowed"][FORWARD] > 0 else ROTATE_CW

    def wants_to_declare(self, obs: dict, info: dict) -> bool:
        return False
