"""A baseline's threshold, the Bayesian planner's declaration mass and the agent's declare margin chosen on validation
tasks of the validation scans (`avos tune-threshold`)."""

import csv
import json
import shutil

import numpy as np
import pytest
from avos import AvosError
from avos.baselines import BaselinesConfig
from avos.baselines.base import BayesianConfig
from avos.config import load_config
from avos.dataset.instances import INSTANCE_IDS
from avos.env import load_validation_tables
from avos.evaluation.methods import MethodFactory
from avos.evaluation.metrics import Rate
from avos.evaluation.search import evaluate_search
from avos.evaluation.summary import EvaluationSummary
from avos.evaluation.tasks import read_tasks, validation_tasks
from avos.evaluation.tuning import candidate_folder, choose, grid_edge, tune_threshold
from avos.fileio import write_json_atomic
from avos.store import ARRAY_DTYPES, open_store, write_scan_features
from typer.testing import CliRunner

from avos_cli.main import app
from tests.test_baselines_bayesian import store_dir  # noqa: F401  (the tiny world's GT store, with false alarms)
from tests.test_training import store  # noqa: F401  (a synthetic store: train and test scans)

CANDIDATES = (0.05, 0.3, 0.6, 0.95)


def test_random_threshold_is_chosen_by_its_best_validation_success(store, tmp_path):  # noqa: F811
    out = tmp_path / "tune"
    choice = tune_threshold(store, "random-threshold", CANDIDATES, out, count=60, repeats_random=2)
    info = json.loads((store / "store.json").read_text())
    tasks = read_tasks(out / "tasks.csv")
    assert len(tasks) == 60 and {t.scan for t in tasks} == set(info["splits"]["validation"])  # held-out scans only
    assert tasks == validation_tasks(load_validation_tables(store), 60, 0)  # the agents' validation tasks
    assert json.loads((out / "tuning.json").read_text())["validation"]["scans"] == ["Home_004_1"]
    # each candidate's result is its own search evaluation on those tasks, recomputed here at that threshold
    for t in CANDIDATES:
        again = evaluate_search(store, tasks, ["random-threshold"], tmp_path / f"again{t}", repeats_random=2,
                                factory=MethodFactory(BaselinesConfig(threshold=t)))  # fmt: skip
        assert choice.results[t].success_rate == again.methods["random-threshold"]["all"]["success_rate"]
    rates = [choice.results[t].success_rate for t in CANDIDATES]
    assert len(set(rates)) > 1  # the threshold matters on these tasks, so the choice is a real one
    assert choice.chosen == CANDIDATES[rates.index(max(rates))]
    assert load_config(BaselinesConfig, out / "baselines.yaml").threshold == choice.chosen
    saved = json.loads((out / "tuning.json").read_text())
    assert saved["chosen"] == choice.chosen and [c["threshold"] for c in saved["candidates"]] == list(CANDIDATES)
    assert (out / "tuning.png").stat().st_size > 0


def test_a_rerun_keeps_the_candidates_done_and_redoes_them_on_other_tasks(store, tmp_path):  # noqa: F811
    out = tmp_path / "tune"
    tune_threshold(store, "random-threshold", (0.3, 0.6), out, count=20, repeats_random=1)
    done = (candidate_folder(out, 0.3) / "episodes.csv").stat().st_mtime_ns
    tune_threshold(store, "random-threshold", (0.3, 0.6, 0.9), out, count=20, repeats_random=1)
    assert (candidate_folder(out, 0.3) / "episodes.csv").stat().st_mtime_ns == done
    assert (candidate_folder(out, 0.9) / "summary.json").is_file()
    tune_threshold(store, "random-threshold", (0.3,), out, count=20, repeats_random=2)  # other settings: redone
    assert EvaluationSummary.read(candidate_folder(out, 0.3) / "summary.json").repeats_random == 2
    tune_threshold(store, "random-threshold", (0.3,), out, count=30, repeats_random=2)  # other tasks: all redone
    assert EvaluationSummary.read(candidate_folder(out, 0.3) / "summary.json").tasks == 30
    assert not candidate_folder(out, 0.9).exists()  # a candidate of the old tasks is not left to be reused


def test_certainty_threshold_runs_termination_on_validation_scan_starts_that_show_the_target(store, tmp_path):  # noqa: F811
    out = tmp_path / "tune"
    choice = tune_threshold(store, "certainty-threshold", (0.3, 0.6), out, count=40)
    assert choice.protocol == "termination"
    tables = load_validation_tables(store)
    tasks = read_tasks(out / "tasks.csv")
    assert len(tasks) >= 40 and {t.scan for t in tasks} == set(tables.split_scans("validation"))
    for task in tasks:
        names, in_view = tables.scan_in_view(task.scan)
        assert in_view[names.index(task.start), INSTANCE_IDS[task.target] - 1]
    assert EvaluationSummary.read(candidate_folder(out, 0.3) / "summary.json").protocol == "termination"


def test_refusals(store, tmp_path):  # noqa: F811
    with pytest.raises(AvosError, match="no declaration threshold"):
        tune_threshold(store, "random", (0.3,), tmp_path / "a")
    with pytest.raises(AvosError, match=r"in \[0, 1\]"):
        tune_threshold(store, "random-threshold", (0.3, 1.5), tmp_path / "b")
    result = CliRunner().invoke(app, ["tune-threshold", "--store", str(store), "--thresholds", "0.3,x",
                                      "--out", str(tmp_path / "c")])  # fmt: skip
    assert result.exit_code != 0 and "comma-separated numbers" in result.output


def test_the_command_writes_the_chosen_settings(store, tmp_path):  # noqa: F811
    out = tmp_path / "tune"
    result = CliRunner().invoke(app, ["tune-threshold", "--store", str(store), "--thresholds", "0.2,0.7",
                                      "--tasks", "20", "--repeats-random", "1", "--workers", "1",
                                      "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    chosen = json.loads((out / "tuning.json").read_text())["chosen"]
    assert f"Chosen: threshold {chosen:g}" in result.output
    edge = "smallest" if chosen == 0.2 else "largest"  # of two candidates, either is an end of the grid
    assert f"{chosen:g} is the {edge} candidate" in " ".join(result.output.split())


def test_a_choice_at_an_end_of_the_grid_is_named():
    assert grid_edge([-5, 0, 5], 5) == "largest" and grid_edge([-5, 0, 5], -5) == "smallest"
    assert grid_edge([-5, 0, 5], 0) is None and grid_edge([0.4], 0.4) is None


def test_the_report_names_the_threshold_each_evaluation_ran_at(store, tmp_path):  # noqa: F811
    from avos.report.build import build_report

    tasks = validation_tasks(load_validation_tables(store), 10, 0)
    for name, methods in (("tuned", ["random", "random-threshold"]), ("plain", ["random"])):
        evaluate_search(store, tasks, methods, tmp_path / name, repeats_random=1,
                        factory=MethodFactory(BaselinesConfig(threshold=0.45)))  # fmt: skip
    for name, threshold in (("tuned", "0.45"), ("plain", "–")):  # no threshold baseline: no threshold shown
        build_report([tmp_path / name], tmp_path / f"report-{name}", episodes=False)
        text = (tmp_path / f"report-{name}" / "report.md").read_text()
        header = next(line for line in text.splitlines() if line.startswith("| Protocol"))
        row = next(line for line in text.splitlines() if line.startswith("| search |"))
        cells = dict(zip([c.strip() for c in header.strip("|").split("|")],
                         [c.strip() for c in row.strip("|").split("|")], strict=True))  # fmt: skip
        assert cells["Threshold"] == threshold


def test_the_agents_declare_margin_is_tuned_in_the_protocol_asked(store, tmp_path):  # noqa: F811
    from tests.test_eval_cli import saved_agent

    saved_agent(store, tmp_path / "run", tasks=validation_tasks(load_validation_tables(store), 5, 0))
    agent = f"ours:{tmp_path / 'run'}"
    out = tmp_path / "tune"
    choice = tune_threshold(store, agent, (1e6, 0.0, -1e6), out, count=40, protocol="termination")
    with open(candidate_folder(out, -1e6, "declare_margin") / "episodes.csv") as fh:
        swapped = [r["swapped"] == "True" for r in csv.DictReader(fh)]
    # always declaring succeeds on the target rows, never declaring on the swapped ones
    assert choice.results[-1e6].success_rate == pytest.approx(1 - np.mean(swapped))
    assert choice.results[1e6].success_rate == pytest.approx(np.mean(swapped))
    rates = {m: r.success_rate for m, r in choice.results.items()}
    best = max(rates.values())
    assert choice.chosen == min((m for m in rates if rates[m] == best), key=abs)  # a tie keeps the nearest 0
    assert load_config(BaselinesConfig, out / "baselines.yaml").declare_margin == choice.chosen
    assert json.loads((out / "tuning.json").read_text())["setting"] == "declare_margin"
    search = tune_threshold(store, agent, (1e6,), tmp_path / "search", count=10, protocol="search")
    assert search.results[1e6].success_rate == 0  # an agent that never declares never succeeds


def test_the_agent_needs_a_protocol_and_one_run(store, tmp_path):  # noqa: F811
    with pytest.raises(AvosError, match="give --protocol search or termination"):
        tune_threshold(store, f"ours:{tmp_path / 'run'}", (0.0,), tmp_path / "a")
    with pytest.raises(AvosError, match="no declaration threshold"):
        tune_threshold(store, f"ours:{tmp_path / 'run'}/seed_*", (0.0,), tmp_path / "a", protocol="search")
    with pytest.raises(AvosError, match="tuned in the termination protocol"):
        tune_threshold(store, "certainty-threshold", (0.3,), tmp_path / "a", protocol="search")
    result = CliRunner().invoke(app, ["tune-threshold", "--store", str(store), "--method", f"ours:{tmp_path / 'run'}",
                                      "--out", str(tmp_path / "c")])  # fmt: skip
    assert result.exit_code == 2 and "give --protocol search or termination" in result.output


@pytest.fixture(scope="module")
def planner_store(store_dir, tiny_world_path, tmp_path_factory):  # noqa: F811
    """The Bayesian planner's test store, naming its world (depth and camera poses) as `avos cache-features` does."""
    out = tmp_path_factory.mktemp("planner") / "gt"
    shutil.copytree(store_dir, out)
    info = json.loads((out / "store.json").read_text())
    write_json_atomic(out / "store.json", {**info, "world": str(tiny_world_path)})
    return out


def garbled_test_scans(source, out):
    """A copy of store ``source`` whose test scans hold garbage: random confidences, declarable boxes flipped."""
    shutil.copytree(source, out)
    opened, rng = open_store(out), np.random.default_rng(7)
    for scan in [s for split, members in opened.info["splits"].items() if split.startswith("test") for s in members]:
        features = opened.scan(scan)
        arrays = {name: np.array(getattr(features, name)) for name in ARRAY_DTYPES}
        arrays["objects"][..., 3] = rng.uniform(size=arrays["objects"].shape[:2])
        arrays["declarable"] = ~arrays["declarable"]
        write_scan_features(out / scan, scan, features.image_names, arrays, features.manifest["settings"],
                            features.present_names)  # fmt: skip
    return out


MASSES = (0.05, 0.4, 1.0)


def medium_validation(source, out):
    """A copy of store ``source`` validating on its medium training home instead (on the tiny world's one
    validation scan, a simple home seen with perfect proposals, every declaration mass gives the same episodes)."""
    shutil.copytree(source, out)
    info = json.loads((out / "store.json").read_text())
    splits = info["splits"]
    (medium,) = [scan for scan, difficulty in splits["train"].items() if difficulty == "medium"]
    splits["train"] = {**{s: d for s, d in splits["train"].items() if s != medium}, **splits["validation"]}
    splits["validation"] = {medium: "medium"}
    write_json_atomic(out / "store.json", info)
    return out


def test_the_planners_declaration_mass_is_chosen_on_the_validation_tasks_alone(planner_store, tmp_path):
    planner_store = medium_validation(planner_store, tmp_path / "store")
    out = tmp_path / "tune"
    threshold = tune_threshold(planner_store, "random-threshold", (0.3,), tmp_path / "rt", count=30, repeats_random=1)
    chained = BaselinesConfig(threshold=threshold.chosen, declare_margin=2.5)  # as another tuning's baselines.yaml
    choice = tune_threshold(planner_store, "bayesian", MASSES, out, chained, count=24, protocol="search")
    # the thresholds' validation tasks (fewer: the first of them, as the demo takes them), none on a test scan
    tasks = read_tasks(out / "tasks.csv")
    assert tasks == read_tasks(tmp_path / "rt" / "tasks.csv")[:24] and len(tasks) == 24
    tests = {s for split, members in open_store(planner_store).info["splits"].items() if split.startswith("test")
             for s in members}  # fmt: skip
    assert tests and not {t.scan for t in tasks} & tests
    rates = {m: r.success_rate for m, r in choice.results.items()}
    assert len(set(rates.values())) > 1  # the mass matters on these tasks, so the choice is a real one
    assert choice.chosen == choose(choice.results, "bayesian.declare_mass")
    assert rates[choice.chosen] == max(rates.values())
    # a candidate's result is the planner's own search evaluation at that mass
    again = evaluate_search(planner_store, tasks, ["bayesian"], tmp_path / "again", factory=MethodFactory(
        BaselinesConfig(bayesian=BayesianConfig(declare_mass=choice.chosen))))  # fmt: skip
    assert again.methods["bayesian"]["all"]["success_rate"] == rates[choice.chosen]
    # the chain: the other tunings' values are kept, the mass is the chosen one
    written = load_config(BaselinesConfig, out / "baselines.yaml")
    assert written == chained.model_copy(update={"bayesian": BayesianConfig(declare_mass=choice.chosen)})
    assert json.loads((out / "tuning.json").read_text())["setting"] == "bayesian.declare_mass"
    assert (candidate_folder(out, 0.4, "bayesian.declare_mass") / "episodes.csv").is_file()
    # garbage on the test scans changes nothing
    garbled = garbled_test_scans(planner_store, tmp_path / "garbled")
    again = tune_threshold(garbled, "bayesian", MASSES, tmp_path / "tune-garbled", chained, count=24, protocol="search")
    assert read_tasks(tmp_path / "tune-garbled" / "tasks.csv") == tasks
    assert again.results == choice.results and again.chosen == choice.chosen


def test_a_tie_goes_to_the_value_nearest_the_default():
    def results(rates: dict[float, int]) -> dict[float, Rate]:
        return {value: Rate.of(wins, 10) for value, wins in rates.items()}

    tied = results({0.1: 7, 0.2: 7, 0.3: 7, 0.5: 7, 0.9: 7, 0.6: 6})
    assert choose(tied, "bayesian.declare_mass") == 0.3  # 0.3 and 0.5 are as near the paper's 0.4: the lower
    assert choose({**tied, 0.45: Rate.of(7, 10)}, "bayesian.declare_mass") == 0.45
    assert choose({**tied, 0.6: Rate.of(8, 10)}, "bayesian.declare_mass") == 0.6  # a better one wins at any distance
    assert choose(tied, "threshold") == 0.1  # a threshold: the lowest
    assert choose(results({-5.0: 3, 5.0: 3, 10.0: 3}), "declare_margin") == -5.0  # the margin nearest 0, the lower


def test_the_planners_mass_in_termination_and_its_refusals(planner_store, tmp_path):
    choice = tune_threshold(planner_store, "bayesian", (0.4,), tmp_path / "t", count=10, protocol="termination")
    assert choice.protocol == "termination"
    assert EvaluationSummary.read(candidate_folder(tmp_path / "t", 0.4, "bayesian.declare_mass") / "summary.json"
                                  ).protocol == "termination"  # fmt: skip
    base = ["tune-threshold", "--store", str(planner_store), "--method", "bayesian", "--out", str(tmp_path / "c")]
    for extra, message in (([], "bayesian: give --protocol search or termination"),
                           (["--protocol", "search", "--thresholds", "0.4,1.5"], "in (0, 1]"),
                           (["--protocol", "search", "--thresholds", "0"], "in (0, 1]")):  # fmt: skip
        result = CliRunner().invoke(app, base + extra)
        assert result.exit_code == 2 and message in result.output and len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "c").exists()
