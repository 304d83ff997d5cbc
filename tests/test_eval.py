"""Evaluation: metrics on hand-made episodes, reproducible episodes over workers, refusals naming the row."""

import json
import math

import numpy as np
import pytest
from avos import AvosError
from avos.env import Task
from avos.env.synthetic import write_synthetic_store
from avos.evaluation import read_tasks, write_tasks
from avos.evaluation.metrics import episode_summary, grouped, mean_interval, spl, wilson_interval
from avos.evaluation.runner import check_tasks, scan_groups
from avos.evaluation.search import evaluate_search
from avos.store import open_store, write_store_info

SCANS = {"Home_005_2": "simple", "Home_003_2": "hard", "Home_015_1": "simple"}


class CoinPolicy:
    """A random policy for the tests: uniform actions, declares with probability 1/2 when asked."""

    name = "coin"

    def reset(self, info, rng):
        self.rng = rng

    def act(self, obs, info):
        return int(self.rng.integers(7))

    def wants_to_declare(self, obs, info):
        return bool(self.rng.random() < 0.5)


def coin_factory(name, tables):
    if name not in ("random", "coin"):
        raise AvosError(f"unknown method {name!r}; use one of random, coin.")
    return CoinPolicy()


def make_store(root):
    """A synthetic store with two test scenarios and difficulties in store.json."""
    write_synthetic_store(root, {"test": list(SCANS)}, side=4, dim=8, seed=3)
    info = json.loads((root / "store.json").read_text())
    info["splits"] = {
        "train": {},
        "test_arrangement": {s: d for s, d in SCANS.items() if s.endswith("_2")},
        "test_apartment": {"Home_015_1": "simple"},
    }
    del info["schema_version"]
    write_store_info(root, info)
    return root


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("eval") / "store")


def some_tasks(store, per_scan=4):
    s = open_store(store)
    tasks = []
    for scan in SCANS:
        names = s.scan(scan).image_names
        for i in range(per_scan):
            tasks.append(Task(scan, ["mahatma_rice", "red_cup"][i % 2], names[(7 * i) % len(names)]))
    return tasks


# -- metrics -------------------------------------------------------------------------------------------
def test_wilson_interval_known_values():
    lo, hi = wilson_interval(2, 4)
    assert lo == pytest.approx(0.1500, abs=1e-4) and hi == pytest.approx(0.8500, abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    assert all(math.isnan(x) for x in wilson_interval(0, 0))


def test_mean_interval_is_student_t():
    mean, lo, hi = mean_interval([4, 6])
    assert mean == 5 and lo == pytest.approx(5 - 12.7062, abs=1e-3) and hi == pytest.approx(5 + 12.7062, abs=1e-3)
    assert math.isnan(mean_interval([3])[1]) and math.isnan(mean_interval([])[0])


def test_intervals_stay_in_the_quantitys_range_and_need_two_episodes():
    mean, lo, hi = mean_interval([4, 6], bounds=(1.0, 5.5))
    assert mean == 5 and lo == 1.0 and hi == 5.5  # the t interval is 5 ± 12.7
    two = episode_summary([{"success": True, "steps": 1, "shortest": 1}, {"success": True, "steps": 11, "shortest": 1}])
    assert two["mean_success_length_ci"][0] == 1.0 and two["mean_success_length_ci"][1] > 6  # t alone: -57.5
    assert 0.0 <= two["spl_ci"][0] and two["spl_ci"][1] == 1.0  # SPL .55 ± 5.7 before clipping
    one = episode_summary([{"success": True, "steps": 3, "shortest": 2}])
    assert one["success_rate"] == 1.0 and one["spl"] == pytest.approx(2 / 3)
    assert one["success_rate_ci"] == one["mean_success_length_ci"] == one["spl_ci"] == [None, None]


def test_spl_of_single_episodes():
    assert spl(True, 4, 4) == 1.0
    assert spl(True, 3, 6) == 0.5
    assert spl(True, 5, 2) == 1.0  # a path shorter than the shortest counts as the shortest
    assert spl(False, 3, 3) == 0.0
    assert spl(True, -1, 3) == 0.0


def test_summary_of_hand_made_episodes():
    episodes = [
        {"success": True, "steps": 4, "shortest": 4},
        {"success": True, "steps": 6, "shortest": 3},
        {"success": False, "steps": 125, "shortest": 2},
        {"success": False, "steps": 1, "shortest": -1},
    ]
    s = episode_summary(episodes)
    assert s["episodes"] == 4 and s["successes"] == 2 and s["success_rate"] == 0.5
    assert s["success_rate_ci"] == pytest.approx([0.15, 0.85], abs=1e-4)
    assert s["mean_success_length"] == 5.0
    assert s["spl"] == pytest.approx(0.375)
    assert s["spl_ci"][0] < 0.375 < s["spl_ci"][1]


def test_grouped_nests_by_each_key():
    episodes = [{"success": i % 3 == 0, "steps": i + 1, "shortest": 1, "a": "x" if i < 4 else "y", "b": str(i % 2)}
                for i in range(6)]  # fmt: skip
    g = grouped(episodes, [lambda e: e["a"], lambda e: e["b"]])
    assert g["all"]["episodes"] == 6 and g["all"]["successes"] == 2
    assert g["by"]["x"]["all"]["episodes"] == 4 and g["by"]["y"]["all"]["successes"] == 0
    assert g["by"]["x"]["by"]["0"]["all"]["episodes"] == 2 and "by" not in g["by"]["x"]["by"]["0"]


def test_scenarios_come_from_the_test_splits(store):
    groups = scan_groups(open_store(store).info)
    assert groups["Home_003_2"] == ("test_arrangement", "hard")
    assert groups["Home_015_1"] == ("test_apartment", "simple")


# -- the search protocol ----------------------------------------------------------------------------------
def test_search_episodes_are_reproducible_over_workers(store, tmp_path):
    tasks = some_tasks(store)
    outs = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        evaluate_search(store, tasks, ["random"], out, seed=5, repeats_random=3, workers=workers,
                        budget=20, factory=coin_factory)  # fmt: skip
        outs.append(((out / "episodes.csv").read_text(), (out / "summary.json").read_text()))
    assert outs[0] == outs[1]
    other = tmp_path / "seed6"
    evaluate_search(store, tasks, ["random"], other, seed=6, repeats_random=3, budget=20, factory=coin_factory)
    assert (other / "episodes.csv").read_text() != outs[0][0]


def test_search_csv_and_summary(store, tmp_path):
    tasks = some_tasks(store)
    summary = evaluate_search(store, tasks, ["coin", "random"], tmp_path, seed=1, repeats_random=2, budget=15,
                              factory=coin_factory)  # fmt: skip
    lines = (tmp_path / "episodes.csv").read_text().splitlines()
    header = lines[0].split(",")
    for column in ("scan", "object", "start", "method", "proposals", "success", "steps", "reward",
                   "first_in_view", "conf_0", "conf_10", "shortest", "scenario", "difficulty"):  # fmt: skip
        assert column in header
    assert len(lines) - 1 == len(tasks) * 3  # coin once, random twice per task
    rows = [dict(zip(header, line.split(","), strict=True)) for line in lines[1:]]
    assert all(1 <= int(r["steps"]) <= 15 for r in rows)
    assert all(r["proposals"] == "gt" for r in rows)
    assert {r["difficulty"] for r in rows if r["scan"] == "Home_003_2"} == {"hard"}
    random = summary.methods["random"]
    assert random["all"]["episodes"] == 2 * len(tasks)
    assert set(random["by"]) == {"test_arrangement", "test_apartment"}
    assert set(random["by"]["test_arrangement"]["by"]) == {"simple", "hard"}
    wins = sum(r["success"] == "True" for r in rows if r["method"] == "random")
    assert random["all"]["successes"] == wins
    assert json.loads((tmp_path / "summary.json").read_text())["methods"] == summary.methods


def test_unknown_method_is_refused_before_any_episode(store, tmp_path):
    with pytest.raises(AvosError, match="unknown method 'nope'; use one of random, coin"):
        evaluate_search(store, some_tasks(store), ["random", "nope"], tmp_path, factory=coin_factory)
    assert not (tmp_path / "episodes.csv").exists()


def test_the_real_method_names_are_listed(store, tmp_path):
    with pytest.raises(AvosError, match=r"random-threshold.*ours:RUN"):
        evaluate_search(store, some_tasks(store), ["nope"], tmp_path)


def test_a_run_folder_without_model_is_refused(store, tmp_path):
    with pytest.raises(AvosError, match="no trained model"):
        evaluate_search(store, some_tasks(store), [f"ours:{tmp_path}"], tmp_path)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (Task("Home_999_1", "red_cup", "x.jpg"), "row 3: unknown scan 'Home_999_1'"),
        (Task("Home_005_2", "red_cup", "000520009990101.jpg"), "row 3: scan Home_005_2 has no start image"),
        (Task("Home_005_2", "cup", "000520000010101.jpg"), "row 3: unknown object 'cup'"),
    ],
)
def test_bad_task_rows_are_refused_naming_the_row(store, bad, message):
    tasks = some_tasks(store)[:2] + [bad]
    with pytest.raises(AvosError, match=message):
        check_tasks(store, tasks, "tasks.csv")


def test_a_bad_start_image_in_a_task_file_is_named(store, tmp_path):
    path = tmp_path / "tasks.csv"
    write_tasks(path, some_tasks(store)[:1] + [Task("Home_015_1", "red_cup", "nope.jpg")])
    with pytest.raises(AvosError, match=r"tasks.csv, row 2: scan Home_015_1 has no start image 'nope.jpg'"):
        evaluate_search(store, read_tasks(path), ["random"], tmp_path, where=str(path), factory=coin_factory)


def test_episode_randomness_depends_only_on_seed_task_and_repeat(store, tmp_path):
    tasks = some_tasks(store)
    a = evaluate_search(store, tasks, ["random"], tmp_path / "a", seed=2, repeats_random=2, budget=10,
                        factory=coin_factory)  # fmt: skip
    b = evaluate_search(store, tasks[:6], ["random"], tmp_path / "b", seed=2, repeats_random=2, budget=10,
                        factory=coin_factory)  # fmt: skip
    rows_a = (tmp_path / "a" / "episodes.csv").read_text().splitlines()
    rows_b = (tmp_path / "b" / "episodes.csv").read_text().splitlines()
    assert rows_a[: len(rows_b)] == rows_b  # the first tasks run the same, whatever follows them
    assert a.methods["random"]["all"]["episodes"] == 2 * len(tasks) and np.isfinite(
        b.methods["random"]["all"]["episodes"]
    )
