"""Episodes of any method over a fixed task list, in worker processes, reproducibly.

Every episode's randomness comes from ``np.random.default_rng([seed, task index, repeat])``, handed to the
policy's ``reset``; the environment itself is deterministic on a given task. Results are sorted by
(method, task, repeat) before writing, so the same seed gives the same CSV whatever the number of workers.

A method is an id (:mod:`avos.policy`) that the registry (:mod:`avos.evaluation.methods`) builds: ``ours:RUN``,
the agent trained in run folder RUN, or a baseline. Methods whose moves are random run each task
``repeats_random`` times.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS
from avos.env import EnvConfig, SearchEnv, SearchTables, Task, load_tables
from avos.env.play import play_tasks
from avos.env.tasks import task_scans
from avos.evaluation.methods import PolicyFactory, make_method
from avos.fileio import write_text_atomic
from avos.parallel import in_this_process, run_units
from avos.store import RERUN, open_store

RANDOM_METHODS = ("random", "random-threshold", "random-unvisited")
CONFIDENCE_STEPS = 10  # the target's top-box confidence is recorded at the start and after each of these
CONFIDENCE_COLUMNS = tuple(f"conf_{t}" for t in range(CONFIDENCE_STEPS + 1))
AGENT_BATCH = 256  # episodes a batched policy plays at once (one forward pass of this batch a step)


def scan_groups(store_info: dict) -> dict[str, tuple[str, str]]:
    """Scan → (scenario, difficulty) from the store's splits: the split is the scenario (each scan has one: the
    tables refuse splits that share a scan)."""
    splits = store_info.get("splits", {})
    return {scan: (split, difficulty) for split, members in splits.items() for scan, difficulty in members.items()}


def check_tasks(store: str | Path, tasks: Sequence[Task], where: str = "task list") -> SearchTables:
    """Load the scans of ``tasks`` from the store folder ``store``; an unknown scan, object or start image
    is an error naming the row (1-based, counting tasks)."""
    if not tasks:
        raise AvosError(f"{where}: no tasks; give at least one scene,object,start_image row.")
    available = set(open_store(store).scan_names())
    for k, task in enumerate(tasks, start=1):
        if task.scan not in available:
            raise AvosError(
                f"{where}, row {k}: unknown scan {task.scan!r} (the store has {', '.join(sorted(available))}); "
                f"fix the row or {RERUN} for that scan."
            )
        if task.target not in INSTANCE_IDS:
            raise AvosError(f"{where}, row {k}: unknown object {task.target!r}; use one of the 33 instance names.")
    tables = load_tables(store, task_scans(tasks))
    for k, task in enumerate(tasks, start=1):
        try:
            tables.image_index(tables.scan_index(task.scan), task.start)
        except AvosError:
            raise AvosError(
                f"{where}, row {k}: scan {task.scan} has no start image {task.start!r}; fix the row."
            ) from None
    return tables


def repeats_of(method: str, repeats_random: int) -> int:
    """How many times each task runs: ``repeats_random`` for random methods, else once."""
    return repeats_random if method in RANDOM_METHODS else 1


# -- one episode ---------------------------------------------------------------------------------------
def search_episode(env: SearchEnv, policy, task: Task, rng: np.random.Generator, extra=None) -> dict:
    """Run ``policy`` on ``task`` to the episode's end; the per-episode record of the search CSV.

    ``first_in_view`` is the first step (0 = the start) whose image shows the target's group, -1 if none;
    ``conf_t`` the target class's top-box confidence after t actions, the last value repeated once the
    episode has ended (the robot stays where it stopped).
    """
    obs, info = env.reset(options={"task": task})
    row = INSTANCE_IDS[task.target] - 1
    policy.reset(info, rng)
    confidences = [float(obs["objects"][row, 4])]
    first_in_view = 0 if info["target_in_view"] else -1
    reward, steps, shortest = 0.0, 0, info["shortest_path"]
    while True:
        obs, r, terminated, truncated, info = env.step(policy.act(obs, info))
        steps += 1
        reward += float(r)
        if len(confidences) <= CONFIDENCE_STEPS:
            confidences.append(float(obs["objects"][row, 4]))
        if first_in_view < 0 and info["target_in_view"]:
            first_in_view = steps
        if terminated or truncated:
            break
    confidences += confidences[-1:] * (CONFIDENCE_STEPS + 1 - len(confidences))
    return episode_columns(
        {"declared": bool(terminated), "success": bool(info["is_success"]), "steps": steps, "reward": reward,
         "first_in_view": first_in_view, "confidences": confidences, "shortest": shortest}
    )  # fmt: skip


def episode_columns(record: dict) -> dict:
    """A search episode's CSV columns from its record (the fields of :func:`avos.env.play.play_tasks`): the
    confidences become ``conf_0`` .. ``conf_10``."""
    columns = {k: v for k, v in record.items() if k not in ("confidences", "shortest")}
    confidences = dict(zip(CONFIDENCE_COLUMNS, record["confidences"], strict=True))
    return {**columns, **confidences, "shortest": record["shortest"]}


def search_batch(policy, tasks: Sequence[Task], budget: int, extras=None) -> list[dict]:
    """The search episodes of a batched policy (its ``batch_env`` and ``batch_policy``), one per task stepped
    together: the records of :func:`search_episode`."""
    records = play_tasks(policy.batch_env(tasks, budget), policy.batch_policy(), CONFIDENCE_STEPS)
    return [episode_columns(record) for record in records]


# -- many episodes -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EpisodeJob:
    """What every worker needs to run episodes of one method.

    ``store`` is the store folder (a worker loads the tasks' scans once); ``episode`` a top-level function
    ``(env, policy, task, rng, extra) -> record`` and ``extras`` one value per task passed to it. ``batch`` is
    its batched counterpart ``(policy, tasks, budget, extras) -> records`` (None: there is none), used when
    ``batched``: the policy (the trained agent) plays many episodes at once, one forward pass a step.
    """

    store: Path
    tasks: tuple[Task, ...]
    method: str
    seed: int
    budget: int
    episode: Callable = search_episode
    factory: PolicyFactory = make_method
    extras: tuple | None = None
    batch: Callable | None = search_batch
    batched: bool = False


# Per process: the tables and policies of the last store and factory used, so that a worker loads the store
# and builds each policy once, not once per chunk (policies start afresh at every reset).
_CACHE: dict = {"key": None, "tables": None, "policies": {}}


def _cache_key(store: Path, tasks: Sequence[Task], factory: PolicyFactory) -> tuple:
    return str(store), tuple(task_scans(tasks)), factory


def _cached(job: EpisodeJob) -> tuple[SearchTables, dict]:
    key = _cache_key(job.store, job.tasks, job.factory)
    if _CACHE["key"] != key:  # the parent has verified the checksums
        tables = load_tables(job.store, list(key[1]), EnvConfig(verify_checksums=False))
        _CACHE.update(key=key, tables=tables, policies={})
    return _CACHE["tables"], _CACHE["policies"]


def share_tables(tables: SearchTables, tasks: Sequence[Task], factory: PolicyFactory) -> None:
    """Let this process's episodes of ``tasks`` run on ``tables`` (loaded already) instead of loading them again."""
    _CACHE.update(key=_cache_key(tables.path, tasks, factory), tables=tables, policies={})


def policy_for(job: EpisodeJob):
    """The policy of ``job.method`` on the job's tables, built once per process."""
    tables, policies = _cached(job)
    if job.method not in policies:
        policies[job.method] = job.factory(job.method, tables)
    return policies[job.method]


def run_chunk(job: EpisodeJob, units: Sequence[tuple[int, int]]) -> list[dict]:
    """The records of episodes ``units`` = (task index, repeat) of ``job``, in order."""
    tables, _ = _cached(job)
    if job.batched:
        tasks = [job.tasks[k] for k, _ in units]
        extras = [job.extras[k] for k, _ in units] if job.extras is not None else None
        records = job.batch(policy_for(job), tasks, job.budget, extras)
        return [{"task": k, "repeat": r, **rec} for (k, r), rec in zip(units, records, strict=True)]
    env = SearchEnv(tables, tasks=job.tasks, config=EnvConfig(budget=job.budget, verify_checksums=False))
    policy = policy_for(job)
    records = []
    for k, repeat in units:
        rng = np.random.default_rng([job.seed, k, repeat])
        extra = job.extras[k] if job.extras is not None else None
        record = job.episode(env, policy, job.tasks[k], rng, extra)
        records.append({"task": k, "repeat": repeat, **record})
    return records


@dataclass
class EpisodeRun:
    """Episodes of several methods over one task list (see :func:`run_episodes`)."""

    tables: SearchTables
    tasks: list[Task]
    methods: list[str]
    seed: int = 0
    repeats_random: int = 10
    budget: int = 125
    workers: int = 1
    episode: Callable = search_episode
    factory: PolicyFactory = make_method
    extras: tuple | None = None
    batch: Callable | None = search_batch
    batched: bool = True
    executor: str = "local"  # and ray_address: as for avos.parallel.run_units
    ray_address: str | None = None
    on_progress: Callable[[int, int], None] | None = field(default=None, repr=False)  # (done, total)


def run_episodes(run: EpisodeRun) -> list[dict]:
    """Every method's episodes over the task list, sorted by (method order, task, repeat).

    Each record holds the task's columns (task, repeat, scan, object, start, method, proposals, scenario,
    difficulty) and the episode function's. Work is split into chunks of consecutive episodes of one
    method, run by ``avos.parallel.run_units`` in ``run.workers`` processes (or as Ray tasks, ``run.executor``).
    With ``run.batched``, a policy that can (the trained agent) plays the search episodes of :data:`AGENT_BATCH`
    tasks at once; those chunks do not depend on the number of workers, so neither do the results.
    """
    tables = run.tables
    here = in_this_process(run.workers, run.executor)
    if here:
        share_tables(tables, run.tasks, run.factory)
    jobs, units = {}, []
    for method in run.methods:
        job = EpisodeJob(
            tables.path, tuple(run.tasks), method, run.seed, run.budget, run.episode, run.factory, run.extras,
            run.batch,
        )  # fmt: skip
        # unknown names and unloadable runs fail here, before any work starts
        policy = policy_for(job) if here else run.factory(method, tables)
        batched = run.batched and run.batch is not None and hasattr(policy, "batch_env")
        jobs[method] = dataclasses.replace(job, batched=batched)
    total = sum(len(run.tasks) * repeats_of(m, run.repeats_random) for m in run.methods)
    chunk = max(1, min(25, math.ceil(total / max(1, 4 * run.workers))))
    for method in run.methods:
        pairs = [(k, r) for k in range(len(run.tasks)) for r in range(repeats_of(method, run.repeats_random))]
        size = AGENT_BATCH if jobs[method].batched else chunk
        units += [(jobs[method], pairs[i : i + size]) for i in range(0, len(pairs), size)]
    groups = scan_groups(tables.info)
    proposals = str(tables.info.get("proposals", ""))
    results: list[tuple[int, list[dict]]] = []
    done = 0
    for i, records in run_units(run_chunk, units, run.workers, run.executor, run.ray_address):
        results.append((i, records))
        done += len(records)
        if run.on_progress is not None:
            run.on_progress(done, total)
    order = {m: n for n, m in enumerate(run.methods)}
    rows = []
    for i, records in sorted(results):
        method = units[i][0].method
        for record in records:
            task = run.tasks[record["task"]]
            scenario, difficulty = groups.get(task.scan, ("", ""))
            rows.append(
                {
                    "task": record["task"],
                    "repeat": record["repeat"],
                    "scan": task.scan,
                    "object": task.target,
                    "start": task.start,
                    "method": method,
                    "proposals": proposals,
                    "scenario": scenario,
                    "difficulty": difficulty,
                    **{k: v for k, v in record.items() if k not in ("task", "repeat")},
                }
            )
    rows.sort(key=lambda r: (order[r["method"]], r["task"], r["repeat"]))
    return rows


INT_COLUMNS = ("task", "repeat", "steps", "first_in_view", "shortest", "oracle_steps")
BOOL_COLUMNS = ("declared", "success", "swapped")
FLOAT_COLUMNS = ("reward", "confidence_end", *CONFIDENCE_COLUMNS)


def read_csv(path: Path) -> list[dict]:
    """The records :func:`write_csv` wrote to ``path``, typed again (the other columns stay text)."""
    types = {**dict.fromkeys(INT_COLUMNS, int), **dict.fromkeys(FLOAT_COLUMNS, float)}
    types.update(dict.fromkeys(BOOL_COLUMNS, lambda text: text == "True"))
    with open(path, newline="", encoding="utf-8") as fh:
        return [{k: types[k](v) if k in types else v for k, v in row.items()} for row in csv.DictReader(fh)]


def write_csv(path: Path, rows: Sequence[dict]) -> None:
    """Write records as a CSV with a header (floats rounded to 6 digits, so files compare exactly)."""
    out = io.StringIO()
    if rows:
        writer = csv.DictWriter(out, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: round(v, 6) if isinstance(v, float) else v for k, v in row.items()})
    write_text_atomic(path, out.getvalue())
