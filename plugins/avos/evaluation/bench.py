"""``avos bench eval``: where evaluation time goes.

Per method, the search protocol's episodes over a fixed task list, run by the evaluation runner exactly as
``avos eval`` runs them (:func:`~avos.evaluation.runner.run_episodes`), and timed: episodes, environment
steps, wall seconds and steps per second.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from avos import AvosError
from avos.env import Task
from avos.evaluation.methods import make_method
from avos.evaluation.runner import EpisodeRun, check_tasks, run_episodes
from avos.evaluation.subtasks import KINDS, SUBTASKS
from avos.policy import expand_seeds


@dataclass(frozen=True)
class MethodProfile:
    """One method's share of an evaluation.

    Attributes
    ----------
    method
        The method's name.
    episodes, steps
        Episodes run (tasks × repeats) and environment steps taken in them.
    seconds
        Wall-clock seconds of the method's run, building its policy included.
    cpu_seconds
        CPU seconds of this process in that run: all of it with one worker, the parent's share with more. On
        a machine shared with other jobs it says what the run itself cost.
    """

    method: str
    episodes: int
    steps: int
    seconds: float
    cpu_seconds: float

    @property
    def steps_per_second(self) -> float:
        """Environment steps per wall-clock second."""
        return self.steps / max(self.seconds, 1e-9)


def profile_eval(
    store,
    tasks: Sequence[Task],
    methods: Sequence[str],
    seed: int = 0,
    repeats_random: int = 10,
    budget: int = 125,
    workers: int = 1,
    factory=make_method,
    where: str = "task list",
    on_method: Callable[[MethodProfile], None] | None = None,
    batched: bool = True,
    executor: str = "local",
    ray_address: str | None = None,
    kind: str = "search",
) -> list[MethodProfile]:
    """Run a protocol's episodes of each method in turn and time them.

    Parameters
    ----------
    store
        The feature store folder.
    tasks, where
        The task list and its name for error messages (bad rows are refused before any episode runs).
    methods
        Method ids (``ours:RUN``, ``ours:RUN/seed_*``, ``random``, ``bayesian``, ...), timed one by one.
    seed, repeats_random, budget, workers
        As for ``avos eval``: episode seed, repeats of random methods, actions per episode, worker processes.
    factory
        Method name → policy (tests pass their own).
    on_method
        Called with each method's profile as soon as it is measured.
    batched
        As for ``avos eval``: the trained agent plays many episodes at once; False times it one by one.
    executor, ray_address
        As for ``avos eval``: local worker processes or Ray tasks.
    kind
        ``search`` or a subtask (:data:`avos.evaluation.subtasks.KINDS`), whose episodes are timed instead.

    Returns
    -------
    list of MethodProfile
        One per method, in the order given.
    """
    if kind != "search" and kind not in SUBTASKS:
        raise AvosError(f"unknown protocol {kind!r}; use search or one of {', '.join(KINDS)}.")
    prepare = SUBTASKS[kind].prepare if kind in SUBTASKS else None
    steps = SUBTASKS[kind].steps if kind in SUBTASKS else "steps"
    tables = check_tasks(store, tasks, where)
    profiles = []
    for method in expand_seeds(methods):
        run = EpisodeRun(tables, list(tasks), [method], seed, repeats_random, budget, workers, factory=factory,
                         batched=batched, executor=executor, ray_address=ray_address)  # fmt: skip
        if prepare is not None:
            prepare(run, tables, seed)
        start, cpu = time.perf_counter(), time.process_time()
        rows = run_episodes(run)
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
        profile = MethodProfile(method, len(rows), sum(int(r[steps]) for r in rows), seconds, cpu)
        profiles.append(profile)
        if on_method is not None:
            on_method(profile)
    return profiles
