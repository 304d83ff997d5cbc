"""Search metrics over episodes: success rate, mean length of successful episodes, SPL, 95% intervals.

An episode is a dict with at least ``success`` (bool), ``steps`` (actions taken) and ``shortest`` (fewest
actions to a correct declaration, -1 when none is reachable). Rates get Wilson score intervals, means
Student-t intervals clipped to the quantity's range (a successful episode takes at least one action, SPL lies
in [0, 1]); fewer than two episodes get no interval. Repeats of one task (random methods) count as separate
episodes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

Z95 = 1.959963984540054  # two-sided 95% normal quantile
MIN_EPISODES = 2  # fewer episodes get no interval
INTERVALS = "95%: Wilson score (success rate); Student-t clipped to the range (length >= 1, SPL in [0, 1])"


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a rate ``successes / n`` (``(nan, nan)`` when ``n`` is 0)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def mean_interval(
    values: Sequence[float], level: float = 0.95, bounds: tuple[float, float] = (-math.inf, math.inf)
) -> tuple[float, float, float]:
    """Mean of ``values`` and its Student-t interval, clipped to the quantity's range.

    Parameters
    ----------
    values
        The observations.
    level
        Coverage of the interval.
    bounds
        The least and greatest value the quantity can take: the interval never leaves them.

    Returns
    -------
    tuple of float
        Mean, lower and upper end; NaN where undefined (no values; fewer than :data:`MIN_EPISODES` for the
        interval).
    """
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if len(x) < MIN_EPISODES:
        return mean, math.nan, math.nan
    half = float(stats.t.ppf(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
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
    """Success rate, mean successful length and SPL of ``episodes``, each with its 95% interval (:data:`INTERVALS`;
    ``None`` for fewer than two episodes)."""
    n = len(episodes)
    wins = [e for e in episodes if e["success"]]
    rate_lo, rate_hi = wilson_interval(len(wins), n) if n >= MIN_EPISODES else (math.nan, math.nan)
    length, length_lo, length_hi = mean_interval([e["steps"] for e in wins], bounds=(1.0, math.inf))
    spls = [spl(e["success"], e["shortest"], e["steps"]) for e in episodes]
    spl_mean, spl_lo, spl_hi = mean_interval(spls, bounds=(0.0, 1.0))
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
