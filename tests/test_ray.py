"""`--executor ray`: the same bytes as the local pool, a killed worker's unit retried, a failing unit's own error.

One local Ray of 2 CPUs serves the module (started and stopped here). Ray's workers import this module to run
its units, so it is put on their path.
"""

import csv
import hashlib
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

import torch  # noqa: E402
from avos import AvosError  # noqa: E402
from avos.env.synthetic import write_synthetic_store  # noqa: E402
from avos.parallel import run_units  # noqa: E402
from avos.perception.cache import CacheJob, cache_features  # noqa: E402
from avos.synthetic.scan import generate_scan  # noqa: E402
from avos.synthetic.world import PRESETS, world_specs  # noqa: E402
from avos.training import train  # noqa: E402
from sb3_drqn import DRQN  # noqa: E402
from test_parallel import SLOW_S, interrupt_when_started, mark_and_sleep, markers  # noqa: E402
from test_perception import classifier_file, world_dir  # noqa: E402, F401  (fixtures)
from typer.testing import CliRunner  # noqa: E402

from avos_cli.main import app  # noqa: E402

pytestmark = pytest.mark.ray
CI_CONFIG = Path(__file__).parents[1] / "configs" / "ci.yaml"
TRAIN = ["train.total_steps=200", "train.n_envs=4", "train.validation_tasks=4", "train.validate_every=100",
         "train.checkpoint_every=100", "env.budget=20", "train.threads=1"]  # fmt: skip


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """A local Ray of 2 CPUs for this module's tests; its workers find this module."""
    here = str(Path(__file__).parent)
    path = os.pathsep.join([here, os.environ.get("PYTHONPATH", "")])
    ray.init(num_cpus=2, num_gpus=0, include_dashboard=False, runtime_env={"env_vars": {"PYTHONPATH": path}})
    yield
    ray.shutdown()


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def tree_digest(folder: Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` by relative path."""
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


@pytest.fixture(scope="module")
def gt_store(world_dir, classifier_file, tmp_path_factory):  # noqa: F811
    out = tmp_path_factory.mktemp("ray_store") / "gt"
    cache_features(CacheJob(str(world_dir), "gt", str(classifier_file), str(out)))
    return out


def test_cache_features_on_ray_writes_the_local_bytes(gt_store, world_dir, classifier_file, tmp_path):  # noqa: F811
    out = tmp_path / "gt"
    result = invoke("cache-features", "--world", world_dir, "--proposals", "gt", "--classifier", classifier_file,
                    "--out", out, "--executor", "ray")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert tree_digest(out) == tree_digest(gt_store)
    assert result.output.count("ran on node") == 3  # a line per scan: where it ran


@pytest.fixture(scope="module")
def tasks(world_dir, tmp_path_factory):  # noqa: F811
    out = tmp_path_factory.mktemp("ray_tasks") / "tasks.csv"
    assert invoke("make-tasks", "--world", world_dir, "--per-pair", 2, "--out", out).exit_code == 0
    return out


def test_eval_on_ray_writes_the_local_episodes(gt_store, tasks, tmp_path):
    common = ["--store", gt_store, "--tasks", tasks, "--method", "random", "--method", "bayesian",
              "--repeats-random", 2, "--budget", 15]  # fmt: skip
    for executor in ("local", "ray"):
        result = invoke("eval", *common, "--out", tmp_path / executor, "--executor", executor, "--workers", 1)
        assert result.exit_code == 0, result.output
    episodes = [(tmp_path / e / "episodes.csv").read_bytes() for e in ("local", "ray")]
    assert episodes[0] == episodes[1] and episodes[0].count(b"\n") > 10


def learned(curve_csv):
    """A learning curve's rows without the wall-clock column."""
    return [{k: v for k, v in row.items() if k != "minutes"} for row in csv.DictReader(open(curve_csv))]


def test_two_seeds_on_ray_learn_what_they_learn_locally(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # relative paths: the Ray workers' folder is not this one unless they go there
    write_synthetic_store("store", {"train": ["Home_001_1", "Home_002_1"]})
    progress = set()
    on_ray = train(CI_CONFIG, "store", "ray", TRAIN, seeds=2, executor="ray",
                   on_progress=lambda seed, p: progress.add((seed, p["steps"])))  # fmt: skip
    local = train(CI_CONFIG, "store", "local", TRAIN, seeds=2)
    assert on_ray["kept_seed"] == local["kept_seed"]
    for seed in (0, 1):
        runs = [tmp_path / run / f"seed_{seed}" for run in ("ray", "local")]
        assert learned(runs[0] / "curve.csv") == learned(runs[1] / "curve.csv")
        weights = [DRQN.load(run / "best.zip").policy.state_dict() for run in runs]
        assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert {seed for seed, _ in progress} == {0, 1} and max(steps for _, steps in progress) >= 200  # relayed


def tiny_scan():
    """The first scan of the tiny world of conftest.py (96×54, seed 0)."""
    preset = PRESETS["tiny"].model_copy(update={"width": 96, "height": 54})
    return next(iter(world_specs(preset, 0)["train"].values()))


def scan_killed_once(folder: str, spec, out: str) -> dict:
    """A work unit: the first run says its pid and waits to be killed; the next makes the scan."""
    pid_file = Path(folder) / "pid"
    if not pid_file.exists():
        pid_file.write_text(str(os.getpid()))
        time.sleep(120)
    (Path(folder) / f"run_{os.getpid()}").touch()
    return generate_scan(spec, out)


def test_a_unit_whose_worker_is_killed_runs_again_to_the_same_bytes(tiny_world_path, tmp_path):
    spec, out = tiny_scan(), tmp_path / "world"
    out.mkdir()

    def kill_the_worker():
        while not (tmp_path / "pid").exists():
            time.sleep(0.05)
        time.sleep(0.2)  # inside the unit's sleep
        os.kill(int((tmp_path / "pid").read_text()), signal.SIGKILL)

    killer = threading.Thread(target=kill_the_worker, daemon=True)
    killer.start()
    [(index, summary)] = run_units(scan_killed_once, [(str(tmp_path), spec, str(out))], executor="ray")
    killer.join(timeout=5)
    assert index == 0 and summary["scan"] == spec.name
    assert len(list(tmp_path.glob("run_*"))) == 1  # the unit ran again, in another worker
    assert tree_digest(out / spec.name) == tree_digest(tiny_world_path / spec.name)


def test_ctrl_c_cancels_the_units_and_ends_the_running_ones(tmp_path):
    units = [(str(tmp_path), i, SLOW_S) for i in range(6)]
    interrupt_when_started(tmp_path, 2)  # the local Ray has 2 CPUs: 2 units run, 4 wait
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        for _ in run_units(mark_and_sleep, units, executor="ray"):
            pass
    time.sleep(1.0)
    assert len(markers(tmp_path, "started")) == 2 and not markers(tmp_path, "done")
    assert time.monotonic() - start < SLOW_S


def fail_on_two(i: int) -> int:
    if i == 2:
        raise AvosError("unit 2: Home_042_1 is not in the world; give one of its scans.")
    return i


def test_a_unit_that_raises_fails_with_its_own_error():
    with pytest.raises(AvosError) as failed:
        list(run_units(fail_on_two, [(i,) for i in range(4)], executor="ray"))
    assert type(failed.value) is AvosError  # not Ray's wrapper of it
    assert str(failed.value) == "unit 2: Home_042_1 is not in the world; give one of its scans."


def test_without_ray_the_command_says_how_to_install_it(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails as if it were not installed
    result = invoke("make-world", "--preset", "tiny", "--out", tmp_path / "w", "--executor", "ray")
    assert result.exit_code == 2 and not (tmp_path / "w").exists()
    install = 'Error: --executor ray needs the ray package: pip install -e ".[ray]" (or pip install "ray>=2.9").'
    assert result.output.strip() == install


def test_a_gpu_seed_is_refused_before_anything_starts_where_ray_has_no_gpu(tmp_path):
    store = write_synthetic_store(tmp_path / "store", {"train": ["Home_001_1"]})
    result = invoke("train", "--config", CI_CONFIG, "--store", store, "--out", tmp_path / "run",
                    "--set", "train.device=cuda", "--executor", "ray")  # fmt: skip
    assert result.exit_code == 2
    message = " ".join(result.output.split())
    assert "Error: train.device: cuda: one unit needs 1 CPU + 1 GPU, but no Ray node has them (2 CPU + 0 GPU)" in (
        message
    )
    assert not (tmp_path / "run").exists()


def test_bench_executor_times_both_executors(gt_store, tasks):
    result = invoke("bench", "executor", "--units", 5, "--repeats", 1, "--store", gt_store, "--tasks", tasks)
    assert result.exit_code == 0, result.output
    rows = {line.split("│")[1].strip(): line for line in result.output.splitlines() if line.count("│") == 6}
    assert set(rows) == {"local", "ray"} and "Ray 2." in result.output and "load average" in result.output


def test_a_sweeps_trials_run_as_ray_tasks_with_the_local_results(tmp_path):
    from avos.sweep import open_study, sweep

    store = write_synthetic_store(tmp_path / "store", {"train": ["Home_001_1", "Home_002_1"]})
    space = tmp_path / "space.yaml"
    space.write_text("drqn.learning_rate: {low: 1.0e-4, high: 1.0e-2, log: true}\n")
    results = []
    for executor in ("local", "ray"):
        out = tmp_path / executor
        sweep(CI_CONFIG, space, store, 2, out, overrides=TRAIN, workers=2, executor=executor)
        trials = open_study(out).trials
        results.append([(t.number, t.state, t.value, t.params) for t in trials])
    assert results[0] == results[1] and len(results[0]) == 2
