"""Search metrics over episodes: success rate, mean length of successful episodes, SPL, 95% intervals.

An episode is a dict with at least ``success`` (bool), ``steps`` (actions taken) and ``shortest`` (fewest
actions to a correct declaration, -1 when none is reachable), and usually ``task`` (its row in the task list).

Random methods play each task several times, and the repeats of one task are not independent (a hard task is hard
every time), so every interval counts tasks, not episodes: the episodes of one task are a cluster. A rate gets the
Wilson score interval at the effective sample size (the episodes divided by the design effect that the per-task
successes show); a mean the Student-t interval with the cluster-robust variance over tasks (tasks − 1 degrees of
freedom), clipped to the quantity's range (a successful episode takes at least one action, SPL lies in [0, 1]).
With one episode per task both are the textbook Wilson and Student-t intervals; when a task's repeats all agree,
they are the intervals of one episode per task (n = tasks). Fewer than two episodes (tasks, for a mean) get no
interval. :data:`INTERVALS` says this in the summary's ``intervals`` field.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

Z95 = 1.959963984540054  # two-sided 95% normal quantile
MIN_EPISODES = 2  # fewer episodes get no interval
INTERVALS = {
    "level": 0.95,
    "unit": "the task: a random method's repeats of one task are one cluster, not independent episodes",
    "success_rate": "Wilson score interval at the effective sample size, episodes / design effect (from the "
    "per-task successes: n = tasks when every task's repeats agree, n = episodes when one episode per task)",
    "mean_success_length": "Student-t, cluster-robust variance over tasks (tasks with a success - 1 degrees of "
    "freedom), at least one action",
    "spl": "Student-t, cluster-robust variance over tasks (tasks - 1 degrees of freedom), within [0, 1]",
}


def wilson_interval(successes: float, n: float, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a rate ``successes / n`` (``(nan, nan)`` when ``n`` is 0; ``n`` may be an
    effective sample size, not a whole number)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _task_totals(values: np.ndarray, tasks: Sequence[Hashable] | None) -> tuple[np.ndarray, np.ndarray]:
    """Per task (cluster) the sum of ``values`` and their count; each value its own task when ``tasks`` is None."""
    if tasks is None:
        return values, np.ones(len(values))
    index: dict[Hashable, int] = {}
    cluster = np.array([index.setdefault(t, len(index)) for t in tasks], dtype=np.int64)  # any hashable, tuples too
    return np.bincount(cluster, weights=values), np.bincount(cluster).astype(float)


def rate_interval(success: Sequence[bool], tasks: Sequence[Hashable] | None = None) -> tuple[float, float]:
    """The 95% Wilson interval of a success rate whose episodes cluster by task.

    The Wilson interval is taken at Kish's effective sample size ``N / deff`` with the design effect
    ``deff = sum_i (k_i - p m_i)^2 / (N p (1 - p))`` (task i: ``k_i`` successes in ``m_i`` episodes; ``N``
    episodes, rate ``p``), at most ``N``. Written out rather than taken from statsmodels, whose cluster-robust
    variance carries small-sample factors that would keep the two limits below from holding exactly.

    Parameters
    ----------
    success
        Each episode's success.
    tasks
        Each episode's task (None: every episode a task of its own, the plain Wilson interval).

    Returns
    -------
    tuple of float
        (low, high); NaN for no episodes. One episode per task gives the Wilson interval of ``N``; repeats that
        agree within every task give that of ``n = tasks``, which is also used when every episode agrees (p is
        0 or 1, where the spread tells nothing).
    """
    y = np.asarray(success, dtype=float)
    n = len(y)
    if n == 0:
        return math.nan, math.nan
    p = float(y.mean())
    sums, counts = _task_totals(y, tasks)
    spread = float(np.sum((sums - p * counts) ** 2))
    if p in (0.0, 1.0):
        effective = float(len(sums))
    else:
        effective = n if spread == 0 else min(n, n * n * p * (1 - p) / spread)
    return wilson_interval(p * effective, effective)


def mean_interval(
    values: Sequence[float],
    level: float = 0.95,
    bounds: tuple[float, float] = (-math.inf, math.inf),
    tasks: Sequence[Hashable] | None = None,
) -> tuple[float, float, float]:
    """Mean of ``values`` and its Student-t interval over tasks, clipped to the quantity's range.

    The variance of the mean is the cluster-robust one, ``G / (G - 1) · sum_i (s_i - mean · m_i)^2 / N^2`` (task
    i: sum ``s_i`` of its ``m_i`` values; ``G`` tasks, ``N`` values), with ``G - 1`` degrees of freedom: with one
    value per task it is the textbook ``s^2 / N``, and identical repeats give the interval of ``n = tasks``.

    Parameters
    ----------
    values
        The observations.
    level
        Coverage of the interval.
    bounds
        The least and greatest value the quantity can take: the interval never leaves them.
    tasks
        Each value's task (None: each value a task of its own).

    Returns
    -------
    tuple of float
        Mean, lower and upper end; NaN where undefined (no values; fewer than :data:`MIN_EPISODES` tasks for the
        interval).
    """
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    sums, counts = _task_totals(x, tasks)
    g = len(sums)
    if g < MIN_EPISODES:
        return mean, math.nan, math.nan
    variance = g / (g - 1) * float(np.sum((sums - mean * counts) ** 2)) / len(x) ** 2
    half = float(stats.t.ppf(0.5 + level / 2, g - 1) * math.sqrt(variance))
    return mean, max(bounds[0], mean - half), min(bounds[1], mean + half)


@dataclass(frozen=True)
class Rate:
    """A success rate and its 95% Wilson interval; None where undefined (no episodes)."""

    episodes: int
    success_rate: float | None
    success_rate_ci: tuple[float | None, float | None]

    @classmethod
    def of(cls, successes: int, episodes: int) -> Rate:
        """The rate of ``successes`` in ``episodes``."""
        if not episodes:
            return cls(0, None, (None, None))
        return cls(episodes, successes / episodes, wilson_interval(successes, episodes))

    @classmethod
    def of_episodes(cls, success: Sequence[bool], tasks: Sequence[Hashable] | None = None) -> Rate:
        """The rate of episodes ``success`` whose tasks are ``tasks`` (:func:`rate_interval`)."""
        if not len(success):
            return cls(0, None, (None, None))
        return cls(len(success), sum(map(bool, success)) / len(success), rate_interval(success, tasks))

    @classmethod
    def from_json(cls, data: dict) -> Rate:
        """The rate of a summary's result (any protocol's: a search group's other keys are ignored here)."""
        lo, hi = data["success_rate_ci"]
        return cls(int(data["episodes"]), data["success_rate"], (lo, hi))

    def to_json(self) -> dict:
        lo, hi = self.success_rate_ci
        return {"episodes": self.episodes, "success_rate": self.success_rate, "success_rate_ci": [lo, hi]}


@dataclass(frozen=True)
class SearchStats(Rate):
    """A search group's figures (:func:`episode_summary`): the rate, successes, mean successful length and SPL,
    each with its 95% interval (None where undefined)."""

    successes: int = 0
    mean_success_length: float | None = None
    mean_success_length_ci: tuple[float | None, float | None] = (None, None)
    spl: float | None = None
    spl_ci: tuple[float | None, float | None] = (None, None)

    @classmethod
    def from_json(cls, data: dict) -> SearchStats:
        rate = Rate.from_json(data)
        lo, hi = data["mean_success_length_ci"]
        spl_lo, spl_hi = data["spl_ci"]
        return cls(rate.episodes, rate.success_rate, rate.success_rate_ci, int(data["successes"]),
                   data["mean_success_length"], (lo, hi), data["spl"], (spl_lo, spl_hi))  # fmt: skip

    def to_json(self) -> dict:
        (length_lo, length_hi), (spl_lo, spl_hi) = self.mean_success_length_ci, self.spl_ci
        return {
            **super().to_json(),
            "successes": self.successes,
            "mean_success_length": self.mean_success_length,
            "mean_success_length_ci": [length_lo, length_hi],
            "spl": self.spl,
            "spl_ci": [spl_lo, spl_hi],
        }


@dataclass(frozen=True)
class ConfidenceCurve:
    """The mean target confidence at the start and after each action over ``episodes`` (None without any)."""

    episodes: int
    mean_confidence: list[float] | None

    @classmethod
    def from_json(cls, data: dict) -> ConfidenceCurve:
        return cls(int(data["episodes"]), data["mean_confidence"])

    def to_json(self) -> dict:
        return {"episodes": self.episodes, "mean_confidence": self.mean_confidence}


def spl(success: bool, shortest: int, taken: int) -> float:
    """Success weighted by path length: ``success · shortest / max(shortest, taken)`` (0 when unreachable)."""
    if not success or shortest <= 0:
        return 0.0
    return shortest / max(shortest, taken)


def _finite(x: float) -> float | None:
    """JSON has no NaN: undefined figures are written as null."""
    return None if math.isnan(x) else round(x, 6)


def episode_summary(episodes: Sequence[dict]) -> dict:
    """Success rate, mean successful length and SPL of ``episodes``, each with its 95% interval over tasks
    (:data:`INTERVALS`; episodes without a ``task`` count as tasks of their own; ``None`` for fewer than two
    episodes)."""
    n = len(episodes)
    tasks = [e.get("task", -1 - k) for k, e in enumerate(episodes)]
    success = [bool(e["success"]) for e in episodes]
    rate_lo, rate_hi = rate_interval(success, tasks) if n >= MIN_EPISODES else (math.nan, math.nan)
    wins = [k for k in range(n) if success[k]]
    length, length_lo, length_hi = mean_interval([episodes[k]["steps"] for k in wins], bounds=(1.0, math.inf),
                                                 tasks=[tasks[k] for k in wins])  # fmt: skip
    spls = [spl(e["success"], e["shortest"], e["steps"]) for e in episodes]
    spl_mean, spl_lo, spl_hi = mean_interval(spls, bounds=(0.0, 1.0), tasks=tasks)
    rate = _finite(len(wins) / n if n else math.nan), (_finite(rate_lo), _finite(rate_hi))
    lengths = _finite(length), (_finite(length_lo), _finite(length_hi))
    return SearchStats(n, *rate, len(wins), *lengths, _finite(spl_mean), (_finite(spl_lo), _finite(spl_hi))).to_json()


def grouped(episodes: Iterable[dict], keys: Sequence[Callable[[dict], str]], summary=episode_summary) -> dict:
    """``summary`` of all episodes under ``"all"``, and nested by each key in turn (``{value: {...}}``).

    ``grouped(eps, [scenario, difficulty])`` gives ``{"all": ..., "by": {scenario: {"all": ..., "by":
    {difficulty: {"all": ...}}}}}``.
    """
    episodes = list(episodes)
    out = {"all": summary(episodes)}
    if keys:
        groups: dict[str, list[dict]] = {}
        for e in episodes:
            groups.setdefault(keys[0](e), []).append(e)
        out["by"] = {value: grouped(members, keys[1:], summary) for value, members in sorted(groups.items())}
    return out
