"""The intervals avos prints, on examples computed by hand: repeats counted once, seeds treated as a sample, the
probability of improvement, and the refusals that keep comparisons honest (evaluations that differ in task list,
budget or seed; summaries written with older intervals are recomputed from their CSV)."""

import json
import math
import re

import numpy as np
import pytest
from avos import AvosError
from avos.evaluation.metrics import INTERVALS, episode_summary, mean_interval, rate_interval, wilson_interval
from avos.evaluation.search import summarize_search
from avos.report.build import build_report
from avos.report.inputs import find_outputs
from avos.report.intervals import paired_seeds_interval, probability_of_improvement, seeds_interval
from avos.report.tables import fmt_rate
from scipy import stats

from tests.test_report import search_output, table_rows, write_output

T95 = {1: 12.706204736174707, 2: 4.302652729749464}  # Student-t 97.5% quantiles


def repeats(outcomes: list[list[int]]) -> tuple[list[int], list[int]]:
    """Episodes (success, task) of tasks that each ran several times."""
    success = [s for task in outcomes for s in task]
    return success, [k for k, task in enumerate(outcomes) for _ in task]


def test_identical_repeats_give_the_interval_of_n_tasks():
    success, tasks = repeats([[1, 1, 1], [0, 0, 0], [1, 1, 1], [1, 1, 1]])
    assert rate_interval(success, tasks) == wilson_interval(3, 4)  # not Wilson(9, 12)
    assert rate_interval(success) == wilson_interval(9, 12)  # as if the repeats were independent
    assert rate_interval([1, 0, 1, 1], [0, 1, 2, 3]) == wilson_interval(3, 4)  # one episode per task: plain Wilson
    # every episode failed: the spread tells nothing, n = tasks
    assert rate_interval([0] * 6, [0, 0, 1, 1, 2, 2]) == wilson_interval(0, 3)
    # means: Student-t over the 2 tasks' values, whatever the repeats
    assert mean_interval([3, 3, 7, 7], tasks=[0, 0, 1, 1]) == mean_interval([3, 7])
    episodes = [
        {"task": t, "success": bool(s), "steps": 10, "shortest": 5} for s, t in zip(success, tasks, strict=True)
    ]
    summary = episode_summary(episodes)
    assert summary["success_rate_ci"] == [round(x, 6) for x in wilson_interval(3, 4)]
    # SPL: 0.5 on the three won tasks, 0 on the other: t over 4 task values, 3 degrees of freedom
    assert summary["spl_ci"] == [round(x, 6) for x in mean_interval([0.5, 0, 0.5, 0.5], bounds=(0, 1))[1:]]


def test_correlated_repeats_by_hand():
    # 4 tasks x 4 repeats, 8 of 16 won: per task k = 4, 1, 0, 3; sum (k - p m)^2 = 4 + 1 + 4 + 1 = 10;
    # design effect 10 / (16 * .25) = 2.5, so the Wilson interval of 16 / 2.5 = 6.4 episodes
    success, tasks = repeats([[1, 1, 1, 1], [0, 0, 0, 1], [0, 0, 0, 0], [1, 1, 1, 0]])
    assert rate_interval(success, tasks) == pytest.approx(wilson_interval(3.2, 6.4))
    # repeats that disagree evenly within every task are no worse than independent: capped at the episodes
    assert rate_interval([1, 0, 1, 0], [0, 0, 1, 1]) == wilson_interval(2, 4)
    # a mean over unequal clusters: values 1 | 3, 5, mean 3; task sums 1, 8 against 3 · (1, 2):
    # variance 2/1 · ((1 - 3)^2 + (8 - 6)^2) / 3^2 = 16/9, half-width t(1) · 4/3
    mean, lo, hi = mean_interval([1, 3, 5], tasks=[0, 1, 1])
    assert mean == 3 and hi - mean == pytest.approx(T95[1] * 4 / 3) and mean - lo == pytest.approx(hi - mean)


def test_the_seeds_interval_on_a_tiny_seeds_by_tasks_table():
    # 3 seeds x 2 tasks; mean .45, seed means .5, .5, .35, task means .8, .1:
    # MS_seeds = 2 (.05^2 + .05^2 + .1^2) / 2 = .015, MS_tasks = 3 (.35^2 + .35^2) / 1 = .735,
    # residuals ±.05 (four of them) and 0: MS_residual = .01 / 2 = .005; V = (.015 + .735 - .005) / 6
    x = np.array([[0.9, 0.1], [0.8, 0.2], [0.7, 0.0]])
    lo, hi = seeds_interval(x, bounds=(-math.inf, math.inf))
    half = T95[2] * math.sqrt(0.745 / 6)
    assert (lo, hi) == pytest.approx((0.45 - half, 0.45 + half))
    assert seeds_interval(x) == (0.0, 1.0)  # within the range of a rate
    # tasks alike (both task means .5333): no task term, the t-interval over the three seed means
    y = np.array([[0.7, 0.5], [0.4, 0.6], [0.5, 0.5]])
    means = y.mean(axis=1)
    t = stats.t.interval(0.95, 2, loc=means.mean(), scale=stats.sem(means))
    assert seeds_interval(y, bounds=(-1, 1)) == pytest.approx(t)
    assert seeds_interval(x[:1]) is None and seeds_interval(x[:, :1]) is None  # one seed, one task: none
    # the paired difference over seeds is the interval of the per-seed, per-task differences
    base = np.array([0.5, 0.1])
    assert paired_seeds_interval(x, base) == pytest.approx(seeds_interval(x - base, bounds=(-1, 1)))


def test_probability_of_improvement_on_a_known_table():
    # per task: seeds (1, 1) vs 0 -> 1; (0, 1) vs 0 -> .75; (1, 0) vs 1 -> .25 (a tie counts half); mean 2/3
    ours, base = np.array([[1, 0, 1], [1, 1, 0.0]]), np.array([[0, 0, 1.0]])
    assert probability_of_improvement(ours, base) == pytest.approx(2 / 3)
    assert probability_of_improvement(ours, base) == pytest.approx((1 + ours.mean() - base.mean()) / 2)
    assert probability_of_improvement(ours, ours) == 0.5
    rliable = pytest.importorskip("rliable.metrics")  # the definition it follows
    rng = np.random.default_rng(0)
    x, y = rng.random((3, 7)), rng.integers(0, 2, (10, 7)).astype(float)
    assert probability_of_improvement(x, y) == pytest.approx(rliable.probability_of_improvement(x, y))


def test_evaluations_that_differ_are_not_merged(tmp_path):
    wins = [k < 5 for k in range(10)]
    a = search_output(tmp_path / "a", {"ours:runs/gt": wins})
    b = search_output(tmp_path / "b", {"bayesian": wins})
    assert len(find_outputs([a, b])) == 2  # the same tasks, budget and seed: one table
    for key, value, what in (("seed", 3, "seed (0 vs 3)"), ("budget", 60, "budget (125 vs 60)")):
        summary = json.loads((b / "summary.json").read_text())
        (b / "summary.json").write_text(json.dumps({**summary, key: value}))
        with pytest.raises(AvosError, match=rf"^{a} and {b}: two search evaluations .* whose {re.escape(what)} differ"):
            find_outputs([a, b])
        (b / "summary.json").write_text(json.dumps(summary))
    c = search_output(tmp_path / "c", {"bayesian": wins[:8]})
    with pytest.raises(AvosError, match=r"task list \(10 vs 8 tasks\)") as err:
        build_report([a, c], tmp_path / "r", episodes=False)
    assert "\n" not in str(err.value) and str(a) in str(err.value) and str(c) in str(err.value)


def test_a_summary_with_older_intervals_is_recomputed_from_its_episodes(tmp_path):
    # random ran each of 4 tasks 3 times, identically: 3 of 4 tasks won
    rows = [{"task": k, "repeat": r, "method": "random", "scenario": "test_arrangement", "difficulty": "simple",
             "success": k != 1, "steps": 10, "shortest": 5} for k in range(4) for r in range(3)]  # fmt: skip
    counted = {**summarize_search(rows, ["random"])}
    counted["random"]["all"]["success_rate_ci"] = list(wilson_interval(9, 12))  # as the repeats used to count
    folder = write_output(tmp_path / "old", "search", "gt", rows, counted)
    [output] = find_outputs([folder])
    assert output.summary.intervals == INTERVALS
    assert output.summary.methods["random"]["all"]["success_rate_ci"] == [round(x, 6) for x in wilson_interval(3, 4)]
    build_report([folder], tmp_path / "r", episodes=False)
    [row] = table_rows((tmp_path / "r" / "report.md").read_text(), "Table I.")
    lo, hi = wilson_interval(3, 4)
    assert row[2] == f"**.750 ± {fmt_rate((hi - lo) / 2)}**"
