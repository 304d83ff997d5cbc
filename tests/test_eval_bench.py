"""`avos bench eval`: per method, the episodes and steps the evaluation runner ran, timed."""

import re

import pytest
from avos.evaluation.bench import profile_eval
from avos.evaluation.runner import EpisodeRun, check_tasks, run_episodes
from typer.testing import CliRunner

from avos_cli.main import app
from tests.test_eval import coin_factory, make_store, some_tasks
from tests.test_eval_cli import write_task_file


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("eval_bench") / "store")


def test_the_profile_counts_the_runners_episodes_and_steps(store):
    tasks = some_tasks(store, per_scan=2)
    profiles = profile_eval(store, tasks, ["random", "coin"], seed=4, repeats_random=3, budget=15, factory=coin_factory)
    assert [p.method for p in profiles] == ["random", "coin"]
    assert [p.episodes for p in profiles] == [3 * len(tasks), len(tasks)]  # random methods repeat, others not
    tables = check_tasks(store, tasks)
    for profile in profiles:
        run = EpisodeRun(tables, tasks, [profile.method], 4, 3, 15, factory=coin_factory)
        assert profile.steps == sum(r["steps"] for r in run_episodes(run))  # the same episodes, unchanged
        assert 0 < profile.seconds and profile.steps_per_second == pytest.approx(profile.steps / profile.seconds)
        assert 0 < profile.cpu_seconds


def test_bench_eval_command_prints_each_method(store, tmp_path):
    tasks = write_task_file(tmp_path / "tasks.csv", some_tasks(store, per_scan=1))
    args = ["bench", "eval", "--store", str(store), "--tasks", str(tasks), "--repeats-random", "2", "--budget", "10"]
    result = CliRunner().invoke(app, [*args, "--methods", "random,random-threshold"])
    assert result.exit_code == 0, result.output
    assert "steps/s" in result.output and "CPU s" in result.output
    assert re.search(r"random-threshold\s*│\s*6\s*│", result.output), result.output  # 3 tasks × 2 repeats
    result = CliRunner().invoke(app, [*args, "--methods", "random,nonsense"])
    assert result.exit_code == 2 and "nonsense" in result.output


def test_a_subtask_is_profiled_with_its_own_episodes(store):
    from avos import AvosError
    from avos.evaluation.subtasks import evaluate_subtask

    tasks = some_tasks(store, per_scan=2)
    profile = profile_eval(store, tasks, ["coin"], budget=15, factory=coin_factory, kind="termination")[0]
    summary = evaluate_subtask("termination", store, tasks, ["coin"], store.parent / "term", factory=coin_factory)
    assert profile.episodes == summary.methods["coin"]["all"]["episodes"] == len(tasks)
    search = profile_eval(store, tasks, ["coin"], budget=15, factory=coin_factory)[0]
    assert profile.steps != search.steps  # the oracle's moves, not the search episodes
    with pytest.raises(AvosError, match="unknown protocol 'nope'"):
        profile_eval(store, tasks, ["coin"], kind="nope")
