"""`avos train`: a tiny run, its outputs, resume, seeds, and the refusals."""

import csv
import json

import numpy as np
import pytest
import torch
from avos import AvosError
from avos.env import EnvConfig, load_tables
from avos.env.synthetic import write_synthetic_store
from avos.training import train
from sb3_drqn import DRQN
from typer.testing import CliRunner

from avos_cli.main import app

torch.set_num_threads(1)
TINY = [
    "train.total_steps=400",
    "train.n_envs=4",
    "train.validation_tasks=4",
    "train.validate_every=200",
    "train.checkpoint_every=200",
    "env.budget=20",
]


def learned(curve_csv):
    """A learning curve's rows without the wall-clock column: what a seed learned, not how fast the machine was."""
    return [{k: v for k, v in row.items() if k != "minutes"} for row in csv.DictReader(open(curve_csv))]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("store")
    return write_synthetic_store(root / "store", SPLITS)


SPLITS = {"train": ["Home_001_1", "Home_002_1"], "validation": ["Home_004_1"], "test_arrangement": ["Home_003_1"]}


def test_train_writes_a_run_and_keeps_the_best_seed(store, tmp_path):
    summary = train("configs/ci.yaml", store, tmp_path / "run", TINY, seeds=2)
    run = tmp_path / "run"
    assert {r["seed"] for r in summary["seeds"]} == {0, 1}
    best = max(summary["seeds"], key=lambda r: r["training_task_success"])
    assert summary["kept_seed"] == best["seed"]
    assert (run / "model.zip").is_file() and (run / "config.yaml").is_file()
    rows = list(csv.DictReader(open(run / "seed_0" / "curve.csv")))
    assert [int(r["steps"]) for r in rows] == sorted(int(r["steps"]) for r in rows) and len(rows) >= 2
    assert (run / "seed_0" / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    kept = DRQN.load(run / "model.zip")
    from_seed = DRQN.load(run / f"seed_{best['seed']}" / "best.zip")
    obs = {k: np.asarray(v)[None] for k, v in kept.observation_space.sample().items()}
    a1, _ = kept.predict(obs, None, np.ones(1, bool), deterministic=True)
    a2, _ = from_seed.predict(obs, None, np.ones(1, bool), deterministic=True)
    assert a1 == a2
    # the resolved config is the one used: the overrides are in it
    assert "total_steps: 400" in (run / "config.yaml").read_text()


def test_seeds_trained_at_once_are_the_seeds_trained_in_turn(store, tmp_path):
    progress, short = set(), TINY + ["train.total_steps=200"]
    at_once = train("configs/ci.yaml", store, tmp_path / "at_once", short, seeds=2, workers=2,
                    on_progress=lambda seed, p: progress.add((seed, p["steps"])))  # fmt: skip
    in_turn = train("configs/ci.yaml", store, tmp_path / "in_turn", short, seeds=2)
    assert [r["seed"] for r in at_once["seeds"]] == [0, 1] and at_once["kept_seed"] == in_turn["kept_seed"]
    for seed in (0, 1):
        curves = [learned(tmp_path / run / f"seed_{seed}" / "curve.csv") for run in ("at_once", "in_turn")]
        assert curves[0] == curves[1]
    assert {seed for seed, _ in progress} == {0, 1} and max(steps for _, steps in progress) >= 200  # relayed


@pytest.mark.parametrize("previous_action", [False, True])
def test_resume_continues_the_same_run(store, tmp_path, previous_action):
    run = tmp_path / "run"
    train("configs/ci.yaml", store, run, TINY + ["train.total_steps=200", f"net.previous_action={previous_action}"])
    first = json.loads((run / "seed_0" / "done.json").read_text())
    assert first["steps"] >= 200
    (run / "seed_0" / "done.json").unlink()  # as if killed after the last checkpoint
    summary = train(None, store, run, ["train.total_steps=600"], resume=True)
    assert summary["seeds"][0]["steps"] >= 600
    steps = [int(r["steps"]) for r in csv.DictReader(open(run / "seed_0" / "curve.csv"))]
    assert steps == sorted(steps) and steps[-1] >= 400  # the curve goes on, it does not restart at 0
    takes = "previous_action" in DRQN.load(run / "model.zip").observation_space.spaces
    assert takes == previous_action  # the resumed run keeps its own config's inputs


def test_resume_with_more_seeds_adds_them(store, tmp_path):
    short = TINY + ["train.total_steps=200"]
    both = train("configs/ci.yaml", store, tmp_path / "both", short, seeds=2)
    run = tmp_path / "grown"
    train("configs/ci.yaml", store, run, short)
    one = (run / "seed_0" / "done.json").read_text()
    grown = train(None, None, run, seeds=2, resume=True)
    assert json.loads((run / "run.json").read_text())["seeds"] == 2
    assert (run / "seed_0" / "done.json").read_text() == one  # the first seed is kept as it was, not retrained
    assert learned(run / "seed_1" / "curve.csv") == learned(tmp_path / "both" / "seed_1" / "curve.csv")
    assert grown["kept_seed"] == both["kept_seed"]  # chosen among all the seeds
    with pytest.raises(AvosError, match="the run has 2 seeds; --seeds 1 cannot take seeds away"):
        train(None, None, run, seeds=1, resume=True)


def test_refusals(store, tmp_path):
    with pytest.raises(AvosError, match="unknown config key 'drqn.learning_rat'"):
        train("configs/ci.yaml", store, tmp_path / "a", ["drqn.learning_rat=1"])
    with pytest.raises(AvosError, match="built with proposals='gt' but the environment expects 'selective-search'"):
        train("configs/ci.yaml", store, tmp_path / "b", TINY + ["env.proposals=selective-search"])
    train("configs/ci.yaml", store, tmp_path / "c", TINY + ["train.total_steps=50"])
    with pytest.raises(AvosError, match="a run is already there"):
        train("configs/ci.yaml", store, tmp_path / "c", TINY)
    with pytest.raises(AvosError, match="no run to resume"):
        train(None, store, tmp_path / "nothing", resume=True)


def test_cli_train(store, tmp_path):
    args = ["train", "--store", str(store), "--out", str(tmp_path / "run"), "--config", "configs/ci.yaml"]
    result = CliRunner().invoke(app, args + [a for s in TINY for a in ("--set", s)])
    assert result.exit_code == 0, result.output
    assert "Kept seed 0" in result.output
    png = tmp_path / "run" / "seed_0" / "curve.png"
    png.unlink()
    result = CliRunner().invoke(app, ["curve", str(tmp_path / "run")])
    assert result.exit_code == 0 and png.read_bytes()[:4] == b"\x89PNG", result.output
    result = CliRunner().invoke(app, ["curve", str(tmp_path)])
    assert result.exit_code == 2 and "no seed_*/curve.csv" in result.output


def test_paper_and_quick_configs_load_and_build(store):
    from avos.config import load_config
    from avos.env import SearchVecEnv
    from avos.training import TrainConfig, make_model

    for name, hidden, layers in (("configs/paper.yaml", 1536, 3), ("configs/quick.yaml", 128, 1)):
        cfg = load_config(TrainConfig, name)
        assert cfg.net.lstm_hidden == hidden and cfg.net.lstm_layers == layers
    cfg = load_config(TrainConfig, "configs/quick.yaml")
    env = SearchVecEnv(load_tables(store), 2, config=cfg.env, seed=0)
    model = make_model(cfg, env, None, __import__("pathlib").Path("/tmp"), 0)
    obs = env.reset()
    action, state = model.predict(obs, None, np.ones(2, bool), deterministic=True)
    assert action.shape == (2,) and state[0].shape == (1, 2, 128)


def test_same_seed_trains_the_same_agent(store, tmp_path):
    for name in ("a", "b"):
        train("configs/ci.yaml", store, tmp_path / name, TINY)
    curves = [learned(tmp_path / n / "seed_0" / "curve.csv") for n in ("a", "b")]
    assert curves[0] == curves[1]
    models = [DRQN.load(tmp_path / n / "model.zip") for n in ("a", "b")]
    for p, q in zip(models[0].policy.parameters(), models[1].policy.parameters(), strict=True):
        assert torch.equal(p, q)


PQN_TINY = [
    "train.total_steps=512",
    "train.n_envs=8",
    "pqn.n_steps=8",
    "pqn.n_minibatches=2",
    "train.validation_tasks=4",
    "train.validate_every=256",
    "train.checkpoint_every=256",
    "train.time_limit_minutes=null",
    "env.budget=20",
]


def test_pqn_trains_on_index_observations_resumes_and_is_evaluated_on_full_ones(store, tmp_path):
    from avos.env import SearchEnv, SearchVecEnv
    from avos.evaluation.agent import DrqnPolicy
    from avos.evaluation.tasks import validation_tasks
    from avos.training import agent_view
    from sb3_drqn import PQN

    run = tmp_path / "run"
    train("configs/pqn.yaml", store, run, PQN_TINY)
    model = PQN.load(run / "model.zip")
    assert set(model.policy.lookup_tables) == {"view", "crop"} and model.policy.q_net_target is None
    rows = list(csv.DictReader(open(run / "seed_0" / "curve.csv")))
    assert [int(r["steps"]) for r in rows] == [8, 256, 512]  # on the grid, and the last point where training ended
    assert rows[0]["loss"] == "" and rows[0]["note"] == "no update yet: waiting for the first rollout"
    assert all(float(r["loss"]) >= 0 and r["note"] == "" for r in rows[1:])
    assert float(rows[-1]["minutes"]) > float(rows[0]["minutes"])
    (run / "seed_0" / "done.json").unlink()  # as if killed after the last checkpoint
    summary = train(None, None, run, ["train.total_steps=1024"], resume=True)  # the store from run.json
    assert summary["seeds"][0]["steps"] == 1024  # total_steps counts from the run's start
    assert [int(r["steps"]) for r in csv.DictReader(open(run / "seed_0" / "curve.csv"))][-2:] == [768, 1024]
    # ours:RUN plays on full observations (SearchEnv) exactly as the model does on index observations
    agent = PQN.load(run / "model.zip")
    vec = SearchVecEnv(load_tables(store), 1, split="train", observation="index", config=EnvConfig(budget=20))
    task = validation_tasks(vec.tables, 1, seed=3)[0]
    indexed = agent_view(SearchVecEnv(vec.tables, 1, tasks=[task], observation="index"), {"previous_action"})
    policy = DrqnPolicy(run, vec.tables)
    env = SearchEnv(vec.tables, tasks=[task])
    obs, info = env.reset(options={"task": task})
    policy.reset(info, np.random.default_rng())
    vec_obs, state, start = indexed.reset(), None, np.ones(1, bool)
    for _ in range(20):
        expected, state = agent.predict(vec_obs, state, start, deterministic=True)
        assert policy.act(obs, info) == int(expected[0])
        obs, _, terminated, truncated, info = env.step(int(expected[0]))
        vec_obs, _, start, _ = indexed.step(expected)
        if terminated or truncated:
            break


def test_unknown_pqn_keys_and_algorithms_are_refused(store, tmp_path):
    with pytest.raises(AvosError, match="unknown config key 'pqn.lambda'"):
        train("configs/pqn.yaml", store, tmp_path / "a", ["pqn.lambda=0.5"])
    with pytest.raises(AvosError, match="bad value for 'algorithm'"):
        train("configs/pqn.yaml", store, tmp_path / "b", ["algorithm=ppo"])


def test_run_curves_are_each_runs_seed_curves_in_order(tmp_path):
    from avos.training import read_curve, run_curves

    for run, seeds in (("pqn", (1, 0)), ("drqn", (0,))):
        for k in seeds:
            (tmp_path / run / f"seed_{k}").mkdir(parents=True)
            (tmp_path / run / f"seed_{k}" / "curve.csv").write_text(f"steps,validation_success\n{100 * (k + 1)},0.5\n")
    curves = run_curves([tmp_path / "pqn", tmp_path / "drqn"])
    assert [(name, list(seeds)) for name, seeds in curves] == [("pqn", ["seed 0", "seed 1"]), ("drqn", ["seed 0"])]
    assert (
        curves[0][1]["seed 1"]
        == read_curve(tmp_path / "pqn" / "seed_1" / "curve.csv")
        == [{"steps": "200", "validation_success": "0.5"}]
    )


def test_a_run_records_its_splits_and_validates_on_the_held_out_scans_only(store, tmp_path, monkeypatch):
    import avos.training

    drawn = []
    real = avos.training.validation_tasks
    monkeypatch.setattr(avos.training, "validation_tasks", lambda *a, **k: drawn.extend(real(*a, **k)) or drawn)
    summary = train("configs/ci.yaml", store, tmp_path / "run", TINY)
    assert {t.scan for t in drawn} == {"Home_004_1"}  # neither a training nor a test scan
    recorded = json.loads((tmp_path / "run" / "run.json").read_text())
    assert recorded["splits"] == SPLITS
    assert recorded["validation"] == summary["validation"]
    held = {"split": "validation", "held_out": True, "scans": ["Home_004_1"]}
    assert {k: recorded["validation"][k] for k in held} == held and len(recorded["validation"]["features_sha256"]) == 64


def test_a_store_without_validation_scans_validates_on_its_training_scans_and_says_so(tmp_path):
    from avos.env import load_validation_tables
    from avos.evaluation.tasks import validation_tasks

    store = write_synthetic_store(tmp_path / "store", {"train": ["Home_001_1"], "test_arrangement": ["Home_003_1"]})
    tables = load_validation_tables(store)
    assert tables.scans == ["Home_001_1"] and not tables.validation.held_out
    assert "validation on the 1 training scans: the splits have no validation scans" in tables.validation.note
    assert {t.scan for t in validation_tasks(tables, 50, seed=0)} == {"Home_001_1"}
    summary = train("configs/ci.yaml", store, tmp_path / "run", TINY)
    fallback = {"split": "train", "held_out": False, "scans": ["Home_001_1"]}
    assert {k: summary["validation"][k] for k in fallback} == fallback
    result = CliRunner().invoke(app, ["train", "--resume", str(tmp_path / "run")])
    assert result.exit_code == 0 and "the splits have no validation scans" in " ".join(result.output.split())


def test_overlapping_splits_are_refused_when_the_store_opens_and_when_a_run_starts(tmp_path):
    from avos.store import open_store

    splits = {"train": ["Home_001_1", "Home_002_1"], "validation": ["Home_002_1"], "test_arrangement": ["Home_003_1"]}
    store = write_synthetic_store(tmp_path / "store", splits)
    message = "scan Home_002_1 is in both the train and the validation split; a scan belongs to one split"
    from avos.env import Task
    from avos.evaluation.search import evaluate_search

    tasks = [Task("Home_003_1", "red_cup", "none.jpg")]  # refused before the start image is looked up
    evaluation = lambda: evaluate_search(store, tasks, ["random"], tmp_path / "eval")  # noqa: E731
    for opening in (lambda: open_store(store), lambda: load_tables(store), evaluation):
        with pytest.raises(AvosError, match=message) as error:
            opening()
        assert "\n" not in str(error.value) and str(error.value).startswith(str(store / "store.json"))
    result = CliRunner().invoke(app, ["train", "--store", str(store), "--out", str(tmp_path / "run"),
                                      "--config", "configs/ci.yaml"])  # fmt: skip
    assert result.exit_code == 2 and message in " ".join(result.output.split())
    assert not (tmp_path / "run").exists()  # refused before anything was written
    # a run whose store's splits changed under it is not resumed
    good = write_synthetic_store(tmp_path / "good", SPLITS)
    train("configs/ci.yaml", good, tmp_path / "run", TINY + ["train.total_steps=50"])
    info = json.loads((good / "store.json").read_text())
    info["splits"]["validation"] = {}
    (good / "store.json").write_text(json.dumps(info))
    with pytest.raises(AvosError, match="the run started on other splits than"):
        train(None, None, tmp_path / "run", resume=True)
