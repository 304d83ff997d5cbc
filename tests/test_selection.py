"""Choosing by validation alone: the validation tasks lie on the validation scans only, and `avos choose` picks the same
run whatever the test results say."""

import json

import pytest
import torch
from avos import AvosError
from avos.env import Task, load_tables, load_validation_tables
from avos.evaluation.search import evaluate_search
from avos.evaluation.tasks import validation_tasks
from avos.selection import choose_run
from avos.training import train
from typer.testing import CliRunner

from avos_cli.main import app
from tests.test_training import TINY, store  # noqa: F401  (the training store fixture: train and test scans)

torch.set_num_threads(1)


def test_validation_tasks_lie_on_the_validation_scans_only(store):  # noqa: F811
    tables = load_validation_tables(store)
    assert tables.validation.held_out and tables.scans == ["Home_004_1"]
    for kind in ("search", "approach"):
        tasks = validation_tasks(tables, 200, seed=0, kind=kind)
        assert {t.scan for t in tasks} == {"Home_004_1"}  # never a training or a test scan
        assert validation_tasks(tables, 200, seed=0, kind=kind) == tasks  # fixed by the seed: the same for every run


def test_the_choice_reads_validation_only(store, tmp_path):  # noqa: F811
    runs = [tmp_path / "a", tmp_path / "b"]
    for run, lr in zip(runs, ("1e-3", "1e-5"), strict=True):
        train("configs/ci.yaml", store, run, [*TINY, f"drqn.learning_rate={lr}"], seeds=2)
    means = [sum(r["training_task_success"] for r in json.loads((run / "summary.json").read_text())["seeds"]) / 2
             for run in runs]  # fmt: skip
    best, results = choose_run(runs)
    assert best.run == runs[means.index(max(means))] and [r.mean for r in results] == pytest.approx(means)
    # test results beside the runs, then swapped for garbage that favours the other run: the same choice
    tables = load_tables(store)
    scan = next(iter(json.loads((store / "store.json").read_text())["splits"]["test_arrangement"]))
    tasks = [Task(scan, "red_cup", name) for name in tables.image_names[tables.scan_index(scan)][:4]]
    for run in runs:
        evaluate_search(store, tasks, [f"ours:{run}"], run / "test_eval", budget=5)
    loser = next(r for r in runs if r != best.run)
    (loser / "test_eval" / "summary.json").write_text(json.dumps({"methods": {"ours": {"success_rate": 1.0}}}))
    (best.run / "test_eval" / "summary.json").write_text(json.dumps({"methods": {"ours": {"success_rate": 0.0}}}))
    assert choose_run(runs)[0].run == best.run
    result = CliRunner().invoke(app, ["choose", *map(str, runs)])
    assert result.exit_code == 0 and f"Chosen: {best.run}" in result.output.replace("\n", "")


def test_runs_validated_on_other_tasks_are_not_compared(store, tmp_path):  # noqa: F811
    train("configs/ci.yaml", store, tmp_path / "a", TINY)
    train("configs/ci.yaml", store, tmp_path / "b", [*TINY, "train.seed=5"])
    with pytest.raises(AvosError, match="validated on different tasks"):
        choose_run([tmp_path / "a", tmp_path / "b"])
    with pytest.raises(AvosError, match="no summary"):
        choose_run([tmp_path])


def finished_run(folder, features: str, success: float):
    """A finished run folder as `avos choose` reads it: config.yaml, summary.json and run.json."""
    folder.mkdir()
    (folder / "config.yaml").write_text(open("configs/ci.yaml").read())
    (folder / "summary.json").write_text(json.dumps({"kept_seed": 0, "seeds": [{"seed": 0,
                                                     "training_task_success": success}]}))  # fmt: skip
    (folder / "run.json").write_text(json.dumps({"seeds": [0], "store": features}))
    return folder


def test_runs_recorded_before_validation_records_are_compared_by_store(tmp_path):
    a = finished_run(tmp_path / "a", "/stores/gt", 0.4)
    b = finished_run(tmp_path / "b", "/stores/gt", 0.6)
    assert choose_run([a, b])[0].run == b
    c = finished_run(tmp_path / "c", "/stores/ss", 0.9)
    with pytest.raises(AvosError, match=r"^the runs validated on different scans or features \(.*/c \(train") as err:
        choose_run([a, c])
    assert "\n" not in str(err.value)
    result = CliRunner().invoke(app, ["choose", str(a), str(c)])
    assert result.exit_code == 2 and "different scans or features" in result.output


def test_runs_on_different_stores_are_not_compared(store, tmp_path):  # noqa: F811
    from avos.env.synthetic import write_synthetic_store

    other = write_synthetic_store(tmp_path / "other", {"train": ["Home_001_1", "Home_002_1"]})
    train("configs/ci.yaml", store, tmp_path / "a", TINY)
    train("configs/ci.yaml", other, tmp_path / "b", TINY)
    with pytest.raises(AvosError, match=r"the runs validated on different scans or features \(.*/a \(validation sc"):
        choose_run([tmp_path / "a", tmp_path / "b"])
    # a store holding the same validation features (a larger world's, the same classifier) is compared
    import shutil

    shutil.copytree(store, tmp_path / "copy")
    train("configs/ci.yaml", tmp_path / "copy", tmp_path / "c", TINY)
    assert choose_run([tmp_path / "a", tmp_path / "c"])[0].run in (tmp_path / "a", tmp_path / "c")
