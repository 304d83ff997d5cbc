"""``avos bench bayesian``: the cost of one planning step of the Bayesian planner on a world's scan.

The planner's cost does not depend on where its boxes come from, so the benchmark needs no trained
classifier: :func:`write_oracle_store` writes a GT-proposal store whose classifier is perfect (each class's
top box is its largest ground-truth box, with one confidence).
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avos.baselines.base import BaselinesConfig, PolicyContext
from avos.baselines.bayesian import BayesianPolicy
from avos.dataset import World
from avos.dataset.instances import INSTANCE_NAMES, NUM_INSTANCES, group_of
from avos.env import SearchEnv, Task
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
        write_scan_features(out / name, name, scan.image_names, oracle_arrays(world, name, confidence), ORACLE_SETTINGS)
    write_store_info(out, {**ORACLE_SETTINGS, "splits": world.splits})
    return out


@dataclass
class PlanningTimes:
    """Per planning step (one ``act`` call) wall-clock and CPU seconds, and what the episodes did."""

    wall: list[float]
    cpu: list[float]
    voxels: int
    episodes: int
    declared_correctly: int

    @property
    def median_ms(self) -> float:
        return 1000 * statistics.median(self.wall)

    @property
    def cpu_median_ms(self) -> float:
        return 1000 * statistics.median(self.cpu)


def bench_bayesian(
    world: World, store_dir: str | Path, scan: str, episodes: int, seed: int, config: BaselinesConfig
) -> PlanningTimes:
    """Run ``episodes`` search episodes of the planner on ``scan`` (random start, random present target)
    and time every planning step."""
    store = open_store(store_dir)
    env = SearchEnv(store_dir, tasks=[Task(scan, "red_cup", world.scan(scan).image_names[0])])
    policy = BayesianPolicy(PolicyContext(store, world, config))
    features = store.scan(scan)
    present = np.flatnonzero(np.asarray(features.in_view).any(axis=0))
    rng = np.random.default_rng(seed)
    wall, cpu, correct = [], [], 0
    for _ in range(episodes):
        target = INSTANCE_NAMES[int(rng.choice(present))]
        task = Task(scan, target, features.image_names[rng.integers(features.num_images)])
        obs, info = env.reset(options={"task": task})
        policy.reset(info, rng)
        done = False
        while not done:
            w0, c0 = time.perf_counter(), time.process_time()
            action = policy.act(obs, info)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        correct += bool(info.get("is_success"))
    return PlanningTimes(wall, cpu, policy.map.count, episodes, correct)
