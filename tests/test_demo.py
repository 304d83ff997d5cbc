"""`avos demo`'s stages and its refusal of a wrong --world (the whole demo runs in test_cli_e2e.py)."""

from pathlib import Path

from typer.testing import CliRunner

from avos_cli.demo import demo_stages
from avos_cli.main import app


def test_a_missing_world_is_named_and_leaves_no_folder(tmp_path):
    out = tmp_path / "demo"
    result = CliRunner().invoke(app, ["demo", "--fast", "--world", str(tmp_path / "nope"), "--out", str(out)])
    assert result.exit_code == 2
    assert f"--world {tmp_path / 'nope'}: the path does not exist" in " ".join(result.output.split())
    assert not out.exists()


def test_a_folder_that_is_no_world_leaves_no_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "demo"
    result = CliRunner().invoke(app, ["demo", "--fast", "--world", str(tmp_path / "empty"), "--out", str(out)])
    assert result.exit_code == 2 and "no instance_id_map.txt" in result.output
    assert not out.exists()


def test_with_ray_every_parallel_stage_runs_on_the_cluster(tmp_path):
    stages = demo_stages(tmp_path, True, 0, 2, None, "ray", "10.0.0.1:6379")
    parallel = [args for _, args, _ in stages if "--workers" in args or args[0] == "train"]
    assert {args[0] for args in parallel} == {
        "make-world",
        "cache-features",
        "train",
        "tune-threshold",
        "eval",
        "eval-subtasks",
    }
    for args in parallel:
        assert args[args.index("--executor") + 1] == "ray" and args[args.index("--ray-address") + 1] == "10.0.0.1:6379"
    local = demo_stages(tmp_path, True, 0, 2, None)
    assert not any("--executor" in args for _, args, _ in local)  # the local demo's commands are unchanged


def test_world_stats_stage_feeds_the_report(tmp_path):
    for world in (None, tmp_path / "avd"):
        stages = {name: (args, product) for name, args, product in demo_stages(tmp_path, True, 0, 1, world)}
        args, product = stages["world-stats"]
        assert args[:2] == ["world-stats", str(world or tmp_path / "world")] and product == tmp_path / "world-stats"
        report, _ = stages["report"]
        assert report[report.index("--world-stats") + 1] == str(product)
        names = list(stages)
        assert names.index("world-stats") < names.index("classifier")  # early: a wrong world shows at once


def test_stages_run_the_commands_of_the_app_that_runs_the_demo(tmp_path, monkeypatch):
    import avos_cli.demo

    bench = ["bench", "env", "--scans", "2", "--side", "3", "--dim", "8", "--steps", "100", "--repeats", "1"]
    bench += ["--episodes", "1", "--dtypes", "float32", "--no-index"]
    wrong = ["make-tasks", "--world", str(tmp_path / "nope"), "--out", str(tmp_path / "tasks.csv")]
    stages = [("bench", bench, None), ("tasks", wrong, tmp_path / "tasks.csv")]
    monkeypatch.setattr(avos_cli.demo, "demo_stages", lambda *args: stages)
    result = CliRunner().invoke(app, ["demo", "--fast", "--out", str(tmp_path / "demo")])
    assert "memory-copy ceiling" in result.output and (tmp_path / "demo" / "stages" / "bench.done").is_file()
    assert result.exit_code == 2 and "no instance_id_map.txt" in result.output  # the failed stage's own error
    assert not (tmp_path / "demo" / "stages" / "tasks.done").exists()


def test_the_full_demo_trains_each_proposal_type_with_the_config_validation_kept(tmp_path):
    from avos.config import load_config
    from avos.training import TrainConfig

    stages = {name: args for name, args, _ in demo_stages(tmp_path, False, 0, 2)}
    configs = {p: Path(stages[f"train-{p}"][stages[f"train-{p}"].index("--config") + 1]) for p in ("gt", "ss")}
    assert {p: c.name for p, c in configs.items()} == {"gt": "pqn-tuned.yaml", "ss": "pqn.yaml"}
    assert load_config(TrainConfig, configs["gt"]).net.lstm_hidden == 256  # the file the demo names loads


def test_each_evaluation_reads_the_tunings_chained_after_its_baselines_threshold(tmp_path):
    stages = demo_stages(tmp_path, True, 0, 2)
    order = [name for name, _, _ in stages]
    args = {name: a for name, a, _ in stages}
    products = {name: p for name, _, p in stages}

    def value(name, flag):
        return args[name][args[name].index(flag) + 1]

    evaluations = [n for n in order if n.split("-")[0] in ("eval", "exploration", "approaching", "termination")]
    assert len(evaluations) == 6
    for name in evaluations:
        p = name.rsplit("-", 1)[1]
        protocol = "termination" if name.startswith("termination") else "search"
        margin, threshold = f"margin-{protocol}-{p}", f"threshold-{protocol}-{p}"
        assert order.index(threshold) < order.index(margin) < order.index(name)
        assert value(margin, "--method") == f"ours:{tmp_path / 'runs' / p}" and value(margin, "--protocol") == protocol
        assert value(margin, "--baselines-config") == str(products[threshold] / "baselines.yaml")
        last = margin
        if protocol == "search":  # the planner's declaration mass last, on the thresholds' validation draw
            last = f"mass-search-{p}"
            assert order.index(margin) < order.index(last) < order.index(name)
            assert value(last, "--method") == "bayesian" and value(last, "--protocol") == "search"
            assert value(last, "--baselines-config") == str(products[margin] / "baselines.yaml")
            assert [value(last, f) for f in ("--store", "--seed")] == [
                value(threshold, f) for f in ("--store", "--seed")
            ]
        assert value(name, "--baselines-config") == str(products[last] / "baselines.yaml")
    assert not any(n.startswith("mass-termination") for n in order)  # Table IV's planner keeps the paper's mass


def test_the_planners_mass_is_chosen_on_the_first_of_the_thresholds_validation_tasks(tmp_path):
    for fast, planner_tasks in ((True, 50), (False, 100)):
        args = {name: a for name, a, _ in demo_stages(tmp_path, fast, 0, 2)}
        tasks = {name: int(a[a.index("--tasks") + 1]) for name, a in args.items() if a[0] == "tune-threshold"}
        assert {n: t for n, t in tasks.items() if n.startswith("mass")} == {
            "mass-search-gt": planner_tasks,
            "mass-search-ss": planner_tasks,
        }
        assert {t for n, t in tasks.items() if not n.startswith("mass")} == {50 if fast else 600}


def test_the_full_demos_world_adds_training_homes_and_keeps_the_small_presets_held_out_scans(tmp_path):
    from avos.synthetic.world import resolve_preset, world_specs

    make = {name: args for name, args, _ in demo_stages(tmp_path, False, 0, 2)}["world"]
    homes = int(make[make.index("--extra-train-homes") + 1])
    assert make[make.index("--preset") + 1] == "small" and homes >= 1
    enlarged, small = (world_specs(resolve_preset("small", extra_train_homes=k), 0) for k in (homes, None))
    assert len(enlarged["train"]) == 3 * (1 + homes)
    # equal specs make equal bytes (test_same_seed_gives_byte_identical_scans)
    assert {s: enlarged[s] for s in enlarged if s != "train"} == {s: small[s] for s in small if s != "train"}
