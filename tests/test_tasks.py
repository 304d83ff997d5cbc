"""Task lists (the 3-column CSV), the test task lists of `avos make-tasks` and training task draws."""

import dataclasses

import numpy as np
import pytest
from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS, INSTANCE_NAMES, TEST_OBJECTS, TRAINING_OBJECTS
from avos.env import Task, load_tables
from avos.env.rules import EnvConfig
from avos.env.synthetic import synthetic_scan_features, write_synthetic_store
from avos.env.tasks import TrainingPool
from avos.evaluation import make_tasks, read_tasks, write_tasks
from avos.evaluation.tasks import make_test_tasks, validation_tasks
from avos.store import ARRAY_DTYPES, write_scan_features, write_store_info

TASKS = [
    Task("Home_005_2", "mahatma_rice", "000520000010101.jpg"),
    Task("Home_001_2", "coca_cola_glass_bottle", "000120000230101.jpg"),
]


def test_write_then_read_round_trips_in_the_reference_format(tmp_path):
    path = tmp_path / "tasks.csv"
    write_tasks(path, TASKS)
    assert path.read_text() == (
        "Home_005_2,mahatma_rice,000520000010101.jpg\nHome_001_2,coca_cola_glass_bottle,000120000230101.jpg\n"
    )
    assert read_tasks(path) == TASKS


def test_blank_lines_and_spaces_are_tolerated(tmp_path):
    path = tmp_path / "tasks.csv"
    path.write_text("\nHome_005_2, mahatma_rice ,000520000010101.jpg\n\n")
    assert read_tasks(path) == TASKS[:1]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "Home_005_2,mahatma_rice,000520000010101.jpg\nHome_005_2,mahatma_rice\n",
            "row 2: expected 3 fields",
        ),
        ("Home_005_2,mahatma_rice,a.jpg,extra\n", "row 1: expected 3 fields"),
        ("Home_005_2,,000520000010101.jpg\n", "row 1: expected 3 fields"),
        ("scene,object,start_image\n", "row 1: unknown object 'object'"),
        ("Home_005_2,rice,000520000010101.jpg\n", "row 1: unknown object 'rice'"),
        ("\n\n", "no rows"),
    ],
)
def test_malformed_rows_are_refused_naming_the_row(tmp_path, text, message):
    path = tmp_path / "tasks.csv"
    path.write_text(text)
    with pytest.raises(AvosError, match=message):
        read_tasks(path)


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(AvosError, match="not found"):
        read_tasks(tmp_path / "none.csv")


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    splits = {"train": ["Home_001_1", "Home_002_1"], "test": ["Home_003_1"]}
    store = write_synthetic_store(tmp_path_factory.mktemp("tasks") / "store", splits, side=3, dim=4)
    return load_tables(store, ["Home_001_1", "Home_002_1", "Home_003_1"], EnvConfig())


def test_training_draws_cover_the_split_the_present_objects_and_every_start(tables):
    pool = TrainingPool.build(tables, ["Home_001_1", "Home_002_1"])
    starts, rows = pool.sample(tables, np.random.default_rng(0).random((20000, 3)))
    scans = tables.scan_of[starts]
    assert set(scans.tolist()) == {0, 1}  # never the test scan
    assert abs((scans == 0).mean() - 0.5) < 0.02  # scans uniformly
    training = {INSTANCE_IDS[n] - 1 for n in TRAINING_OBJECTS}
    for s in (0, 1):
        present = set(tables.present_rows(s).tolist()) & training
        drawn = rows[scans == s]
        assert set(drawn.tolist()) == present  # exactly the training objects present in the scan
        counts = np.bincount(drawn, minlength=33)[sorted(present)]
        assert counts.min() > 0.7 * counts.mean()  # objects uniformly
        local = starts[scans == s] - tables.offsets[s]
        size = tables.offsets[s + 1] - tables.offsets[s]
        assert set(local.tolist()) == set(range(size))  # every image can start


def test_extreme_uniforms_stay_in_range(tables):
    pool = TrainingPool.build(tables, ["Home_001_1"])
    starts, rows = pool.sample(tables, np.array([[0.0, 0.0, 0.0], [np.nextafter(1, 0)] * 3]))
    assert starts[0] == 0 and starts[1] == tables.offsets[1] - 1
    assert rows[0] == pool.rows[0, 0] and rows[1] == pool.rows[0, pool.counts[0] - 1]


def test_unknown_objects_and_objects_never_present_are_refused(tables):
    with pytest.raises(AvosError, match="unknown object 'mug'"):
        TrainingPool.build(tables, ["Home_001_1"], ["mug"])
    absent = [n for n, i in INSTANCE_IDS.items() if i - 1 not in tables.present_rows(0)]
    with pytest.raises(AvosError, match="shows any of the"):
        TrainingPool.build(tables, ["Home_001_1"], absent)


def test_make_tasks_draws_starts_per_present_pair(tables):
    objects = ["red_cup", "mahatma_rice", "tapatio_hot_sauce", "advil_liqui_gels"]
    scans = ["Home_003_1", "Home_001_1"]
    tasks = make_tasks(tables, scans, objects, starts_per_pair=5, seed=4)
    assert tasks == make_tasks(tables, scans, objects, starts_per_pair=5, seed=4)
    pairs = [(s, o) for s in scans for o in objects if INSTANCE_IDS[o] - 1 in tables.present_rows(tables.scan_index(s))]
    assert [(t.scan, t.target) for t in tasks] == [p for p in pairs for _ in range(5)]
    for k in range(0, len(tasks), 5):
        assert len({t.start for t in tasks[k : k + 5]}) == 5  # without replacement
    in_view = make_tasks(tables, scans, objects, starts_per_pair=3, seed=0, target_in_view=True)
    for task in in_view:
        s = tables.scan_index(task.scan)
        image = tables.image_index(s, task.start)
        assert tables.in_view[image * 33 + INSTANCE_IDS[task.target] - 1]


@pytest.fixture(scope="module")
def lookalike_tables(tmp_path_factory):
    """One training scan where only softsoap_white and red_cup stand: the soap group is in view (white is
    there), so the store's group-level ``in_view`` marks softsoap_gold and softsoap_clear as well."""
    scan = "Home_001_1"
    f = synthetic_scan_features(scan, side=3, dim=4, rng=np.random.default_rng(1))
    in_view = np.zeros_like(f.in_view)
    soap = [INSTANCE_IDS[n] - 1 for n in ("softsoap_clear", "softsoap_gold", "softsoap_white")]
    in_view[: len(in_view) // 2, soap] = True
    in_view[len(in_view) // 2 :, INSTANCE_IDS["red_cup"] - 1] = True
    in_view[0, INSTANCE_IDS["mahatma_rice"] - 1] = True  # in view but not in the present list: not a target
    arrays = {name: getattr(f, name) for name in ARRAY_DTYPES} | {"in_view": in_view}
    root = tmp_path_factory.mktemp("lookalike") / "store"
    write_scan_features(root / scan, scan, f.image_names, arrays, {"proposals": "gt"}, ["softsoap_white", "red_cup"])
    write_store_info(root, {"proposals": "gt", "splits": {"train": {scan: ""}}})
    return load_tables(root, [scan], EnvConfig())


WHITE_AND_CUP = {"softsoap_white", "red_cup"}


def test_training_draws_target_present_instances_only_not_their_lookalikes(lookalike_tables):
    pool = TrainingPool.build(lookalike_tables, ["Home_001_1"])
    _, rows = pool.sample(lookalike_tables, np.random.default_rng(0).random((2000, 3)))
    assert {INSTANCE_NAMES[r] for r in rows} == WHITE_AND_CUP
    tasks = validation_tasks(lookalike_tables, count=200, seed=3)
    assert {t.target for t in tasks} == WHITE_AND_CUP


def test_make_tasks_targets_present_instances_only(lookalike_tables):
    objects = ["softsoap_gold", "softsoap_white", "softsoap_clear", "red_cup", "mahatma_rice"]
    tasks = make_tasks(lookalike_tables, ["Home_001_1"], objects, starts_per_pair=4, seed=0)
    assert [t.target for t in tasks] == ["softsoap_white"] * 4 + ["red_cup"] * 4
    with pytest.raises(AvosError, match="shows any of the"):
        TrainingPool.build(lookalike_tables, ["Home_001_1"], ["softsoap_gold", "softsoap_clear"])


@pytest.mark.parametrize("kind, per_pair", [("search", 2), ("approach", 1)])
def test_test_tasks_are_drawn_in_the_test_scans_for_the_test_objects(tiny_world, kind, per_pair):
    tasks, scans = make_test_tasks(tiny_world, kind, per_pair, seed=0)
    assert scans == tiny_world.split("test_arrangement") + tiny_world.split("test_apartment") and scans
    assert {t.scan for t in tasks} <= set(scans) and {t.target for t in tasks} <= set(TEST_OBJECTS)
    expected = make_tasks(tiny_world, scans, TEST_OBJECTS, per_pair, 0, target_in_view=kind == "approach")
    assert tasks == expected and make_test_tasks(tiny_world, kind, per_pair, seed=0)[0] == tasks


def test_tasks_of_another_split_are_for_the_training_objects(tiny_world):
    tasks, scans = make_test_tasks(tiny_world, "search", 2, seed=0, split="train")
    assert scans == tiny_world.split("train") and {t.scan for t in tasks} == set(scans)
    assert {t.target for t in tasks} <= set(TRAINING_OBJECTS) and tasks
    assert tasks == make_tasks(tiny_world, scans, TRAINING_OBJECTS, 2, 0)
    with pytest.raises(AvosError, match="unknown split 'nope'"):
        make_test_tasks(tiny_world, split="nope")


def test_test_tasks_refuse_an_unknown_kind_and_a_world_without_test_scans(tiny_world):
    with pytest.raises(AvosError, match=r"--kind 'walk': use search or approach\."):
        make_test_tasks(tiny_world, "walk")
    splits = {"train": tiny_world.splits["train"], "test_arrangement": {}, "test_apartment": {}}
    train_only = dataclasses.replace(tiny_world, splits=splits)
    with pytest.raises(AvosError, match="no test scans in its splits"):
        make_test_tasks(train_only)
