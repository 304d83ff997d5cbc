"""`avos make-tasks`, `avos eval` and `avos eval-subtasks` from the command line, and the ``ours:RUN`` agent."""

import csv
import json

import numpy as np
import pytest
import torch
from avos.dataset.instances import INSTANCE_IDS, TEST_OBJECTS
from avos.env import EnvConfig, SearchEnv
from avos.evaluation import read_tasks
from avos.evaluation.runner import check_tasks
from avos.evaluation.search import evaluate_search
from avos.evaluation.subtasks import evaluate_subtask
from typer.testing import CliRunner

from avos_cli.main import app
from tests.test_eval import make_store, some_tasks

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("eval_cli") / "store")


def invoke(*args):
    result = CliRunner().invoke(app, [str(a) for a in args])
    return result


@pytest.mark.parametrize(("kind", "per_pair"), [("search", 3), ("approach", 2)])
def test_make_tasks_draws_per_test_scan_and_present_object(tiny_world, tiny_world_path, tmp_path, kind, per_pair):
    out = tmp_path / "tasks.csv"
    result = invoke("make-tasks", "--world", tiny_world_path, "--kind", kind, "--per-pair", per_pair, "--out", out)
    assert result.exit_code == 0, result.output
    tasks = read_tasks(out)
    test_scans = [s for split in ("test_arrangement", "test_apartment") for s in tiny_world.split(split)]
    pairs = {}
    for task in tasks:
        pairs[(task.scan, task.target)] = pairs.get((task.scan, task.target), 0) + 1
        assert task.scan in test_scans and task.target in TEST_OBJECTS
    assert set(pairs.values()) == {per_pair}
    for scan in test_scans:
        s = tiny_world.scan(scan)
        present = {o for o in TEST_OBJECTS if o in s.present_names and any(s.has_box[:, INSTANCE_IDS[o]])}
        assert {o for (sc, o) in pairs if sc == scan} == present
    if kind == "approach":
        assert all(tiny_world.scan(t.scan).in_view(tiny_world.scan(t.scan).image_index(t.start),
                                                   INSTANCE_IDS[t.target]) for t in tasks)  # fmt: skip
    again = tmp_path / "again.csv"
    invoke("make-tasks", "--world", tiny_world_path, "--kind", kind, "--per-pair", per_pair, "--out", again)
    assert again.read_text() == out.read_text()


def write_task_file(path, tasks):
    path.write_text("".join(f"{t.scan},{t.target},{t.start}\n" for t in tasks))
    return path


def test_eval_command_writes_csv_and_summary(store, tmp_path):
    tasks = write_task_file(tmp_path / "tasks.csv", some_tasks(store, per_scan=2))
    out = tmp_path / "out"
    result = invoke("eval", "--store", store, "--tasks", tasks, "--method", "random", "--method", "random-threshold",
                    "--out", out, "--workers", 1, "--repeats-random", 2, "--budget", 20)  # fmt: skip
    assert result.exit_code == 0, result.output
    with open(out / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 2 * 6 and {r["method"] for r in rows} == {"random", "random-threshold"}
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["methods"]) == {"random", "random-threshold"}
    assert "random-threshold" in result.output


def test_eval_command_refusals(store, tmp_path):
    good = some_tasks(store, per_scan=1)
    tasks = write_task_file(tmp_path / "tasks.csv", good + [good[0].__class__("Home_042_1", "red_cup", "x.jpg")])
    result = invoke("eval", "--store", store, "--tasks", tasks, "--method", "random", "--out", tmp_path / "o")
    assert result.exit_code == 2 and "row 4: unknown scan 'Home_042_1'" in result.output
    tasks = write_task_file(tmp_path / "ok.csv", good)
    result = invoke("eval", "--store", store, "--tasks", tasks, "--method", "wander", "--out", tmp_path / "o")
    assert result.exit_code == 2 and "wander" in result.output and "ours:RUN" in result.output


def test_eval_subtasks_command_termination(store, tmp_path):
    tasks = write_task_file(tmp_path / "tasks.csv", some_tasks(store, per_scan=2))
    out = tmp_path / "out"
    result = invoke("eval-subtasks", "--kind", "termination", "--store", store, "--tasks", tasks,
                    "--method", "certainty-threshold", "--method", "random", "--out", out, "--workers", 1,
                    "--repeats-random", 4)  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["methods"]["random"]["all"]["episodes"] == 4 * 6
    assert summary["methods"]["certainty-threshold"]["all"]["episodes"] == 6


def saved_agent(store, run, previous_action=False, tasks=None):
    from sb3_drqn import DRQN, VecPreviousAction
    from stable_baselines3.common.vec_env import DummyVecEnv

    tasks = tasks or some_tasks(store)
    env = SearchEnv(check_tasks(store, tasks), tasks=tasks)
    if previous_action:
        env = VecPreviousAction(DummyVecEnv([lambda: env]))
    net = dict(pre_lstm=[16], lstm_hidden=16, value=[16], advantage=[16])
    model = DRQN("MultiInputLstmPolicy", env, policy_kwargs=dict(net_arch=net), seed=0, device="cpu")
    run.mkdir()
    model.save(run / "model.zip")
    return model


def test_the_trained_agent_runs_greedily_with_its_lstm_state(store, tmp_path):
    model = saved_agent(store, tmp_path / "run")
    tasks = some_tasks(store, per_scan=2)
    method = f"ours:{tmp_path / 'run'}"
    evaluate_search(store, tasks, [method], tmp_path / "a", budget=12)
    evaluate_search(store, tasks, [method], tmp_path / "b", budget=12)
    text = (tmp_path / "a" / "episodes.csv").read_text()
    assert text == (tmp_path / "b" / "episodes.csv").read_text()  # greedy: no randomness
    with open(tmp_path / "a" / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    # replay the first episode by hand with SB3's predict, carrying the state
    env = SearchEnv(check_tasks(store, tasks), tasks=tasks, config=EnvConfig(budget=12))
    obs, info = env.reset(options={"task": tasks[0]})
    state, start, steps, reward = None, np.array([True]), 0, 0.0
    while True:
        action, state = model.predict({k: v[None] for k, v in obs.items()}, state, start, deterministic=True)
        start = np.array([False])
        obs, r, terminated, truncated, info = env.step(int(action[0]))
        steps, reward = steps + 1, reward + r
        if terminated or truncated:
            break
    assert float(rows[0]["reward"]) == reward
    assert int(rows[0]["steps"]) == steps and rows[0]["success"] == str(info["is_success"])


def test_the_agent_is_told_the_move_that_brought_it_its_own_or_the_oracles(store, tmp_path):
    from avos.evaluation.agent import DrqnPolicy
    from sb3_drqn import PREVIOUS_ACTION_KEY

    saved_agent(store, tmp_path / "run", previous_action=True)
    tasks = some_tasks(store)
    tables = check_tasks(store, tasks)
    policy = DrqnPolicy(tmp_path / "run", tables)
    seen = []
    predict = policy.model.predict
    policy.model.predict = lambda batch, *a, **k: (seen.append(batch[PREVIOUS_ACTION_KEY][0].argmax()
                                                               if batch[PREVIOUS_ACTION_KEY].any() else -1),
                                                   predict(batch, *a, **k))[1]  # fmt: skip
    env = SearchEnv(tables, tasks=tasks)
    obs, info = env.reset(options={"task": tasks[0]})
    policy.reset(info, np.random.default_rng())
    chosen = policy.act(obs, info)
    image = tables.image_index(tables.scan_index(info["scan"]), info["image"])
    reached = tables.next_pose[image * 7 : image * 7 + 7]
    # another mover (the termination oracle) takes a legal move that the agent did not choose
    move = next(m for m in range(1, 7) if tables.legal[image * 7 + m] and reached[m] != reached[chosen])
    obs, *_, info = env.step(move)
    own = policy.act(obs, info)
    obs, *_, info = env.step(own)  # now the agent's own choice moved it
    policy.act(obs, info)
    assert seen == [-1, move, own]


def test_baselines_settings_come_from_set(store, tmp_path):
    tasks = write_task_file(tmp_path / "tasks.csv", some_tasks(store, per_scan=1))
    out = tmp_path / "out"
    result = invoke("eval", "--store", store, "--tasks", tasks, "--method", "random-threshold", "--out", out,
                    "--workers", 1, "--repeats-random", 2, "--budget", 9, "--set", "threshold=1.0")  # fmt: skip
    assert result.exit_code == 0, result.output
    with open(out / "episodes.csv") as fh:
        assert {r["steps"] for r in csv.DictReader(fh)} == {"9"}  # a confidence is never above 1: no declaration
    assert json.loads((out / "summary.json").read_text())["baselines_config"]["threshold"] == 1.0
    result = invoke("eval", "--store", store, "--tasks", tasks, "--method", "random", "--out", out,
                    "--set", "treshold=0.5")  # fmt: skip
    assert result.exit_code == 2 and "treshold" in result.output


def test_subtasks_keep_one_scenario(store, tmp_path):
    tasks = write_task_file(tmp_path / "tasks.csv", some_tasks(store, per_scan=2))
    out = tmp_path / "out"
    result = invoke("eval-subtasks", "--kind", "exploration", "--store", store, "--tasks", tasks, "--method", "random",
                    "--out", out, "--workers", 1, "--repeats-random", 1, "--budget", 5,
                    "--scenario", "test_arrangement")  # fmt: skip
    assert result.exit_code == 0, result.output
    with open(out / "episodes.csv") as fh:
        assert {r["scan"] for r in csv.DictReader(fh)} == {"Home_005_2", "Home_003_2"}
    result = invoke("eval-subtasks", "--kind", "exploration", "--store", store, "--tasks", tasks, "--method", "random",
                    "--out", out, "--scenario", "test_kitchen")  # fmt: skip
    assert result.exit_code == 2 and "no split 'test_kitchen'" in result.output


@pytest.mark.parametrize("previous_action", [False, True])
def test_the_agent_plays_batched_as_one_by_one_whatever_the_workers_or_neighbours(
    store, tmp_path, monkeypatch, previous_action
):
    import avos.evaluation.runner as runner
    from avos.evaluation.agent import DrqnPolicy

    saved_agent(store, tmp_path / "run", previous_action=previous_action)
    tasks = some_tasks(store, per_scan=4)
    method = f"ours:{tmp_path / 'run'}"
    monkeypatch.setattr(runner, "AGENT_BATCH", 5)  # several batches, so that two workers share them
    texts = []
    for name, kwargs in [("one_by_one", {"batched": False}), ("batched", {}), ("two_workers", {"workers": 2})]:
        evaluate_search(store, tasks, [method], tmp_path / name, budget=12, **kwargs)
        texts.append((tmp_path / name / "episodes.csv").read_text())
        monkeypatch.setattr(DrqnPolicy, "act", None)  # from here on, playing one by one would fail
    assert texts[0] == texts[1] == texts[2]
    # a task's episode does not depend on the tasks played beside it
    evaluate_search(store, tasks[::-1], [method], tmp_path / "reversed", budget=12)
    with open(tmp_path / "batched" / "episodes.csv") as fh:
        forward = [{k: v for k, v in r.items() if k != "task"} for r in csv.DictReader(fh)]
    with open(tmp_path / "reversed" / "episodes.csv") as fh:
        backward = [{k: v for k, v in r.items() if k != "task"} for r in csv.DictReader(fh)]
    assert backward[::-1] == forward
    # the episodes differ, so the comparisons have something to compare
    assert len({(r["reward"], r["first_in_view"], r["conf_10"]) for r in forward}) > 1


def test_the_agent_terminates_batched_as_one_by_one(store, tmp_path, monkeypatch):
    import avos.evaluation.runner as runner
    from avos.evaluation.agent import DrqnPolicy

    saved_agent(store, tmp_path / "run", previous_action=True)  # it sees the oracle's moves as its own
    tasks = some_tasks(store, per_scan=4)
    method = f"ours:{tmp_path / 'run'}"
    monkeypatch.setattr(runner, "AGENT_BATCH", 5)
    texts = []
    for name, kwargs in [("one_by_one", {"batched": False}), ("batched", {}), ("two_workers", {"workers": 2})]:
        evaluate_subtask("termination", store, tasks, [method], tmp_path / name, **kwargs)
        texts.append((tmp_path / name / "episodes.csv").read_text())
        monkeypatch.setattr(DrqnPolicy, "act", None)  # from here on, playing one by one would fail
    assert texts[0] == texts[1] == texts[2]
    with open(tmp_path / "batched" / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len({(r["declared"], r["oracle_steps"]) for r in rows}) > 1  # something to compare


def test_a_declare_margin_declares_where_declare_beats_the_other_actions_by_it(store, tmp_path):
    from avos.baselines import BaselinesConfig
    from avos.evaluation.agent import DrqnPolicy
    from avos.evaluation.methods import MethodFactory
    from avos.training import declare_bias

    model = saved_agent(store, tmp_path / "run", previous_action=True)
    tasks = some_tasks(store, per_scan=4)
    method = f"ours:{tmp_path / 'run'}"
    # the gap between declare's Q-value and the best other action's at each task's first pose
    policy = DrqnPolicy(tmp_path / "run", check_tasks(store, tasks))
    env = policy.batch_env(tasks, 125)
    obs = env.reset()
    layers, hidden = model.policy.q_net.lstm_state_shape
    zeros = torch.zeros(layers, len(tasks), hidden)
    with torch.no_grad():
        q = model.policy.step(model.policy.obs_to_tensor(obs)[0], (zeros, zeros), torch.ones(len(tasks)))[0].numpy()
    gap = q[:, 0] - q[:, 1:].max(axis=1)
    margin = float(np.median(gap))
    declared = {}
    for m in (-1e6, margin, 1e6):
        factory = MethodFactory(BaselinesConfig(declare_margin=m))
        for name, kwargs in (("batched", {}), ("one_by_one", {"batched": False})):
            evaluate_subtask("termination", store, tasks, [method], tmp_path / f"{m}-{name}", factory=factory, **kwargs)
        texts = [(tmp_path / f"{m}-{name}" / "episodes.csv").read_text() for name in ("batched", "one_by_one")]
        assert texts[0] == texts[1]
        with open(tmp_path / f"{m}-batched" / "episodes.csv") as fh:
            rows = list(csv.DictReader(fh))
        declared[m] = [r["declared"] == "True" and r["oracle_steps"] == "0" for r in rows]
    assert all(declared[-1e6]) and not any(declared[1e6])
    assert declared[margin] == list(gap > margin) and 0 < sum(declared[margin]) < len(tasks)
    # a PQN agent's Q-values are in its scaled reward units; the margin is in the env's
    model.reward_scale = 0.1
    assert declare_bias(model, 5.0)[0] == pytest.approx(-0.5) and not declare_bias(model, 5.0)[1:].any()
    assert declare_bias(model, 0.0) is None
