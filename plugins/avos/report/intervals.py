"""The intervals the report computes from per-task successes: differences of two methods, means over seeds, the
probability of improvement (the evaluations' own intervals, Wilson and Student-t over tasks, are
:mod:`avos.evaluation.metrics`').

Every array holds per-task successes: a deterministic method's 0 or 1, a random one's share of its repeats; an
agent over its seeds is a matrix [seeds, tasks] over the same tasks. Every bootstrap draws
:data:`BOOTSTRAP_RESAMPLES` resamples from :data:`BOOTSTRAP_SEED`, so a report is the same every time.

Over seeds, the interval is a Student-t with K − 1 degrees of freedom (K seeds), not a bootstrap: a bootstrap over
four seeds resamples four numbers, whose spread understates the seeds' (its variance is (K − 1)/K of theirs and
its percentiles never leave their range). Its variance is that of the grand mean in a two-way crossed
random-effects model (seeds × tasks, every seed on every task), from the ANOVA mean squares, so that both a new
training run and a new task sample are allowed for; it is never below that of the t-interval over seed means.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
LEVEL = 0.95


def paired_bootstrap(ours: np.ndarray, baseline: np.ndarray, seed: int = BOOTSTRAP_SEED) -> tuple[float, float] | None:
    """The 95% percentile bootstrap interval of the mean of ``ours − baseline`` over tasks, resampling tasks.

    Parameters
    ----------
    ours, baseline
        Float [n]: each task's success (a random method's share of its repeats) for the two methods, task by task.
    seed
        Fixes the :data:`BOOTSTRAP_RESAMPLES` resamples.

    Returns
    -------
    tuple of float or None
        (low, high), or None for fewer than two tasks.
    """
    d = np.asarray(ours, dtype=float) - np.asarray(baseline, dtype=float)
    if len(d) < 2:
        return None
    found = stats.bootstrap((d,), np.mean, n_resamples=BOOTSTRAP_RESAMPLES, method="percentile", vectorized=True,
                            confidence_level=LEVEL, rng=np.random.default_rng(seed)).confidence_interval  # fmt: skip
    return float(found.low), float(found.high)


def seeds_interval(scores: np.ndarray, bounds: tuple[float, float] = (0.0, 1.0)) -> tuple[float, float] | None:
    """The 95% interval of the mean over seeds and tasks of ``scores``, seeds and tasks both treated as samples.

    ``mean ± t(K − 1) · sqrt(V)`` with ``V = (MS_seeds + MS_tasks − MS_residual) / (K n)``, the unbiased variance
    of the grand mean of a two-way crossed random-effects model, at least ``MS_seeds / (K n)`` (the variance of
    the mean of the seed means, whose t-interval it then is); clipped to ``bounds``.

    Parameters
    ----------
    scores
        Float [K seeds, n tasks]: each seed's success on each task (averaged over repeats), or a paired difference.
    bounds
        The least and greatest value the mean can take.

    Returns
    -------
    tuple of float or None
        (low, high), or None with fewer than two seeds or two tasks.
    """
    x = np.asarray(scores, dtype=float)
    k, n = x.shape
    if k < 2 or n < 2:
        return None
    mean = float(x.mean())
    seeds, tasks = x.mean(axis=1), x.mean(axis=0)
    ms_seeds = n * float(np.sum((seeds - mean) ** 2)) / (k - 1)
    ms_tasks = k * float(np.sum((tasks - mean) ** 2)) / (n - 1)
    residual = x - seeds[:, None] - tasks[None, :] + mean
    ms_residual = float(np.sum(residual**2)) / ((k - 1) * (n - 1))
    variance = max(ms_seeds + ms_tasks - ms_residual, ms_seeds) / (k * n)
    half = float(stats.t.ppf(0.5 + LEVEL / 2, k - 1)) * math.sqrt(variance)
    return max(bounds[0], mean - half), min(bounds[1], mean + half)


def paired_seeds_interval(ours: np.ndarray, baseline: np.ndarray) -> tuple[float, float] | None:
    """The 95% interval of (the agent's mean over seeds) − (the baseline's mean), paired on the same tasks.

    Parameters
    ----------
    ours
        Float [K seeds, n tasks]: each seed's success on each task.
    baseline
        Float [n]: the baseline's success on the same tasks (a random baseline's share of its repeats).

    Returns
    -------
    tuple of float or None
        :func:`seeds_interval` of the per-seed, per-task differences, within [−1, 1]; None with fewer than two
        seeds or two tasks.
    """
    ours = np.asarray(ours, dtype=float)
    return seeds_interval(ours - np.asarray(baseline, dtype=float)[None, :], bounds=(-1.0, 1.0))


def probability_of_improvement(ours: np.ndarray, baseline: np.ndarray) -> float:
    """The probability that the agent does better than the baseline on a task drawn at random, ties counting half:
    per task, the Mann–Whitney statistic of the two methods' runs over all pairs of runs, averaged over tasks.

    This is rliable's ``probability_of_improvement`` (Agarwal et al., 2021; a test checks they agree), vectorised:
    rliable calls scipy's ``mannwhitneyu`` once per task, 0.8 s for 500 tasks, a minute for a report's comparisons.

    Parameters
    ----------
    ours, baseline
        Float [runs, n tasks]: each run's score per task, the same tasks in both; runs are the agent's seeds
        (one row for one agent) and a random baseline's repeats.

    Returns
    -------
    float
        In [0, 1]; 0.5 for equal methods. For success (0 or 1) it is ``(1 + difference of the success rates) / 2``,
        so the difference's interval is its interval too.
    """
    x, y = np.asarray(ours, dtype=float), np.asarray(baseline, dtype=float)
    wins = (np.sign(x[:, None, :] - y[None, :, :]) + 1) / 2  # [runs of ours, runs of the baseline, tasks]
    return float(wins.mean(axis=(0, 1)).mean())


def newcombe_interval(p1: float, ci1: Sequence, p2: float, ci2: Sequence) -> tuple[float, float] | None:
    """Newcombe's hybrid score interval of ``p1 − p2`` for two independent rates, from their 95% intervals (None
    when one is missing). Only for unpaired comparisons (``avos report --unpaired``)."""
    if any(x is None or x != x for x in (*ci1, *ci2)):
        return None
    (l1, u1), (l2, u2) = ci1, ci2
    d = p1 - p2
    return d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2)
