"""The subtask protocols of docs/guides/task.md ("Baselines and evaluations"): exploration (Fig. 4, Table III),
approaching (Fig. 5) and active termination (Table IV). Each writes ``episodes.csv``, ``summary.json`` and,
where the paper has a figure, a PNG.

- Exploration runs the search episodes; success within k = the target's group came into view within k
  actions (the start counts as in view after any k).
- Approaching runs 10-action episodes from approach tasks and averages the target's top-box confidence per
  step over the tasks whose initial confidence is below 0.5, the successful (declared correctly within the
  10 actions) and unsuccessful episodes apart.
- Termination swaps every other row's target for another test object; an oracle moves greedily to the
  neighbour where the visible (original) object's confidence rises most and stops when none rises; the method
  is asked at every pose whether to declare, and succeeds when it declares on a target row and never on a
  swapped one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS, NUM_INSTANCES, TEST_OBJECTS, group_of
from avos.drawing.plots import plot_approaching, plot_exploration
from avos.env import NUM_ACTIONS, SearchEnv, SearchTables, Task
from avos.env.play import play_guided
from avos.evaluation.methods import factory_settings, make_method
from avos.evaluation.metrics import INTERVALS, ConfidenceCurve, Rate
from avos.evaluation.names import method_label
from avos.evaluation.runner import (
    CONFIDENCE_COLUMNS,
    CONFIDENCE_STEPS,
    EpisodeRun,
    check_tasks,
    run_episodes,
    scan_groups,
    write_csv,
)
from avos.evaluation.summary import EvaluationSummary
from avos.policy import expand_seeds, parse_method

APPROACH_BELOW = 0.5  # Fig. 5 averages the tasks whose initial confidence is below this


def rate(rows: Sequence[dict], key: str = "success") -> dict:
    """Share of ``rows`` whose ``key`` is true, with its 95% Wilson interval over tasks (a :class:`Rate`'s JSON)."""
    return Rate.of_episodes([bool(r[key]) for r in rows], [r["task"] for r in rows]).to_json()


# -- exploration ---------------------------------------------------------------------------------------
def exploration_curve(rows: Sequence[dict], budget: int) -> np.ndarray:
    """Float [budget]: for k = 1..budget, the share of episodes whose target came into view within k actions."""
    first = np.array([r["first_in_view"] for r in rows], dtype=np.int64)
    if len(first) == 0:
        return np.full(budget, np.nan)
    k = np.arange(1, budget + 1)
    return ((first[None, :] >= 0) & (first[None, :] <= k[:, None])).mean(axis=1)


def summarize_exploration(rows: Sequence[dict], methods: Sequence[str], budget: int) -> dict:
    """Per method and difficulty: the curve k = 1..budget and its value at ``budget`` with an interval."""
    out = {}
    for method in methods:
        mine = [r for r in rows if r["method"] == method]
        groups = {"all": mine} | {d: [r for r in mine if r["difficulty"] == d] for d in _difficulties(mine)}
        out[method] = {}
        for name, members in groups.items():
            curve = exploration_curve(members, budget)
            within = [{"success": 0 <= r["first_in_view"] <= budget, "task": r["task"]} for r in members]
            out[method][name] = {**rate(within), "curve": [round(float(x), 6) for x in curve]}
    return out


# -- approaching ---------------------------------------------------------------------------------------
def confidence_curves(rows: Sequence[dict]) -> np.ndarray:
    """Float [n, 11]: each episode's confidence at the start and after each of the 10 actions."""
    return np.array([[r[c] for c in CONFIDENCE_COLUMNS] for r in rows], dtype=float).reshape(-1, CONFIDENCE_STEPS + 1)


def summarize_approaching(rows: Sequence[dict], methods: Sequence[str]) -> dict:
    """Per method: mean confidence curves of the tasks starting below 0.5, all / successful / unsuccessful."""
    out = {}
    for method in methods:
        low = [r for r in rows if r["method"] == method and r["conf_0"] < APPROACH_BELOW]
        parts = {
            "all": low,
            "successful": [r for r in low if r["success"]],
            "unsuccessful": [r for r in low if not r["success"]],
        }
        out[method] = {
            name: ConfidenceCurve(
                len(members),
                [round(float(x), 6) for x in confidence_curves(members).mean(0)] if members else None,
            ).to_json()
            for name, members in parts.items()
        }
        out[method]["share_successful"] = len(parts["successful"]) / len(low) if low else None
    return out


# -- termination ---------------------------------------------------------------------------------------
def swap_targets(tables: SearchTables, tasks: Sequence[Task], seed: int) -> tuple[list[Task], list[str]]:
    """Termination tasks: rows 1, 3, 5, ... ask for another test object than the one in view.

    The replacement is drawn (from ``seed`` and the row) among the test objects outside the visible
    object's group and, where possible, not in view at the start image either.

    Returns
    -------
    tasks, visible
        The tasks with their asked targets, and each row's visible (original) object.
    """
    swapped, visible = [], []
    for k, task in enumerate(tasks):
        visible.append(task.target)
        if k % 2 == 0:
            swapped.append(task)
            continue
        start = tables.image_index(tables.scan_index(task.scan), task.start)
        others = [o for o in TEST_OBJECTS if INSTANCE_IDS[o] not in group_of(INSTANCE_IDS[task.target])]
        unseen = [o for o in others if not tables.in_view[start * NUM_INSTANCES + INSTANCE_IDS[o] - 1]]
        pool = unseen or others
        choice = pool[int(np.random.default_rng([seed, k]).integers(len(pool)))]
        swapped.append(Task(task.scan, choice, task.start))
    return swapped, visible


def oracle_moves(tables: SearchTables, images: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Per (image, class row): the move to the neighbour where the class's confidence rises most, -1 when none
    rises (ties: the lowest action number)."""
    moves = np.arange(1, NUM_ACTIONS)
    keys = np.asarray(images)[:, None] * NUM_ACTIONS + moves
    rows = np.asarray(rows)
    here = tables.objects[images, rows, 4]
    there = np.where(tables.legal[keys], tables.objects[tables.next_pose[keys], rows[:, None], 4], -np.inf)
    best = np.argmax(there, axis=1)
    return np.where(there[np.arange(len(rows)), best] > here, moves[best], -1)


def termination_record(tables: SearchTables, task: Task, visible: str, declared: bool, steps: int, last: int) -> dict:
    """A termination episode's CSV columns: it declared or not after the oracle's ``steps`` moves, ending at
    global image ``last``."""
    swapped = task.target != visible
    return {
        "visible": visible,
        "swapped": swapped,
        "declared": declared,
        "success": declared != swapped,
        "oracle_steps": steps,
        "confidence_end": float(tables.objects[last, INSTANCE_IDS[visible] - 1, 4]),
    }


def termination_episode(env: SearchEnv, policy, task: Task, rng: np.random.Generator, visible: str) -> dict:
    """The oracle approaches ``visible`` while ``policy`` is asked at each pose whether to declare."""
    tables = env.tables
    obs, info = env.reset(options={"task": task})
    policy.reset(info, rng)
    row = np.array([INSTANCE_IDS[visible] - 1])
    scan = tables.scan_index(task.scan)
    steps, declared = 0, False
    while True:
        if policy.wants_to_declare(obs, info):
            declared = True
            break
        move = int(oracle_moves(tables, np.array([tables.image_index(scan, info["image"])]), row)[0])
        if move < 0:
            break
        obs, _, terminated, truncated, info = env.step(move)
        steps += 1
        if terminated or truncated:
            break
    return termination_record(tables, task, visible, declared, steps, tables.image_index(scan, info["image"]))


def termination_batch(policy, tasks: Sequence[Task], budget: int, visible: Sequence[str]) -> list[dict]:
    """The termination episodes of a batched policy, one per task stepped together: those of
    :func:`termination_episode`."""
    env = policy.batch_env(tasks, budget)
    tables = env.unwrapped.tables
    rows = np.array([INSTANCE_IDS[v] - 1 for v in visible])
    declared, steps, last = play_guided(env, policy.batch_policy(), lambda poses: oracle_moves(tables, poses, rows))
    return [
        termination_record(tables, task, v, bool(d), int(k), int(p))
        for task, v, d, k, p in zip(tasks, visible, declared, steps, last, strict=True)
    ]


def summarize_termination(rows: Sequence[dict], methods: Sequence[str]) -> dict:
    """Per method: success rate with its interval, on all rows and on target / swapped rows apart."""
    return {
        method: {
            "all": rate(mine := [r for r in rows if r["method"] == method]),
            "target_rows": rate([r for r in mine if not r["swapped"]]),
            "swapped_rows": rate([r for r in mine if r["swapped"]]),
        }
        for method in methods
    }


# -- the command ---------------------------------------------------------------------------------------
def _approaching_run(run: EpisodeRun, tables: SearchTables, seed: int) -> None:
    run.budget = CONFIDENCE_STEPS


def _termination_run(run: EpisodeRun, tables: SearchTables, seed: int) -> None:
    run.tasks, visible = swap_targets(tables, run.tasks, seed)
    run.episode, run.batch, run.extras = termination_episode, termination_batch, tuple(visible)


@dataclass(frozen=True)
class Subtask:
    """How a subtask protocol runs and what it writes.

    ``prepare(run, tables, seed)`` turns the search episodes of ``run`` into the protocol's; ``summarize(rows,
    methods, budget)`` gives the summary's per-method results; ``plot(results, path)`` draws ``figure``;
    ``steps`` is the CSV column that counts an episode's env steps.
    """

    summarize: Callable[[Sequence[dict], Sequence[str], int], dict]
    prepare: Callable[[EpisodeRun, SearchTables, int], None] | None = None
    plot: Callable[[dict, Path], None] | None = None
    figure: str | None = None
    steps: str = "steps"


def _plot_exploration(results: dict, path: Path) -> None:
    plot_exploration(results, path, legend_labels(results))


def _plot_approaching(results: dict, path: Path) -> None:
    agents = [m for m in results if parse_method(m).is_agent]  # their successful and unsuccessful runs apart
    plot_approaching(results, path, legend_labels(results), agents)


SUBTASKS = {
    "exploration": Subtask(summarize_exploration, plot=_plot_exploration, figure="fig4_exploration.png"),
    "approaching": Subtask(lambda rows, methods, budget: summarize_approaching(rows, methods), _approaching_run,
                           _plot_approaching, "fig5_approaching.png"),
    "termination": Subtask(lambda rows, methods, budget: summarize_termination(rows, methods), _termination_run,
                           steps="oracle_steps"),
}  # fmt: skip
KINDS = tuple(SUBTASKS)


def evaluate_subtask(
    kind: str,
    store,
    tasks: Sequence[Task],
    methods: Sequence[str],
    out: Path,
    seed: int = 0,
    repeats_random: int = 10,
    workers: int = 1,
    budget: int = 125,
    factory=make_method,
    where: str = "task list",
    on_progress: Callable[[int, int], None] | None = None,
    scenario: str | None = None,
    batched: bool = True,
    executor: str = "local",
    ray_address: str | None = None,
) -> EvaluationSummary:
    """Run subtask ``kind`` (exploration, approaching, termination); write its CSV, summary and plot.

    Parameters are those of :func:`avos.evaluation.search.evaluate_search`; ``budget`` is the exploration
    episode length (approaching always runs 10 actions, termination until the oracle stops), and so are
    ``executor`` and ``ray_address``. ``scenario``
    (a split of the store, e.g. ``test_arrangement``, where the paper runs its subtasks) keeps only the
    tasks in that split's scans; None keeps all. ``batched`` lets the trained agent play many episodes at once
    (the same episodes as one by one).
    """
    if kind not in SUBTASKS:
        raise AvosError(f"unknown subtask {kind!r}; use one of {', '.join(KINDS)}.")
    protocol = SUBTASKS[kind]
    methods = expand_seeds(methods)
    tables = check_tasks(store, tasks, where)
    if scenario is not None:
        groups = scan_groups(tables.info)
        tables.split_scans(scenario)  # an unknown split is an error naming the splits
        tasks = [t for t in tasks if groups.get(t.scan, ("", ""))[0] == scenario]
        if not tasks:
            raise AvosError(f"{where}: no task is in a scan of {scenario}; give that scenario's tasks.")
    run = EpisodeRun(tables, list(tasks), list(methods), seed, repeats_random, budget, workers, factory=factory,
                     on_progress=on_progress, batched=batched, executor=executor, ray_address=ray_address)  # fmt: skip
    if protocol.prepare is not None:
        protocol.prepare(run, tables, seed)
    rows = run_episodes(run)
    out = Path(out)
    write_csv(out / "episodes.csv", rows)
    results = protocol.summarize(rows, methods, budget)
    if protocol.plot is not None:
        protocol.plot(results, out / protocol.figure)
    summary = EvaluationSummary(
        kind, str(tables.path), tables.info.get("proposals"), seed, run.budget, repeats_random, len(tasks),
        baselines_config=factory_settings(factory), scenario=scenario, intervals=INTERVALS, methods=results,
    )  # fmt: skip
    summary.write(out / "summary.json")
    return summary


# -- helpers -------------------------------------------------------------------------------------------
def _difficulties(rows: Sequence[dict]) -> list[str]:
    order = {"simple": 0, "medium": 1, "hard": 2}
    return sorted({r["difficulty"] for r in rows if r["difficulty"]}, key=lambda d: (order.get(d, 3), d))


def legend_labels(results: dict) -> dict[str, str]:
    """The legend text of each method of ``results``: its display name (:func:`avos.evaluation.names.method_label`)."""
    return {m: method_label(m, list(results)) for m in results}
