"""The Bayesian voxel planner: the map and its precomputed traces and footprints, the acceptance tests (target
in front → declares correctly, target absent → never declares), determinism, agreement with the whole-grid
reference, and `avos bench bayesian`."""

from __future__ import annotations

import numpy as np
import pytest
from avos import AvosError
from avos.baselines import PolicyContext, make_policy
from avos.baselines.bayesian import voxel_weights
from avos.baselines.bench import compare_planners, oracle_arrays, random_tasks, write_oracle_store
from avos.baselines.voxels import VoxelMap, cast_masses
from avos.dataset.instances import INSTANCE_NAMES, NUM_INSTANCES, group_of
from avos.env import SearchEnv, Task, load_tables
from avos.store import open_store, write_scan_features
from typer.testing import CliRunner


def absent_object(scan) -> str:
    """The first instance whose look-alike group the scan never shows."""
    return next(INSTANCE_NAMES[i] for i in range(NUM_INSTANCES) if not scan.has_box[:, sorted(group_of(i + 1))].any())


@pytest.fixture(scope="module")
def store_dir(tiny_world, tmp_path_factory):
    """A perfect-classifier GT store of the tiny world where the objects absent from a scan have false alarms:
    in every image with boxes, each one's top box is another object's, with a confidence up to 0.3."""
    out = write_oracle_store(tiny_world, tmp_path_factory.mktemp("store") / "gt", list(tiny_world.scan_names))
    rng = np.random.default_rng(0)
    for name in tiny_world.scan_names:
        scan = tiny_world.scan(name)
        arrays = oracle_arrays(tiny_world, name, 0.9)
        absent = np.flatnonzero(~np.asarray(arrays["in_view"]).any(axis=0))
        w, h = scan.intrinsics.width, scan.intrinsics.height
        for i, boxes in enumerate(scan.boxes):
            for row in absent if len(boxes) else ():
                x0, y0, x1, y1 = boxes[rng.integers(len(boxes))][:4].tolist()
                size = (x1 - x0) * (y1 - y0) / (w * h)
                arrays["objects"][i, row] = [(x0 + x1) / 2 / w, (y0 + y1) / 2 / h, size, rng.uniform(0, 0.3)]
                arrays["top_boxes"][i, row] = [x0, y0, x1, y1]
        write_scan_features(out / name, name, scan.image_names, arrays, {"proposals": "gt", "embedding_model": "none"})
    return out


@pytest.fixture(scope="module")
def context(store_dir, tiny_world):
    return PolicyContext(open_store(store_dir), tiny_world)


def episode(context, task, seed=0):
    """Actions and the last step's (terminated, info) of one planner episode."""
    env = SearchEnv(load_tables(context.store.path), tasks=[task])
    policy = make_policy("bayesian", context)
    obs, info = env.reset()
    policy.reset(info, np.random.default_rng(seed))
    actions = []
    while True:
        actions.append(policy.act(obs, info))
        obs, _, terminated, truncated, info = env.step(actions[-1])
        if terminated or truncated:
            return actions, terminated, info


def test_the_map_frees_crossed_voxels_marks_the_end_and_casts_up_to_it():
    grid = VoxelMap(np.zeros(3), (30, 3, 3), 0.1, 5.0)
    origin, direction = np.array([0.03, 0.15, 0.15]), np.array([[1.0, 0.0, 0.0]])
    ends = grid.integrate(origin, direction, np.array([2.0]))  # ends at x = 2.03, in voxel 20
    voxel = [grid.index(np.array([x + 0.05, 0.15, 0.15])) for x in np.arange(30) / 10]
    assert ends[0] == voxel[20] and grid.occupied()[voxel[20]] and grid.occupied().sum() == 1
    assert grid.free()[voxel[:19]].all() and grid.free().sum() == 19  # voxel 19, before the hit, stays unknown
    seen = grid.cast(origin, direction, grid.occupied())
    assert seen[voxel[:21]].all() and seen.sum() == 21  # up to the surface, not beyond
    assert grid.integrate(origin, direction, np.array([0.0]))[0] == -1  # no reading: nothing added
    assert grid.occupied().sum() == 1 and grid.free().sum() == 19


def random_rays(rng, count):
    directions = rng.normal(size=(count, 3))
    return directions / np.linalg.norm(directions, axis=1, keepdims=True)


def test_a_traced_view_adds_what_integrating_it_adds():
    rng = np.random.default_rng(1)
    whole, traced = VoxelMap(np.zeros(3), (20, 8, 20), 0.1, 1.5), VoxelMap(np.zeros(3), (20, 8, 20), 0.1, 1.5)
    for _ in range(5):
        origin, directions = rng.uniform([0.5, 0.3, 0.5], [1.5, 0.5, 1.5]), random_rays(rng, 60)
        lengths = np.where(rng.random(60) < 0.1, 0.0, rng.uniform(0.05, 2.0, 60))  # no readings, beyond range
        ends = whole.integrate(origin, directions, lengths)
        trace = traced.trace(origin, directions, lengths)
        traced.add(trace)
        assert (trace.ends == ends).all() and (trace.lengths == lengths).all()
        assert (traced.hits == whole.hits).all() and (traced.passes == whole.passes).all()
        alone = whole.empty()
        alone.add(trace)
        assert np.array_equal(trace.touched, np.flatnonzero((alone.hits > 0) | (alone.passes > 0)))


def test_one_cast_of_all_candidates_sees_what_each_cast_sees():
    rng = np.random.default_rng(2)
    grid = VoxelMap(np.zeros(3), (20, 8, 20), 0.1, 1.5)
    for _ in range(10):  # some surfaces and free space to stop and pass the casts
        grid.integrate(rng.uniform(0.5, 1.5, 3) * [1, 0.4, 1], random_rays(rng, 80), rng.uniform(0.2, 1.2, 80))
    occupied, weights = grid.occupied(), rng.random(grid.count)
    candidates = [(rng.uniform([0.2, 0.3, 0.2], [1.8, 0.5, 1.8]), random_rays(rng, 30)) for _ in range(6)]
    masses = cast_masses([grid.footprint(o, d) for o, d in candidates], occupied, weights)
    expected = [weights[grid.cast(o, d, occupied)].sum() for o, d in candidates]
    assert masses == pytest.approx(expected, rel=1e-12) and len(set(np.round(expected, 6))) == 6
    assert len(cast_masses([], occupied, weights)) == 0


def test_declares_correctly_when_the_target_stands_in_front_of_the_start(context, tiny_world):
    scan = tiny_world.scan(tiny_world.split("test_arrangement")[0])
    # the largest ground-truth box of the scan: its object fills the start view
    area, image, instance = max(
        ((b[2] - b[0]) * (b[3] - b[1]), i, int(b[4])) for i, boxes in enumerate(scan.boxes) for b in boxes
    )
    task = Task(scan.name, INSTANCE_NAMES[instance - 1], scan.image_names[image])
    actions, terminated, info = episode(context, task)
    assert terminated and info["is_success"] and len(actions) <= 3


def test_never_declares_when_the_target_is_absent(context, tiny_world):
    for split in ("test_arrangement", "train"):
        scan = tiny_world.scan(tiny_world.split(split)[0])
        actions, terminated, info = episode(context, Task(scan.name, absent_object(scan), scan.image_names[0]))
        assert not terminated and len(actions) == 125 and 0 not in actions
        assert len({a for a in actions}) > 1  # it moves, not just turns in place


def test_same_seed_same_actions(context, tiny_world):
    scan = tiny_world.scan(tiny_world.split("train")[1])
    task = Task(scan.name, INSTANCE_NAMES[scan.present_ids[0] - 1], scan.image_names[5])
    first, _, _ = episode(context, task, seed=7)
    assert episode(context, task, seed=7)[0] == first


def test_the_step_updates_keep_the_whole_grid_state(context, tiny_world):
    """After every step the surfaces, weights and their total, kept up to date on the voxels in view only,
    equal those recomputed over the whole grid."""
    scan = tiny_world.scan(tiny_world.split("test_arrangement")[0])
    task = Task(scan.name, INSTANCE_NAMES[scan.present_ids[0] - 1], scan.image_names[3])
    env, policy = SearchEnv(load_tables(context.store.path), tasks=[task]), make_policy("bayesian", context)
    obs, info = env.reset()
    policy.reset(info, np.random.default_rng(0))
    for _ in range(30):
        action = policy.act(obs, info)
        occupied = policy.map.occupied()
        weights = voxel_weights(policy.belief, occupied, policy.map.passes, policy.config.surface_rate)
        assert (policy._occupied == occupied).all() and policy._weights == pytest.approx(weights, rel=1e-12)
        assert policy._total == pytest.approx(weights.sum(), rel=1e-9) and policy.belief.max() <= 1
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break


def test_the_planner_acts_as_the_whole_grid_reference(context, tiny_world):
    tasks = []
    for split in ("test_arrangement", "train"):
        scan = tiny_world.split(split)[0]
        tasks += random_tasks(tiny_world, context.store.path, scan, 6, seed=3)
    result = compare_planners(tiny_world, context.store.path, tasks, context.config, seed=5)
    assert result.episodes == 12 and result.steps > 12 * 5
    assert result.agreement >= 0.99, f"{result.agreeing} of {result.steps} steps agree"


def test_it_needs_the_world(context):
    with pytest.raises(AvosError, match="needs the world"):
        make_policy("bayesian", PolicyContext(context.store, None))


def test_bench_bayesian_command_reports_the_median(tiny_world_path):
    from avos_cli.main import app

    args = ["bench", "bayesian", "--world", str(tiny_world_path), "--episodes", "1"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "median" in result.output and "Home_101_2" in result.output
    assert "reference (whole grid)" in result.output and "new (footprints)" in result.output
    assert "same action in" in result.output
    result = CliRunner().invoke(app, [*args, "--set", "bayesian.voxel_size=-1"])
    assert result.exit_code == 2 and "bayesian.voxel_size" in result.output
