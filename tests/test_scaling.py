"""`avos scaling`: success against the number of training scans, from hand-made evaluations of two sizes whose
figures are computed here by hand, from a real tiny-world evaluation, and the refusals of inputs that do not fit."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from avos import AvosError
from avos.evaluation.runner import write_csv
from avos.evaluation.search import summarize_search
from avos.evaluation.subtasks import summarize_termination
from avos.fileio import write_json_atomic
from avos.report.intervals import seeds_interval
from avos.report.scaling import AgentPoint, build_scaling, figure_panels, read_scaling
from avos.report.tables import fmt_rate
from avos.store import write_store_info
from typer.testing import CliRunner

from avos_cli.main import app
from tests.test_report import rate_text, table_rows
from tests.test_tuning import planner_store, store_dir  # noqa: F401  (the tiny world's GT store, with its world)

TASKS = 10  # per part: train, validation, and each test scenario
SCANS = {"train": "Home_001_1", "validation": "Home_050_1", "test_arrangement": "Home_101_2",
         "test_apartment": "Home_104_1"}  # fmt: skip
# (size, agent seed or baseline, scans) -> (found, declared wrongly) of TASKS search episodes; "kept" seed per size
SEARCH = {
    (12, 0, "train"): (9, 1), (12, 0, "validation"): (5, 1), (12, 0, "test_arrangement"): (4, 1),
    (12, 0, "test_apartment"): (3, 1),
    (12, 1, "train"): (10, 0), (12, 1, "validation"): (6, 0), (12, 1, "test_arrangement"): (6, 2),
    (12, 1, "test_apartment"): (5, 0),
    (24, 0, "train"): (8, 0), (24, 0, "validation"): (7, 0), (24, 0, "test_arrangement"): (6, 1),
    (24, 0, "test_apartment"): (6, 0),
    (24, 1, "train"): (9, 0), (24, 1, "validation"): (7, 1), (24, 1, "test_arrangement"): (7, 0),
    (24, 1, "test_apartment"): (5, 2),
}  # fmt: skip
KEPT = {12: 1, 24: 0}
BASELINES = {"bayesian": {"test_arrangement": (5, 1), "test_apartment": (4, 0)},
             "random-threshold": {"test_arrangement": (3, 4), "test_apartment": (2, 5)}}  # fmt: skip
TERMINATION = {
    12: {"test_arrangement": 6, "test_apartment": 7, "validation": 8},
    24: {"test_arrangement": 8, "test_apartment": 9, "validation": 9},
}  # fmt: skip  (the kept agent's successes of TASKS)


def make_store(folder: Path, training_scans: int) -> Path:
    """A store.json whose splits hold ``training_scans`` training scans (all the curve reads of a store)."""
    splits = {"train": {f"Home_{k:03d}_1": "simple" for k in range(1, training_scans + 1)},
              "validation": {SCANS["validation"]: "simple"}, "test_arrangement": {SCANS["test_arrangement"]: "simple"},
              "test_apartment": {SCANS["test_apartment"]: "hard"}}  # fmt: skip
    write_store_info(folder, {"proposals": "gt", "splits": splits})
    return folder


def search_rows(method: str, part: str, found: int, wrong: int, shift: int = 0) -> list[dict]:
    """TASKS episodes on ``part``'s scan: the first ``found`` find the target, the next ``wrong`` declare wrongly."""
    return [{"task": k, "repeat": 0, "scan": SCANS[part], "object": "red_cup", "start": f"{k + shift:06d}.jpg",
             "method": method, "proposals": "gt", "scenario": part, "difficulty": "simple",
             "declared": k < found + wrong, "success": k < found, "steps": 20, "shortest": 5}
            for k in range(TASKS)]  # fmt: skip


def write_evaluation(folder: Path, protocol: str, store: Path, rows: list[dict]) -> Path:
    """An evaluation folder in the evaluation code's format: its CSV writer, its summary keys."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    summary = (summarize_search if protocol == "search" else summarize_termination)(rows, methods)
    write_csv(folder / "episodes.csv", rows)
    write_json_atomic(folder / "summary.json", {
        "protocol": protocol, "store": str(store), "proposals": "gt", "seed": 0, "budget": 125, "repeats_random": 1,
        "tasks": len(rows), "baselines_config": None, "methods": summary})  # fmt: skip
    return folder


def agent(size: int, seed: int | None = None) -> str:
    return f"ours:runs/gt-{size}" + ("" if seed is None else f"/seed_{seed}")


def size_evaluations(root: Path, size: int) -> Path:
    """One size's evaluations as a user runs them: training and validation tasks in one folder (the agent and its
    seeds), the test tasks in another (with the baselines), Table IV's in a third."""
    store = make_store(root / "stores" / f"w{size}", size)
    evals = root / "evals" / str(size)
    ours = [(agent(size, seed), seed) for seed in (0, 1)] + [(agent(size), KEPT[size])]
    rows = [search_rows(m, part, *SEARCH[size, seed, part]) for m, seed in ours for part in ("train", "validation")]
    write_evaluation(evals / "validation", "search", store, sum(rows, []))
    rows = [search_rows(m, part, *SEARCH[size, seed, part]) for m, seed in ours for part in SCANS if "test" in part]
    rows += [search_rows(m, part, *found) for m, parts in BASELINES.items() for part, found in parts.items()]
    write_evaluation(evals / "test", "search", store, sum(rows, []))
    term = [{**r, "swapped": r["task"] % 2 == 1} for part, wins in TERMINATION[size].items()
            for r in search_rows(agent(size), part, wins, 0)]  # fmt: skip
    write_evaluation(evals / "termination", "termination", store, term)
    return evals


@pytest.fixture(scope="module")
def evaluations(tmp_path_factory):
    root = tmp_path_factory.mktemp("scaling")
    return [size_evaluations(root, size) for size in (12, 24)]


def per_task(found: int) -> list[float]:
    return [1.0] * found + [0.0] * (TASKS - found)


def test_the_curve_by_hand(evaluations):
    data = read_scaling(evaluations)
    assert data.sizes == [12, 24] and data.proposals == ["gt"]  # the sizes from the stores' training splits
    # ours: the mean over the two seeds, its interval over seeds and tasks, each seed and the kept one
    for size, part in ((12, "test_arrangement"), (24, "test_apartment"), (12, "validation"), (24, "train")):
        found = {seed: SEARCH[size, seed, part][0] for seed in (0, 1)}
        interval = seeds_interval(np.array([per_task(found[0]), per_task(found[1])]))
        point = data.agent(size, "gt", "search", part)
        assert (point.kept, point.seeds, point.interval) == (
            found[KEPT[size]] / TASKS,
            {k: v / TASKS for k, v in found.items()},
            interval,
        )
        assert point.mean == pytest.approx((found[0] + found[1]) / (2 * TASKS))
    point = data.agent(12, "gt", "search", "test_arrangement")
    assert point.mean == 0.5 and point.interval[0] < 0.5 < point.interval[1]
    # Table IV pools both test scenarios: (6 + 7) of 20 at 12 scans; no seed evaluated, so the kept one alone
    assert data.agent(12, "gt", "termination", "test") == AgentPoint(0.65, {}, 0.65, None)
    assert data.agent(24, "gt", "termination", "validation") == AgentPoint(0.9, {}, 0.9, None)
    assert data.agent(12, "gt", "termination", "train") is None
    assert data.pick(24, "gt", "search", "test_apartment", "bayesian")[0].rate.success_rate == 0.4


def test_the_figure_draws_ours_on_every_scans_and_the_references_on_the_test_scans(evaluations):
    panels = dict(figure_panels(read_scaling(evaluations)))
    assert list(panels) == ["Ground truth · New arrangement", "Ground truth · New apartment",
                            "Ground truth · Table IV (termination)"]  # fmt: skip
    curves = {c.label: c for c in panels["Ground truth · New arrangement"]}
    assert list(curves) == ["Ours, test scans (mean over seeds)", "Ours, validation scans (mean over seeds)",
                            "Ours, training scans (mean over seeds)", "Bayesian, test scans",
                            "Random + threshold, test scans"]  # fmt: skip
    test = curves["Ours, test scans (mean over seeds)"]
    assert list(test.sizes) == [12, 24] and test.success == pytest.approx([0.5, 0.65]) and test.agent
    assert test.scans == "test" and curves["Ours, validation scans (mean over seeds)"].scans == "validation"
    assert sorted(test.seeds) == [(12, 0.4), (12, 0.6), (24, 0.6), (24, 0.7)] and test.kept == [(12, 0.6), (24, 0.6)]
    assert all(lo < y < hi for lo, y, hi in zip(test.low, test.success, test.high, strict=True))
    assert curves["Ours, validation scans (mean over seeds)"].success == pytest.approx([0.55, 0.7])
    assert curves["Ours, training scans (mean over seeds)"].success == pytest.approx([0.95, 0.85])
    assert list(curves["Bayesian, test scans"].success) == [0.5, 0.5] and not curves["Bayesian, test scans"].agent
    termination = {c.label: c for c in panels["Ground truth · Table IV (termination)"]}
    assert termination["Ours, test scans (mean over seeds)"].success == pytest.approx([0.65, 0.85])
    assert termination["Ours, validation scans (mean over seeds)"].success == pytest.approx([0.8, 0.9])
    assert [c.label for c in termination.values() if not c.agent] == []  # no reference evaluated there


def test_the_page_gives_the_figure_its_table_and_the_outcomes_per_size(evaluations, tmp_path):
    page = build_scaling(evaluations, tmp_path / "out")
    assert (tmp_path / "out" / "scaling.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert page.read_text().count("data:image/png;base64,") == 1
    markdown = (tmp_path / "out" / "scaling.md").read_text()
    header = next(line for line in markdown.splitlines() if line.startswith("| Size (training scans) | Method |"))
    assert "Ground truth · search · New apartment" in header and "Table IV (termination) · Test scans" in header
    rows, size = {}, None
    for r in table_rows(markdown, "Success against the number of training scans"):  # the size on its first row only
        size = r[0] or size
        rows[size, r[1]] = r[2:]
    mean = rows["12", "Ours, mean over seeds (95% interval)"]
    lo, hi = seeds_interval(np.array([per_task(4), per_task(6)]))
    # columns: search on training, validation, new arrangement, new apartment; termination on training,
    # validation, test
    assert mean[2] == f".500 ({fmt_rate(lo)}–{fmt_rate(hi)})" and mean[4:] == ["–", "–", "–"]  # Table IV: no seeds
    assert rows["12", "Ours, kept seed"] == ["1.000", ".600", ".600", ".500", "–", ".800", ".650"]
    assert rows["24", "Ours, each seed"][:4] == ["0: .800, 1: .900", "0: .700, 1: .700", "0: .600, 1: .700",
                                                 "0: .600, 1: .500"]  # fmt: skip
    assert rows["24", "Bayesian"] == ["–", "–", rate_text(5, 10), rate_text(4, 10), "–", "–", "–"]
    # how the search episodes end: the kept seed's, and all seeds' pooled
    outcomes = table_rows(markdown, "How the search episodes end at each size")
    arrangement = outcomes.index(next(r for r in outcomes if r[1] == "New arrangement"))
    assert outcomes[arrangement][2:] == ["Ours, kept seed", ".600", ".200", ".200"]
    assert outcomes[arrangement + 1][2:] == ["Ours, all seeds", ".500", ".150", ".350"]  # (4+6, 1+2, 5+2) of 20
    assert outcomes[arrangement + 3][2:] == ["Random + threshold", ".300", ".400", ".300"]
    assert [r[0] for r in outcomes if r[0]] == ["12", "24"]
    inputs = table_rows(markdown, "Inputs.")
    assert [r[:4] for r in inputs[:3]] == [  # each folder's evaluations in its files' order
        ["12", "termination", "Ground truth", "validation scans, test scans"],
        ["12", "search", "Ground truth", "new arrangement, new apartment"],
        ["12", "search", "Ground truth", "training scans, validation scans"],
    ]


def test_inconsistent_inputs_are_refused_in_one_line(evaluations, tmp_path):
    root = evaluations[0].parent.parent
    test12 = evaluations[0] / "test"
    shutil.copytree(test12, tmp_path / "again")
    with pytest.raises(AvosError, match=r"seed_0's search episodes on the new arrangement \(12 training scans, gt "
                                        r"proposals\) are also in .*; give only one of them"):  # fmt: skip
        read_scaling([*evaluations, tmp_path / "again"])
    store = make_store(tmp_path / "w48", 48)
    rows = search_rows("bayesian", "test_arrangement", 5, 0, shift=1)  # other start images
    write_evaluation(tmp_path / "other-tasks", "search", store, rows)
    with pytest.raises(
        AvosError,
        match="bayesian's search tasks on the new arrangement .48 training scans, gt "
        "proposals. are not those of .* evaluate every size on the same test task",
    ):
        read_scaling([*evaluations, tmp_path / "other-tasks"])
    write_evaluation(tmp_path / "other-run", "search", root / "stores" / "w12",
                     search_rows("ours:runs/another", "validation", 5, 0))  # fmt: skip
    with pytest.raises(AvosError, match="agent run runs/another and, in .*, run runs/gt-12 both at 12 training scans"):
        read_scaling([*evaluations, tmp_path / "other-run"])
    write_evaluation(tmp_path / "other-store", "search", make_store(tmp_path / "w12b", 12),
                     search_rows("random", "validation", 5, 0))  # fmt: skip
    with pytest.raises(AvosError, match="both of 12 training scans and gt proposals; give one store's evaluations"):
        read_scaling([*evaluations, tmp_path / "other-store"])
    write_evaluation(tmp_path / "gone", "search", tmp_path / "nowhere", search_rows("random", "validation", 5, 0))
    with pytest.raises(AvosError, match=f"its store {tmp_path / 'nowhere'} is not on disk"):
        read_scaling([tmp_path / "gone"])
    write_evaluation(tmp_path / "unsplit", "search", store, [{**r, "scenario": ""} for r in rows])
    with pytest.raises(AvosError, match=r"episodes.csv, line 2: scan 'Home_101_2' is in none of its store's splits"):
        read_scaling([tmp_path / "unsplit"])
    result = CliRunner().invoke(app, ["scaling", *map(str, evaluations), str(tmp_path / "again"), "--out",
                                      str(tmp_path / "out")])  # fmt: skip
    assert result.exit_code == 2 and "give only one of them" in result.output
    assert result.output.splitlines()[-1].startswith("Error:") and not (tmp_path / "out").exists()


def test_the_command(evaluations, tmp_path):
    result = CliRunner().invoke(app, ["scaling", *map(str, evaluations), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert {p.name for p in (tmp_path / "out").iterdir()} == {"scaling.png", "scaling.md", "scaling.html"}


def test_a_real_tiny_world_evaluation(planner_store, tiny_world, tmp_path):  # noqa: F811
    """The curve of real evaluations (an untrained agent with two seed copies, the planner, random + threshold, the
    certainty threshold) gives each evaluation's own summary figures."""
    from avos.dataset.instances import INSTANCE_NAMES
    from avos.env import load_tables
    from avos.evaluation import evaluate_search, evaluate_subtask, make_tasks

    from tests.test_eval_cli import saved_agent

    tables = load_tables(planner_store)
    scans = [*tiny_world.split("train"), *tiny_world.test_scans()]
    search = make_tasks(tables, scans, INSTANCE_NAMES, 1, seed=0)
    run = tmp_path / "run"
    saved_agent(planner_store, run, tasks=search)
    for seed in (0, 1):
        (run / f"seed_{seed}").mkdir()
        shutil.copy(run / "model.zip", run / f"seed_{seed}" / "model.zip")
    methods = [f"ours:{run}", f"ours:{run}/seed_0", f"ours:{run}/seed_1"]
    summary = evaluate_search(planner_store, search, [*methods, "bayesian", "random-threshold"], tmp_path / "search",
                              repeats_random=2)  # fmt: skip
    approach = make_tasks(tables, scans, INSTANCE_NAMES, 1, seed=0, target_in_view=True)
    evaluate_subtask("termination", planner_store, approach, [*methods, "certainty-threshold"], tmp_path / "term")
    data = read_scaling([tmp_path / "search", tmp_path / "term"])
    assert data.sizes == [len(tiny_world.split("train"))]
    size = data.sizes[0]
    for part in ("train", "test_arrangement", "test_apartment"):
        for method in ("bayesian", "random-threshold"):
            own = summary.methods[method]["by"][part]["all"]
            found = data.pick(size, "gt", "search", part, method)[0].rate
            assert found.episodes == own["episodes"] and found.success_rate == pytest.approx(
                own["success_rate"], abs=1e-6
            )
        point = data.agent(size, "gt", "search", part)
        kept = summary.methods[f"ours:{run}"]["by"][part]["all"]["success_rate"]
        assert point.kept == pytest.approx(kept, abs=1e-6) and point.mean == pytest.approx(kept, abs=1e-6)
        assert point.seeds == {0: point.kept, 1: point.kept}  # the seeds' copies of the kept model
    # Table IV's training-scan and test episodes add up to the evaluation's own rate over all its tasks
    rates = [data.pick(size, "gt", "termination", part, "certainty-threshold")[0].rate for part in ("train", "test")]
    own = json.loads((tmp_path / "term" / "summary.json").read_text())["methods"]["certainty-threshold"]["all"]
    assert sum(r.episodes for r in rates) == own["episodes"] == len(approach)
    successes = sum(r.success_rate * r.episodes for r in rates)
    assert successes / own["episodes"] == pytest.approx(own["success_rate"], abs=1e-6)
    build_scaling([tmp_path / "search", tmp_path / "term"], tmp_path / "out")
    assert (tmp_path / "out" / "scaling.png").is_file()
