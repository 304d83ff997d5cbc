"""Speed of the environments on a synthetic in-memory feature store (``avos bench env``).

Actions are uniform over all 7, so an episode lasts 7 steps on average and resets are frequent; that is the
slow case for the batched env.
"""

from __future__ import annotations

import platform
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos.dataset.instances import NUM_INSTANCES
from avos.env.rules import NUM_ACTIONS, EnvConfig
from avos.env.search_env import SearchEnv
from avos.env.tables import SearchTables
from avos.env.vec_env import SearchVecEnv


@dataclass
class Rate:
    """Steps per second over repeats: by the wall clock (median and all) and per CPU-second of this process.

    On a shared machine the wall-clock rate also measures the other processes; the CPU rate does not.
    """

    median: float
    repeats: list[float]
    cpu_median: float


def _measure(run, steps_per_call: int, repeats: int) -> Rate:
    walls, cpus = [], []
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        calls = run()
        walls.append(calls * steps_per_call / (time.perf_counter() - wall))
        cpus.append(calls * steps_per_call / max(time.process_time() - cpu, 1e-9))
    return Rate(statistics.median(walls), walls, statistics.median(cpus))


def bench_search_env(tables: SearchTables, steps: int, repeats: int, config: EnvConfig, seed: int = 0) -> Rate:
    """Steps/s of one :class:`SearchEnv` under uniform random actions (resets included)."""
    env = SearchEnv(tables, config=config)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, NUM_ACTIONS, steps).tolist()

    def run() -> int:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        return steps

    return _measure(run, 1, repeats)


def bench_vec_env(
    tables: SearchTables,
    n_envs: int,
    steps: int,
    repeats: int,
    config: EnvConfig,
    seed: int = 0,
    observation: str = "full",
) -> Rate:
    """Episode-steps/s of a :class:`SearchVecEnv` of ``n_envs`` slots under uniform random actions.

    ``observation`` is the env's: ``"full"`` (embeddings) or ``"index"`` (embedding table rows).
    """
    venv = SearchVecEnv(tables, n_envs, config=config, seed=seed, observation=observation)
    venv.reset()
    actions = np.random.default_rng(seed).integers(0, NUM_ACTIONS, (steps, n_envs))

    def run() -> int:
        for a in actions:
            venv.step(a)
        return steps

    run()  # warm up: page in the tables and the buffers
    return _measure(run, n_envs, repeats)


def bench_copy_floor(n_envs: int, dim: int, steps: int, repeats: int, config: EnvConfig) -> Rate:
    """Episode-steps/s of merely copying ``n_envs`` observations per step (a contiguous memory copy).

    No environment that returns fresh observation arrays of this size can step faster on this machine:
    this is the memory-bandwidth ceiling the batched env's rate should be read against.
    """
    sources = 8  # more than the caches hold, as the env's tables are
    width = 2 * dim * np.dtype(config.embedding_dtype).itemsize + (NUM_INSTANCES * 5 + NUM_ACTIONS) * 4
    source = [np.ones((n_envs, width), np.uint8) for _ in range(sources)]
    target = [np.empty((n_envs, width), np.uint8) for _ in range(2)]

    def run() -> int:
        for k in range(steps):
            np.copyto(target[k & 1], source[k % sources])
        return steps

    run()
    return _measure(run, n_envs, repeats)


def bench_cases(
    tables: SearchTables, episodes: Sequence[int], dtypes: Sequence[str], index: bool, steps: int, repeats: int
) -> list[tuple[str, str, int, Rate]]:
    """The matrix of ``avos bench env``: every environment, observation and batch size it times.

    Parameters
    ----------
    tables
        The store to step over (e.g. :func:`avos.env.synthetic.synthetic_tables`).
    episodes
        Batch sizes of :class:`SearchVecEnv`; the largest one also times the memory-copy ceiling
        (:func:`bench_copy_floor`).
    dtypes
        Embedding observation dtypes (``float32``, ``float16``): each times :class:`SearchEnv` and the batched
        env at every size.
    index
        Also time the batched env with index observations at every size.
    steps
        Episode-steps per repeat; a batched env of ``n`` episodes takes ``steps // n`` steps, at least 100.
    repeats
        Timed repeats per case.

    Returns
    -------
    list of (environment, observation, episodes, Rate)
        In the order timed: per dtype SearchEnv, the batched env per size, the ceiling; then the index cases.
    """

    def batched(n: int) -> int:
        return max(steps // n, 100)

    cases = []
    for dtype in dtypes:
        config = EnvConfig(embedding_dtype=dtype)
        cases.append(("SearchEnv", dtype, 1, bench_search_env(tables, steps, repeats, config)))
        for n in episodes:
            cases.append(("SearchVecEnv", dtype, n, bench_vec_env(tables, n, batched(n), repeats, config)))
        if episodes:
            n = max(episodes)
            floor = bench_copy_floor(n, tables.embedding_dim, batched(n), repeats, config)
            cases.append(("memory-copy ceiling", dtype, n, floor))
    if index:
        for n in episodes:
            rate = bench_vec_env(tables, n, batched(n), repeats, EnvConfig(), observation="index")
            cases.append(("SearchVecEnv", "index", n, rate))
    return cases


def machine() -> str:
    """A one-line description of this machine, for the benchmark's report."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    system = f"{platform.system()} {platform.release()}"
    return f"{cpu}, {system}, Python {platform.python_version()}, NumPy {np.__version__}"
