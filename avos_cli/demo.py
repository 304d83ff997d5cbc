"""`avos demo`: the whole pipeline on the embedded synthetic world, stage by stage, resumable.

Each stage is one ordinary avos command (the same code, flags and progress bars a user gets); a stage that
finished leaves ``DEMO/stages/<name>.done`` and is skipped when the demo runs again. A stage that was interrupted
starts again from a clean folder, and every stage is seeded and step-bounded (never time-bounded), so a demo killed
at any point and run again ends with the same report as an uninterrupted one.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import typer
from avos import AvosError
from avos.dataset import open_world
from avos.fileio import write_text_atomic

from avos_cli import CONFIGS
from avos_cli.console import console
from avos_cli.executor import EXECUTOR, RAY_ADDRESS


@dataclass(frozen=True)
class Profile:
    """How big a demo is."""

    preset: str  # world preset
    world_options: tuple[str, ...]  # extra make-world flags (the preset enlarged)
    classifier: tuple[str, ...]  # extra train-classifier flags
    configs: dict[str, str]  # training config per proposal type (gt, ss)
    steps: int  # training steps per agent (a bound in steps, never in time, keeps reruns identical)
    settings: tuple[str, ...]  # --set overrides of the training config
    search_starts: int  # starts per (test scan, test object) for the search and exploration tasks
    approach_starts: int
    repeats: int  # runs of each task for random methods
    validation_tasks: int  # validation tasks on which the threshold baselines' thresholds are chosen
    # the first of those tasks (the same seeded draw), on which the Bayesian planner's declaration mass is chosen: a
    # planning step costs milliseconds (about 0.15 s of CPU a search episode on the small world), for six candidates
    planner_tasks: int


PROFILES = {
    # The small world with one further training home of each difficulty (6 training scans: validation on the held-out
    # scans chose them over 3 and 9, docs/results/demo.md); PQN with the configs the paper-world comparison keeps by
    # validation: GT agents configs/pqn-tuned.yaml (about 10 minutes an agent on one core), selective-search agents
    # configs/pqn.yaml (about 5); the thresholds and margins on 600 validation tasks and the planner's mass on 100
    # keep the demo within its hour (the agent's search margin took 5.6 minutes a store on 1,000)
    "full": Profile(
        "small",
        ("--extra-train-homes", "1"),
        (),
        {"gt": "pqn-tuned.yaml", "ss": "pqn.yaml"},
        2_000_000,
        (),
        10,
        10,
        3,
        600,
        100,
    ),
    # PQN again: it updates from its first rollout on, where DRQN's success memory may never fill in a few thousand
    # steps
    "fast": Profile(
        "tiny",
        (),
        ("--samples", "4000", "--epochs", "3", "--eval-images", "20"),
        {"gt": "pqn.yaml", "ss": "pqn.yaml"},
        40_000,
        ("train.n_envs=32", "train.validation_tasks=50", "train.validate_every=10000", "pqn.exploration_steps=20000"),
        3,
        3,
        1,
        50,
        50,
    ),
}


def demo_stages(
    out: Path,
    fast: bool,
    seed: int,
    workers: int,
    world: Path | None = None,
    executor: str = "local",
    ray_address: str | None = None,
) -> list[tuple[str, list[str], Path | None]]:
    """The demo's stages: (name, avos command line, the folder or file the stage writes).

    With ``world`` (an existing AVD-format world, real or synthetic) there is no make-world stage. The
    world-stats stage draws the world's contact sheet and maps into ``out/world-stats``; the report shows them.
    """
    profile = PROFILES["fast" if fast else "full"]
    given_world = world is not None
    world, clf = world or out / "world", out / "classifier.pt"
    stores = {"ss": out / "stores" / "selective-search", "gt": out / "stores" / "gt"}
    tasks = {"search": out / "tasks" / "search.csv", "approach": out / "tasks" / "approach.csv"}
    runs = {p: out / "runs" / p for p in stores}
    evals, stats = out / "eval", out / "world-stats"
    ray = (["--executor", "ray"] + (["--ray-address", ray_address] if ray_address else [])) if executor == "ray" else []
    pool = ["--workers", str(workers), *ray]
    common = ["--seed", str(seed), "--repeats-random", str(profile.repeats), *pool]
    make = ["make-world", "--preset", profile.preset, *profile.world_options, "--out", str(world), "--seed", str(seed)]
    make += pool
    stages: list[tuple[str, list[str], Path | None]] = [] if given_world else [("world", make, None)]
    stages += [
        ("world-stats", ["world-stats", str(world), "--out", str(stats), "--seed", str(seed)], stats),
        ("classifier", ["train-classifier", "--products", str(world / "products"), "--world", str(world)]
         + ["--out", str(clf), *profile.classifier], clf),
    ]  # fmt: skip
    for p, proposals in (("gt", "gt"), ("ss", "selective-search")):
        args = ["cache-features", "--world", str(world), "--proposals", proposals, "--classifier", str(clf)]
        stages.append(("features-" + p, args + ["--out", str(stores[p])] + pool, None))
    for kind, per_pair in (("search", profile.search_starts), ("approach", profile.approach_starts)):
        args = ["make-tasks", "--world", str(world), "--kind", kind, "--per-pair", str(per_pair)]
        stages.append(("tasks-" + kind, args + ["--seed", str(seed), "--out", str(tasks[kind])], tasks[kind]))
    for p in stores:
        settings = [f"train.total_steps={profile.steps}", "train.time_limit_minutes=null", f"train.seed={seed}"]
        settings += profile.settings
        config = CONFIGS / profile.configs[p]
        args = ["train", "--config", str(config), "--store", str(stores[p]), "--out", str(runs[p])]
        stages.append(("train-" + p, args + [a for s in settings for a in ("--set", s)] + ray, runs[p]))
    aic = out / "aic.npz"
    stages.append(("aic", ["train-aic", "--store", str(stores["ss"]), "--out", str(aic)], aic))
    # the threshold baselines' thresholds, then the agent's declare margin beside them, then in the search protocol
    # the Bayesian planner's declaration mass (one file for the protocol's evaluations), chosen on the validation
    # scans as the agent's checkpoints are
    thresholds = {}
    for p in stores:
        tune = ["tune-threshold", "--store", str(stores[p]), *common]
        validation = ["--tasks", str(profile.validation_tasks)]
        for method, protocol in (("random-threshold", "search"), ("certainty-threshold", "termination")):
            baseline, agent = out / "thresholds" / f"{method}-{p}", out / "thresholds" / f"ours-{protocol}-{p}"
            threshold = ["--method", method, "--out", str(baseline)]
            stages.append((f"threshold-{protocol}-{p}", tune + validation + threshold, baseline))
            margin = ["--method", f"ours:{runs[p]}", "--protocol", protocol, "--out", str(agent)]
            margin += ["--baselines-config", str(baseline / "baselines.yaml")]
            stages.append((f"margin-{protocol}-{p}", tune + validation + margin, agent))
            thresholds[protocol, p] = ["--baselines-config", str(agent / "baselines.yaml")]
        planner = out / "thresholds" / f"bayesian-search-{p}"
        mass = ["--tasks", str(profile.planner_tasks), "--method", "bayesian", "--protocol", "search"]
        stages.append((f"mass-search-{p}", tune + mass + ["--out", str(planner), *thresholds["search", p]], planner))
        thresholds["search", p] = ["--baselines-config", str(planner / "baselines.yaml")]
    for p in stores:
        folder = evals / f"search-{p}"
        methods = _methods([f"ours:{runs[p]}", "random", "random-threshold", "bayesian"])
        args = ["eval", "--store", str(stores[p]), "--tasks", str(tasks["search"]), *methods]
        stages.append(("eval-" + p, args + ["--out", str(folder), *common, *thresholds["search", p]], folder))
    subtasks = [
        ("exploration", "gt", "search", [f"ours:{runs['gt']}", "bayesian", "random-unvisited", "rotating"]),
        ("approaching", "ss", "approach", [f"ours:{runs['ss']}", "random", "forward", "aic"]),
        ("termination", "ss", "approach", [f"ours:{runs['ss']}", "bayesian", "certainty-threshold", "random"]),
        ("termination", "gt", "approach", [f"ours:{runs['gt']}", "bayesian", "certainty-threshold", "random"]),
    ]
    for kind, p, task_kind, methods in subtasks:
        folder = evals / f"{kind}-{p}"
        args = ["eval-subtasks", "--kind", kind, "--store", str(stores[p]), "--tasks", str(tasks[task_kind])]
        # the agent's search margin serves every protocol but termination, which has its own
        extra = [*thresholds["termination" if kind == "termination" else "search", p]]  # a copy: the dict's is shared
        extra += ["--set", f"aic_weights={aic}"] if "aic" in methods else []
        stages.append((f"{kind}-{p}", args + _methods(methods) + ["--out", str(folder), *common, *extra], folder))
    report = ["report", str(evals), "--out", str(out / "report"), "--world-stats", str(stats)]
    stages.append(("report", report, out / "report"))
    return stages


def _methods(methods: list[str]) -> list[str]:
    return [a for m in methods for a in ("--method", m)]


def demo_command(
    ctx: typer.Context,
    out: Path = typer.Option(Path("avos-demo"), "--out", help="Demo folder (world, stores, runs, eval, report)."),
    fast: bool = typer.Option(False, "--fast", help="The tiny world and tiny agents: a check in minutes."),
    seed: int = typer.Option(0, help="Fixes every stage."),
    workers: int = typer.Option(2, help="Worker processes for the parallel stages."),
    executor: str = EXECUTOR,
    ray_address: str = RAY_ADDRESS,
    world: Path = typer.Option(None, help="Use this AVD-format world (e.g. a real AVD release) instead of making one."),
) -> None:
    """The main job: make-world → world-stats → train-classifier → cache-features → train → eval → eval-subtasks →
    report."""
    if world is not None:  # before anything is written: a wrong path leaves no demo folder behind
        if not world.exists():
            raise AvosError(f"--world {world}: the path does not exist; give the root folder of an AVD-format world "
                            "(a real AVD release or an `avos make-world` output), or leave --world out.")  # fmt: skip
        open_world(world)
    command = ctx.find_root().command  # the demo runs the app's own commands (the app that runs it)
    done_dir = out / "stages"
    done_dir.mkdir(parents=True, exist_ok=True)
    console.print(f"avos demo ({'fast' if fast else 'full'}) in [bold]{out}[/]")
    stages = demo_stages(out, fast, seed, workers, world, executor, ray_address)
    started = time.monotonic()
    for k, (name, args, product) in enumerate(stages, start=1):
        marker = done_dir / f"{name}.done"
        if marker.is_file():
            console.print(f"[dim]stage {k}/{len(stages)} {name}: done before, kept[/]")
            continue
        console.rule(f"stage {k}/{len(stages)}: {name}")
        if product is not None and product.exists():  # left by an interrupted run: start it clean
            shutil.rmtree(product) if product.is_dir() else product.unlink()
        stage_start = time.monotonic()
        status = command.main(args, prog_name="avos", standalone_mode=False)
        if status:  # the stage printed its error; stop here, its marker unwritten
            raise typer.Exit(status)
        write_text_atomic(marker, f"{time.monotonic() - stage_start:.1f} s\n")
    console.print(f"Demo finished in {(time.monotonic() - started) / 60:.1f} min.")
    console.print(f"Report: [bold]{out / 'report' / 'report.html'}[/]")


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add this group's commands to the app."""
    app.command("demo")(demo_command)
