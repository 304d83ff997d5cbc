"""`avos sweep`: a study of ci-sized trials, killed and resumed, pruning, best.yaml, the report and the refusals."""

import os
import re
import signal
import subprocess
import sys
import time

import optuna
import pytest
import torch
from avos import AvosError
from avos.config import dump_config, load_config
from avos.env.synthetic import write_synthetic_store
from avos.report.sweep import build_sweep_report
from avos.sweep import SweepSettings, load_space, open_study, sweep, trial_dir
from avos.training import TrainConfig, read_curve, train
from optuna.trial import TrialState
from typer.testing import CliRunner

from avos_cli.main import app

torch.set_num_threads(1)
CI = "configs/ci.yaml"
TINY = [
    "train.total_steps=200",
    "train.n_envs=4",
    "train.validation_tasks=4",
    "train.validate_every=50",
    "train.checkpoint_every=200",
    "env.budget=20",
]
SPACE = """\
drqn.learning_rate: {low: 1.0e-4, high: 1.0e-2, log: true}
drqn.gamma: {low: 0.9, high: 1.0}
net.lstm_hidden: {choices: [16, 32]}
"""
SPACE_KEYS = ["drqn.learning_rate", "drqn.gamma", "net.lstm_hidden"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    return write_synthetic_store(
        root / "store", {"train": ["Home_001_1", "Home_002_1"], "test_arrangement": ["Home_003_1"]}
    )


@pytest.fixture(scope="module")
def space(tmp_path_factory):
    path = tmp_path_factory.mktemp("space") / "space.yaml"
    path.write_text(SPACE)
    return path


def finished(out):
    try:
        study = open_study(out)
    except AvosError:  # the database is there, its study not yet
        return []
    return [t for t in study.trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]


def kept(trial):
    """What must not change about a finished trial when the sweep resumes."""
    return (trial.number, trial.state, trial.value, trial.params, trial.intermediate_values, trial.datetime_complete)


@pytest.fixture(scope="module")
def resumed(store, space, tmp_path_factory):
    """A 4-trial sweep killed (SIGKILL) while its third trial trains, then run again to the end; returns the folder
    and the two first trials as they were before the kill."""
    out = tmp_path_factory.mktemp("resumed") / "sweep"
    args = ["sweep", "--config", CI, "--space", str(space), "--store", str(store), "--trials", "4", "--out", str(out)]
    args += [f"--set={item}" for item in TINY]
    code = "import sys, torch; torch.set_num_threads(1); from avos_cli.main import app; sys.argv[0] = 'avos'; app()"
    process = subprocess.Popen([sys.executable, "-c", code, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.2)
            # reading only once trial 0 has started: opening the database while the sweep creates it would race
            if trial_dir(out, 0).is_dir() and len(finished(out)) >= 2:
                if any(t.state == TrialState.RUNNING for t in open_study(out).trials):
                    break
        assert process.poll() is None, process.stderr.read().decode()
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.kill()
        process.wait()
    before = open_study(out).trials
    assert len(finished(out)) == 2 and before[2].state == TrialState.RUNNING
    sweep(CI, space, store, 4, out, overrides=TINY)
    return out, before


def test_a_killed_sweep_resumes_and_keeps_its_finished_trials(resumed):
    out, before = resumed
    after = open_study(out).trials
    assert [kept(t) for t in after[:2]] == [kept(t) for t in before[:2]]
    assert len(finished(out)) == 4
    # the interrupted trial is marked failed, and its settings trained again in a later trial
    assert after[2].state == TrialState.FAIL and not trial_dir(out, 2).exists()
    assert any(t.params == before[2].params and t.state == TrialState.COMPLETE for t in after[3:])
    # trial 0 is the config as given
    assert after[0].params == {"drqn.learning_rate": 1.0e-3, "drqn.gamma": 1.0, "net.lstm_hidden": 32}
    for t in finished(out):
        assert (trial_dir(out, t.number) / "config.yaml").is_file()


def test_best_yaml_is_the_best_trial_config_and_trains(resumed, store, tmp_path):
    out, _ = resumed
    study = open_study(out)
    best = study.best_trial
    assert best.value == max(t.value for t in study.trials if t.state == TrialState.COMPLETE)
    assert (out / "best.yaml").read_text().endswith((trial_dir(out, best.number) / "config.yaml").read_text())
    summary = train(out / "best.yaml", store, tmp_path / "again")
    assert summary["seeds"][0]["steps"] >= 200  # train.total_steps of the ci-sized trials
    cfg = load_config(TrainConfig, tmp_path / "again" / "config.yaml")
    assert (cfg.drqn.learning_rate, cfg.drqn.gamma, cfg.net.lstm_hidden) == tuple(best.params.values())


def test_the_report_tables_and_plots(resumed):
    out, _ = resumed
    report = build_sweep_report(out)
    assert [row[0].text for row in report.trials.rows] == ["0", "1", "2", "3", "4"]
    assert report.trials.rows[2][1].text == "failed (redone)"
    assert sorted(row[0].text for row in report.importances.rows) == sorted(SPACE_KEYS)  # 4 complete trials
    for name in ("history.png", "curves.png", "report.md", "report.html"):
        assert (out / "report" / name).stat().st_size > 1000
    assert "drqn.learning_rate" in (out / "report" / "report.md").read_text()


def test_a_trial_below_the_median_is_pruned(store, space, tmp_path):
    out = tmp_path / "sweep"
    settings = SweepSettings(startup_trials=1, warmup_validations=1)
    sweep(CI, space, store, 0, out, overrides=TINY, settings=settings)  # the study, trial 0 queued, nothing run
    study = open_study(out)
    grid = [4, 52, 100, 152, 200]  # where the 4-env runs validate: the first step on or past each 50 (and at 0)
    perfect = optuna.trial.create_trial(
        params={"drqn.learning_rate": 1e-3, "drqn.gamma": 1.0, "net.lstm_hidden": 32},
        distributions=load_space(space, CI, TINY),
        value=1.0,
        intermediate_values=dict.fromkeys(grid, 1.0),
    )
    study.add_trial(perfect)  # trial 1, with a folder as a trial run by the sweep has
    trial_dir(out, 1).mkdir(parents=True)
    (trial_dir(out, 1) / "config.yaml").write_text(dump_config(load_config(TrainConfig, CI, TINY)))
    sweep(CI, space, store, 2, out, overrides=TINY, settings=settings)
    trial = open_study(out).trials[0]
    assert trial.state == TrialState.PRUNED
    steps = [int(r["steps"]) for r in read_curve(trial_dir(out, 0) / "seed_0" / "curve.csv")]
    assert steps == grid[:2]  # stopped at its first validation past the warm-up
    assert not (trial_dir(out, 0) / "summary.json").exists()


@pytest.mark.parametrize(
    "space_text, message",
    [
        (
            "drqn.lerning_rate: {low: 1.0e-4, high: 1.0e-2}",
            "unknown config key 'drqn.lerning_rate'; did you mean 'drqn.learning_rate'?",
        ),  # fmt: skip
        ("drqn.gamma: {low: 1.0, high: 0.9}", "low (1.0) must be below high (0.9)"),
        ("drqn.learning_rate: {low: 0, high: 1.0e-2, log: true}", "log: true needs low > 0"),
        ("drqn.n_steps: {low: 1, high: 5}", "bad value for 'drqn.n_steps'"),  # an int key with a float range
        ("drqn.n_steps: {low: 1.5, high: 5, type: int}", "low and high must both be integers"),
        ("net.lstm_hidden: {choices: []}", "choices must be a non-empty list"),
        ("drqn.gamma: {low: 0.9, hi: 0.99}", "give {low, high}"),
        ("drqn.gamma: {low: 0.5, high: 0.9}", "the config's own value 1.0 is outside the space"),
    ],
)
def test_a_bad_space_is_refused_before_anything_runs(space_text, message, store, tmp_path):
    path = tmp_path / "space.yaml"
    path.write_text(space_text + "\n")
    with pytest.raises(AvosError, match="^" + re.escape(f"{path}: ")) as err:
        sweep(CI, path, store, 1, tmp_path / "sweep", overrides=TINY)
    assert message in str(err.value)
    assert not (tmp_path / "sweep").exists()


def test_a_study_of_another_config_is_refused(store, space, tmp_path):
    out = tmp_path / "sweep"
    sweep(CI, space, store, 0, out, overrides=TINY)
    args = ["sweep", "--config", CI, "--space", str(space), "--store", str(store), "--trials", "1", "--out", str(out)]
    result = CliRunner().invoke(app, [*args, *(f"--set={item}" for item in TINY), "--set", "env.budget=30"])
    assert result.exit_code == 2
    assert "holds the sweep of another config, space or store" in result.output
    assert len(result.output.strip().splitlines()) == 2  # the folder line and the one-line error
    assert len(open_study(out).trials) == 1  # trial 0 still queued, nothing run


def test_a_sweep_folder_whose_study_is_not_created_yet_is_refused_clearly(tmp_path):
    optuna.storages.RDBStorage(f"sqlite:///{tmp_path / 'study.db'}")  # the database alone, as a starting sweep has it
    with pytest.raises(AvosError, match="holds no study yet"):
        open_study(tmp_path)
