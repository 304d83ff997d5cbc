"""End to end: every command of the pipeline on the tiny world, through `avos demo --fast`, and its resume."""

import json

from typer.testing import CliRunner

from avos_cli.demo import demo_stages
from avos_cli.main import app


def test_demo_runs_every_command_and_resumes(tiny_world_path, tmp_path):
    out = tmp_path / "demo"
    args = ["demo", "--fast", "--world", str(tiny_world_path), "--out", str(out), "--workers", "2"]  # CI has 2 cores
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    stages = demo_stages(out, True, 0, 2, tiny_world_path)
    commands = {a[0] for _, a, _ in stages}
    assert commands >= {"train-classifier", "cache-features", "make-tasks", "train", "train-aic", "eval",
                        "eval-subtasks", "report"}  # fmt: skip
    assert all((out / "stages" / f"{name}.done").is_file() for name, _, _ in stages)
    page = out / "report" / "report.html"
    assert page.is_file() and "Table I" in page.read_text()
    search = json.loads((out / "eval" / "search-gt" / "summary.json").read_text())
    assert set(search["methods"]) == {f"ours:{out / 'runs' / 'gt'}", "random", "random-threshold", "bayesian"}
    # run again: every stage is kept, and the report is the same
    before = (out / "report" / "report.md").read_text()
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0, again.output
    assert again.output.count("done before, kept") == len(stages)
    assert (out / "report" / "report.md").read_text() == before
    # killed during the search evaluations: what follows is redone from clean folders, to the same report
    names = [name for name, _, _ in stages]
    for name in names[names.index("eval-ss") :]:
        (out / "stages" / f"{name}.done").unlink()
    (out / "eval" / "search-ss" / "summary.json").unlink()  # a half-finished stage's leftovers
    resumed = CliRunner().invoke(app, args)
    assert resumed.exit_code == 0, resumed.output
    assert (out / "report" / "report.md").read_text() == before
