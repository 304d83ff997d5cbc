"""`avos make-tasks`, `avos eval` and `avos eval-subtasks`."""

from __future__ import annotations

from pathlib import Path

import typer
from avos.baselines import BaselinesConfig
from avos.config import load_config
from avos.dataset import open_world
from avos.evaluation import read_tasks, write_tasks
from avos.evaluation.methods import MethodFactory
from avos.evaluation.metrics import ConfidenceCurve, Rate, SearchStats
from avos.evaluation.search import evaluate_search
from avos.evaluation.subtasks import KINDS, evaluate_subtask
from avos.evaluation.tasks import make_test_tasks

from avos_cli.console import console, number_table, progress
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


def make_tasks_command(
    world: Path = typer.Option(..., "--world", help="The AVD-format world (real AVD or `avos make-world`)."),
    kind: str = typer.Option("search", help="search (random starts) | approach (starts with the target in view)."),
    per_pair: int = typer.Option(None, help="Starts per (scan, object in it); default 100 / 50."),
    seed: int = typer.Option(0, help="Fixes the draw."),
    out: Path = typer.Option(..., "--out", help="Task list to write (scene,object,start_image CSV)."),
    split: str = typer.Option(
        "test",
        help="test (both test scenarios, the test objects), or a split of the world, e.g. train (the "
        "training objects).",
    ),
) -> None:
    """Write a task list: starts per (test scan, test object present in it), or per scan and object of --split."""
    tasks, scans = make_test_tasks(open_world(world), kind, per_pair, seed, split)
    write_tasks(out, tasks)
    console.print(f"Wrote {len(tasks)} {kind} tasks over {len(scans)} {split} scans to [bold]{out}[/]")


def _run_with_progress(label: str, fn, **kwargs) -> dict:
    with progress() as bar:
        task = bar.add_task(label, total=None, status="")

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total, status="episodes")

        return fn(on_progress=update, **kwargs)


def eval_command(
    store: Path = typer.Option(..., "--store", help="Feature store (`avos cache-features` output)."),
    tasks: Path = typer.Option(..., "--tasks", help="Task list (`avos make-tasks --kind search`)."),
    method: list[str] = typer.Option(
        ...,
        "--method",
        help="ours:RUN (the kept seed; ours:RUN/seed_K one seed, ours:RUN/seed_* every seed), random, "
        "random-threshold, bayesian, ...",
    ),
    out: Path = typer.Option(..., "--out", help="Output folder (episodes.csv, summary.json)."),
    workers: int = typer.Option(2, help="Worker processes."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
    repeats_random: int = typer.Option(10, help="Runs of each task for random methods."),
    seed: int = typer.Option(0, help="Fixes every episode's randomness."),
    budget: int = typer.Option(125, help="Actions per episode."),
    baselines_config: Path = typer.Option(None, help="YAML of the baselines' settings (threshold, aic_weights, ...)."),
    set_: list[str] = typer.Option(None, "--set", help="Override a baselines setting, e.g. --set threshold=0.5."),
) -> None:
    """The search evaluation (Tables I and II): per-episode CSV and summary per method, scenario, difficulty."""
    console.print(f"Evaluating {', '.join(method)} on [bold]{tasks}[/] into [bold]{out}[/]")
    summary = _run_with_progress(
        "search", evaluate_search, store=store, tasks=read_tasks(tasks), methods=method, out=out, seed=seed,
        repeats_random=repeats_random, workers=workers, budget=budget, where=str(tasks),
        factory=MethodFactory(load_config(BaselinesConfig, baselines_config, set_)),
        executor=executor, ray_address=ray_address,
    )  # fmt: skip
    columns = ("method", "group", "episodes", "success", "95% CI", "length", "SPL")
    table = number_table(f"search, {summary.proposals} proposals", columns)
    for name, result in summary.methods.items():
        groups = [("all", result["all"])]
        for scenario, s in result["by"].items():
            groups.append((scenario.removeprefix("test_"), s["all"]))
            if len(s["by"]) > 1:  # a scenario of one difficulty would repeat its row
                groups += [(f"  {difficulty}", r["all"]) for difficulty, r in s["by"].items()]
        for group, r in groups:
            stats = SearchStats.from_json(r)
            lo, hi = stats.success_rate_ci
            table.add_row(name, group, str(stats.episodes), _num(stats.success_rate), f"{_num(lo)}–{_num(hi)}",
                          _num(stats.mean_success_length, 1), _num(stats.spl))  # fmt: skip
    console.print(table)
    console.print(f"Intervals {summary.intervals}; none for fewer than 2 episodes.")
    console.print(f"Wrote {out / 'episodes.csv'} and {out / 'summary.json'}")


def eval_subtasks_command(
    kind: str = typer.Option(..., "--kind", help=" | ".join(KINDS)),
    store: Path = typer.Option(..., "--store", help="Feature store (`avos cache-features` output)."),
    tasks: Path = typer.Option(..., "--tasks", help="Task list: search tasks (exploration) or approach tasks."),
    method: list[str] = typer.Option(
        ..., "--method", help="ours:RUN (ours:RUN/seed_* every seed), bayesian, rotating, forward, aic, ..."
    ),
    out: Path = typer.Option(..., "--out", help="Output folder (episodes.csv, summary.json, PNG plot)."),
    workers: int = typer.Option(2, help="Worker processes."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
    repeats_random: int = typer.Option(10, help="Runs of each task for random methods."),
    seed: int = typer.Option(0, help="Fixes every episode's randomness and the swapped targets."),
    budget: int = typer.Option(125, help="Exploration: actions per episode."),
    scenario: str = typer.Option(None, help="Keep the tasks of one scenario, e.g. test_arrangement (the paper's)."),
    baselines_config: Path = typer.Option(None, help="YAML of the baselines' settings (threshold, aic_weights, ...)."),
    set_: list[str] = typer.Option(None, "--set", help="Override a baselines setting, e.g. --set threshold=0.5."),
) -> None:
    """Subtask evaluations: exploration (Fig. 4, Table III), approaching (Fig. 5), termination (Table IV)."""
    console.print(f"Subtask {kind}: {', '.join(method)} on [bold]{tasks}[/] into [bold]{out}[/]")
    summary = _run_with_progress(
        kind, evaluate_subtask, kind=kind, store=store, tasks=read_tasks(tasks), methods=method, out=out,
        seed=seed, repeats_random=repeats_random, workers=workers, budget=budget, where=str(tasks),
        factory=MethodFactory(load_config(BaselinesConfig, baselines_config, set_)), scenario=scenario,
        executor=executor, ray_address=ray_address,
    )  # fmt: skip
    table = number_table(f"{kind}, {summary.proposals} proposals", ("method", "group", "episodes", "value", "95% CI"))
    for name, result in summary.methods.items():
        for group, r in result.items():
            if kind == "approaching":
                if isinstance(r, dict) and (part := ConfidenceCurve.from_json(r)).mean_confidence is not None:
                    curve = part.mean_confidence
                    table.add_row(name, group, str(part.episodes), f"{curve[0]:.3f} → {curve[-1]:.3f}", "")
                continue
            rate = Rate.from_json(r)
            lo, hi = rate.success_rate_ci
            table.add_row(name, group, str(rate.episodes), _num(rate.success_rate), f"{_num(lo)}–{_num(hi)}")
    console.print(table)
    console.print(f"Wrote {out}/episodes.csv, summary.json" + ("" if kind == "termination" else " and a PNG plot"))


def _num(x, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("make-tasks")(make_tasks_command)
    app.command("eval")(eval_command)
    app.command("eval-subtasks")(eval_subtasks_command)
