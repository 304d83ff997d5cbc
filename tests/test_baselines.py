"""The simple baselines and AIC: each policy's behaviour, determinism, the registry's refusals, train-aic."""

from __future__ import annotations

import numpy as np
import pytest
from avos import AvosError
from avos.baselines import POLICIES, PolicyContext, make_policy
from avos.baselines.aic import CELLS, load_aic, save_aic, train_aic
from avos.baselines.bench import oracle_arrays, write_oracle_store
from avos.dataset.instances import INSTANCE_IDS, INSTANCE_NAMES, NUM_INSTANCES
from avos.env import SearchEnv, Task, load_tables
from avos.store import open_store, write_scan_features, write_store_info
from typer.testing import CliRunner


@pytest.fixture(scope="module")
def store_dir(tiny_world, tmp_path_factory):
    """A perfect-classifier GT store of the tiny world (every top box on its GT box, confidence 0.9)."""
    return write_oracle_store(tiny_world, tmp_path_factory.mktemp("store") / "gt", list(tiny_world.scan_names))


@pytest.fixture(scope="module")
def context(store_dir, tiny_world):
    return PolicyContext(open_store(store_dir), tiny_world)


@pytest.fixture(scope="module")
def env(store_dir):
    return SearchEnv(load_tables(store_dir), split="train")


def first_task(world, split="train", in_view=True):
    """A task in the split's first scan: the first image showing some object (or not), that object."""
    scan = world.scan(world.split(split)[0])
    for i, boxes in enumerate(scan.boxes):
        if (len(boxes) > 0) == in_view:
            target = INSTANCE_NAMES[int(boxes[0, 4]) - 1] if in_view else "red_cup"
            return Task(scan.name, target, scan.image_names[i])
    raise AssertionError("no such image")


def run(policy, env, task, seed=0, steps=None):
    """Actions and the visited images (start first) of one episode, and its last info."""
    obs, info = env.reset(options={"task": task})
    policy.reset(info, np.random.default_rng(seed))
    actions, images = [], [info["image"]]
    for _ in range(steps or env.config.budget):
        action = policy.act(obs, info)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        images.append(info["image"])
        if terminated or truncated:
            break
    return actions, images, info


def objects_with(confidence: float, row: int = 0) -> dict:
    objects = np.tile(np.array([0, -1, -1, -1, 0], np.float32), (NUM_INSTANCES, 1))
    objects[row] = [1, 0.5, 0.5, 0.1, confidence]
    return {"objects": objects, "allowed": np.ones(7, np.float32)}


def test_unknown_name_is_refused_listing_the_names(context):
    with pytest.raises(AvosError) as error:
        make_policy("greedy", context)
    assert all(name in str(error.value) for name in POLICIES)
    assert len(POLICIES) == 8


def test_options_override_the_config_and_bad_ones_are_refused(context):
    policy = make_policy("random-threshold", context, threshold=0.6)
    info = {"target": INSTANCE_NAMES[0]}
    assert not policy.wants_to_declare(objects_with(0.5), info) and policy.wants_to_declare(objects_with(0.7), info)
    assert context.config.threshold == 0.3  # the shared config is left alone
    with pytest.raises(AvosError, match="unknown option 'treshold'"):
        make_policy("random", context, treshold=0.6)
    with pytest.raises(AvosError, match="threshold"):
        make_policy("random", context, threshold=2)


def test_random_is_uniform_over_the_7_actions_and_seeded(context, env, tiny_world):
    task = first_task(tiny_world)
    policy = make_policy("random", context)
    obs, info = env.reset(options={"task": task})
    policy.reset(info, np.random.default_rng(1))
    counts = np.bincount([policy.act(obs, info) for _ in range(7000)], minlength=7)
    assert counts.min() > 850 and counts.max() < 1150
    # termination: one coin per episode, the same answer at every pose, declaring in half the episodes
    declares = []
    for seed in range(2000):
        policy.reset(info, np.random.default_rng(seed))
        answers = {policy.wants_to_declare(obs, info) for _ in range(5)}
        assert len(answers) == 1
        declares.append(answers.pop())
    assert 0.45 < np.mean(declares) < 0.55
    first, _, _ = run(policy, env, task, seed=3, steps=30)
    again, _, _ = run(policy, env, task, seed=3, steps=30)
    other, _, _ = run(policy, env, task, seed=4, steps=30)
    assert first == again and first != other


@pytest.mark.parametrize("name", ["random-threshold", "certainty-threshold"])
def test_threshold_declares_iff_the_confidence_is_above_0_3(context, name):
    policy = make_policy(name, context)
    info = {"target": INSTANCE_NAMES[0]}
    policy.reset(info, np.random.default_rng(0))
    for confidence, declares in ((0.31, True), (0.9, True), (0.3, False), (0.1, False), (0.0, False)):
        assert policy.wants_to_declare(objects_with(confidence), info) is declares
        actions = {policy.act(objects_with(confidence), info) for _ in range(200)}
        assert actions == ({0} if declares else {1, 2, 3, 4, 5, 6})
    # only the target's row counts
    assert not policy.wants_to_declare(objects_with(0.9, row=1), info)


def test_rotating_turns_clockwise_11_times_then_stops(context, env, tiny_world):
    actions, images, info = run(make_policy("rotating", context), env, first_task(tiny_world))
    assert actions == [6] * 11 + [0]  # declare ends the episode: the exploration subtask's stop
    assert len(set(images[:12])) == 12  # all 12 headings of the start position
    assert not make_policy("rotating", context).wants_to_declare(objects_with(1.0), {"target": INSTANCE_NAMES[0]})


def test_forward_only_moves_forward_and_rotates_where_it_cannot(context, env, tiny_world):
    task = first_task(tiny_world)
    obs, info = env.reset(options={"task": task})
    policy = make_policy("forward", context)
    policy.reset(info, np.random.default_rng(0))
    turned = moved = 0
    for _ in range(60):
        action = policy.act(obs, info)
        assert action == (1 if obs["allowed"][1] else 6)
        turned, moved = turned + (action == 6), moved + (action == 1)
        obs, *_, info = env.step(action)
    assert turned and moved


def test_random_unvisited_never_revisits_while_an_unvisited_neighbour_exists(context, env, tiny_world):
    task = first_task(tiny_world)
    features = context.scan(task.scan)
    actions, images, _ = run(make_policy("random-unvisited", context), env, task, seed=5)
    assert 0 not in actions and len(actions) == env.config.budget
    visited, fresh_moves = set(), 0
    for action, here, there in zip(actions, images[:-1], images[1:], strict=True):
        i = features.image_index(here)
        visited.add(i)
        neighbours = [int(j) for j in features.moves[i] if j >= 0]
        if any(j not in visited for j in neighbours):
            assert features.image_index(there) not in visited
            fresh_moves += 1
        assert features.moves[i, action - 1] >= 0  # always a legal move
    assert fresh_moves > 50
    again, _, _ = run(make_policy("random-unvisited", context), env, task, seed=5)
    assert again == actions


def graded_store(world, out):
    """A store whose target confidence grows with the box's size (so approaching pays), 0.9 at most."""
    for name in world.scan_names:
        arrays = oracle_arrays(world, name, 0.9)
        size = arrays["objects"][..., 2]
        arrays["objects"][..., 3] = np.where(size > 0, np.minimum(0.9, 0.1 + 6 * np.sqrt(np.maximum(size, 0))), 0)
        scan = world.scan(name)
        write_scan_features(out / name, name, scan.image_names, arrays, {"proposals": "gt", "embedding_model": "none"})
    write_store_info(out, {"proposals": "gt", "embedding_model": "none", "splits": world.splits})
    return out


def confidence_after_10(policy, env, tasks) -> float:
    """Mean target confidence after 10 moves."""
    finals = []
    for task in tasks:
        obs, info = env.reset(options={"task": task})
        policy.reset(info, np.random.default_rng(0))
        for _ in range(10):
            obs, *_, info = env.step(policy.act(obs, info))
        finals.append(obs["objects"][INSTANCE_IDS[task.target] - 1, 4])
    return float(np.mean(finals))


def test_aic_learns_to_approach_and_declares_above_0_5(tiny_world, tmp_path):
    store = open_store(graded_store(tiny_world, tmp_path / "graded"))
    trained = train_aic(store, tiny_world.split("train"))
    save_aic(tmp_path / "aic.npz", trained)
    np.testing.assert_array_equal(load_aic(tmp_path / "aic.npz"), trained["weights"])
    np.testing.assert_array_equal(train_aic(store, tiny_world.split("train"))["weights"], trained["weights"])
    context = PolicyContext(store, tiny_world)
    context.config.aic_weights = tmp_path / "aic.npz"
    # approaching tasks in every scan: the target in view, its confidence below 0.5
    tasks, before = [], []
    for name in tiny_world.scan_names:
        scan = store.scan(name)
        conf = np.asarray(scan.objects[..., 3])
        images, rows = np.nonzero(np.asarray(scan.in_view) & (conf > 0) & (conf < 0.5))
        for k in np.random.default_rng(0).choice(len(images), size=min(25, len(images)), replace=False):
            tasks.append(Task(name, INSTANCE_NAMES[rows[k]], scan.image_names[images[k]]))
            before.append(conf[images[k], rows[k]])
    env = SearchEnv(load_tables(store.path), tasks=tasks)
    before = float(np.mean(before))
    after_aic = confidence_after_10(make_policy("aic", context, aic_threshold=1.0), env, tasks)
    after_random = confidence_after_10(make_policy("random-threshold", context, threshold=1.0), env, tasks)
    assert after_aic > before + 0.05 and after_aic > after_random + 0.1
    aic = make_policy("aic", context)
    info = {"target": INSTANCE_NAMES[0]}
    assert aic.act(objects_with(0.51), info) == 0 and aic.wants_to_declare(objects_with(0.51), info)
    assert aic.act(objects_with(0.49), info) != 0 and not aic.wants_to_declare(objects_with(0.49), info)


def test_aic_without_weights_says_how_to_train_them(context, tmp_path):
    with pytest.raises(AvosError, match="avos train-aic"):
        make_policy("aic", context)
    with pytest.raises(AvosError, match="avos train-aic"):
        make_policy("aic", context, aic_weights=tmp_path / "missing.npz")
    (tmp_path / "bad.npz").write_text("not numpy")
    with pytest.raises(AvosError, match="not an AIC weights file"):
        make_policy("aic", context, aic_weights=tmp_path / "bad.npz")


def test_train_aic_command_writes_weights_that_load(store_dir, tmp_path):
    from avos_cli.main import app

    out = tmp_path / "aic.npz"
    result = CliRunner().invoke(app, ["train-aic", "--store", str(store_dir), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert load_aic(out).shape == (CELLS, 6)
    result = CliRunner().invoke(app, ["train-aic", "--store", str(store_dir), "--out", str(out), "--split", "nope"])
    assert result.exit_code == 2 and "no split 'nope'" in result.output
