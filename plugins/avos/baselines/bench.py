"""``avos bench bayesian``: the cost of one planning step of the Bayesian planner, the new implementation beside
the reference (:mod:`avos.baselines.bayesian_reference`), and how often the two take the same action.

The planner's cost does not depend on where its boxes come from, so the benchmark needs no trained
classifier: :func:`write_oracle_store` writes a GT-proposal store whose classifier is perfect (each class's
top box is its largest ground-truth box, with one confidence).

The two planners run in lockstep (:func:`compare_planners`): the new planner's actions drive each episode, the
reference sees the same observations and draws its tie breaks from the same generator state, so every step
times both on the same map and says whether the reference would have taken the same action.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avos.baselines.base import BaselinesConfig, PolicyContext
from avos.baselines.bayesian import BayesianPolicy
from avos.baselines.bayesian_reference import ReferenceBayesianPolicy
from avos.dataset import World
from avos.dataset.instances import INSTANCE_NAMES, NUM_INSTANCES, group_of
from avos.env import EnvConfig, SearchEnv, Task, load_tables
from avos.env.tasks import task_scans
from avos.store import open_store, write_scan_features, write_store_info

ORACLE_SETTINGS = {"proposals": "gt", "embedding_model": "none"}


def oracle_arrays(world: World, scan_name: str, confidence: float) -> dict[str, np.ndarray]:
    """The store arrays of one scan under GT proposals and a perfect classifier (embeddings of width 1,
    zero)."""
    scan = world.scan(scan_name)
    n, w, h = len(scan), scan.intrinsics.width, scan.intrinsics.height
    objects = np.tile(np.array([-1, -1, -1, 0], np.float32), (n, NUM_INSTANCES, 1))
    top_boxes = np.full((n, NUM_INSTANCES, 4), -1, np.float32)
    declarable = np.zeros((n, NUM_INSTANCES), bool)
    for i, boxes in enumerate(scan.boxes):
        for x0, y0, x1, y1, instance, _ in sorted(boxes.tolist(), key=lambda b: (b[2] - b[0]) * (b[3] - b[1])):
            size = (x1 - x0) * (y1 - y0) / (w * h)
            objects[i, instance - 1] = [(x0 + x1) / 2 / w, (y0 + y1) / 2 / h, size, confidence]
            top_boxes[i, instance - 1] = [x0, y0, x1, y1]  # the largest box last, so it is kept
            declarable[i, instance - 1] = True
    in_view = np.stack([scan.has_box[:, sorted(group_of(row + 1))].any(axis=1) for row in range(NUM_INSTANCES)], axis=1)
    return {
        "objects": objects,
        "top_boxes": top_boxes,
        "view": np.zeros((n, 1), np.float32),
        "crop_index": np.full((n, NUM_INSTANCES), -1, np.int32),
        "crops": np.zeros((1, 1), np.float32),
        "declarable": declarable,
        "in_view": in_view,
        "moves": scan.moves,
        "positions": scan.positions[:, [0, 2]] / 1000.0,
        "headings": scan.headings,
    }


def write_oracle_store(world: World, out: str | Path, scans: list[str], confidence: float = 0.9) -> Path:
    """Write a GT-proposal, perfect-classifier store of ``scans`` of ``world`` at ``out``."""
    out = Path(out)
    for name in scans:
        scan = world.scan(name)
        arrays = oracle_arrays(world, name, confidence)
        write_scan_features(out / name, name, scan.image_names, arrays, ORACLE_SETTINGS, scan.present_names)
    write_store_info(out, {**ORACLE_SETTINGS, "splits": world.splits})
    return out


def random_tasks(world: World, store_dir: str | Path, scan: str, episodes: int, seed: int) -> list[Task]:
    """``episodes`` search tasks in ``scan``: a random start and a random target present in the scan."""
    features = open_store(store_dir).scan(scan)
    present = features.target_rows()
    rng = np.random.default_rng(seed)
    tasks = []
    for _ in range(episodes):
        target = INSTANCE_NAMES[int(rng.choice(present))]
        tasks.append(Task(scan, target, features.image_names[rng.integers(features.num_images)]))
    return tasks


def _timed(fn, *args):
    wall, cpu = time.perf_counter(), time.process_time()
    result = fn(*args)
    return result, time.perf_counter() - wall, time.process_time() - cpu


@dataclass
class PlanningTimes:
    """Per planning step (one ``act`` call) wall-clock and CPU seconds of one planner."""

    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    prepare: float = 0.0  # wall seconds outside the steps: resets, and the new planner's footprints

    def step(self, act, obs: dict, info: dict) -> int:
        """``act(obs, info)``: one planning step, its wall-clock and CPU time recorded."""
        action, wall, cpu = _timed(act, obs, info)
        self.wall.append(wall)
        self.cpu.append(cpu)
        return action

    @property
    def median_ms(self) -> float:
        """Median wall-clock milliseconds of a step."""
        return 1000 * statistics.median(self.wall)

    @property
    def cpu_median_ms(self) -> float:
        """Median CPU milliseconds (this process) of a step."""
        return 1000 * statistics.median(self.cpu)

    @property
    def p90_ms(self) -> float:
        """90th-percentile wall-clock milliseconds of a step."""
        return 1000 * sorted(self.wall)[int(0.9 * (len(self.wall) - 1))]


@dataclass
class Comparison:
    """The new planner beside the reference over the same steps (see :func:`compare_planners`)."""

    new: PlanningTimes
    reference: PlanningTimes
    steps: int
    agreeing: int  # steps where the reference chose the new planner's action
    episodes: int
    declared_correctly: int  # episodes (driven by the new planner) that ended in a correct declaration
    voxels: int  # of the last episode's map

    @property
    def agreement(self) -> float:
        """The share of steps where both planners took the same action."""
        return self.agreeing / max(self.steps, 1)

    @property
    def speedup(self) -> float:
        """The reference's median step time over the new planner's."""
        return statistics.median(self.reference.wall) / statistics.median(self.new.wall)


def compare_planners(
    world: World,
    store_dir: str | Path,
    tasks: Sequence[Task],
    config: BaselinesConfig,
    seed: int = 0,
    budget: int = 125,
) -> Comparison:
    """Run the new planner and the reference in lockstep on ``tasks`` and time every planning step of each.

    Parameters
    ----------
    world, store_dir
        The world and a store of it holding the tasks' scans and its training scans (for calibration).
    tasks
        Search tasks, one episode each; the new planner's actions drive it.
    config
        The baselines' settings (those of ``bayesian``).
    seed
        Episode ``k``'s tie breaks come from ``np.random.default_rng([seed, k])``; before each step the
        reference gets the new planner's generator state, so equal scores break ties equally.
    budget
        Actions per episode.

    Returns
    -------
    Comparison
        Both planners' step times, the steps where their actions agree, and the episodes' outcome. The new
        planner computes each scan's footprints at its first episode there, timed apart from the steps.
    """
    store = open_store(store_dir)
    env_config = EnvConfig(budget=budget, verify_checksums=False)
    env = SearchEnv(load_tables(store_dir, task_scans(tasks), env_config), tasks=list(tasks), config=env_config)
    context = PolicyContext(store, world, config)
    new, reference = BayesianPolicy(context), ReferenceBayesianPolicy(context)
    result = Comparison(PlanningTimes(), PlanningTimes(), 0, 0, 0, 0, 0)
    footprints = None
    for k, task in enumerate(tasks):
        obs, info = env.reset(options={"task": task})
        for policy, times in ((new, result.new), (reference, result.reference)):
            _, wall, _ = _timed(policy.reset, info, np.random.default_rng([seed, k]))
            times.prepare += wall
        if new.footprints is not footprints:  # a new scan: its footprints, once, apart from the steps
            footprints = new.footprints
            _, wall, _ = _timed(footprints.compute_all)
            result.new.prepare += wall
        while True:
            state = new.rng.bit_generator.state
            action = result.new.step(new.act, obs, info)
            reference.rng.bit_generator.state = state
            result.agreeing += result.reference.step(reference.act, obs, info) == action
            result.steps += 1
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        result.episodes += 1
        result.declared_correctly += bool(info.get("is_success"))
    result.voxels = new.map.count
    return result
