"""The agent inputs beyond the paper's (the target's row, the visited poses): by hand, and the same whether the
agent plays batched (training, validation, batched evaluation) or one episode at a time."""

import csv

import numpy as np
import pytest
import torch
from avos.env import EnvConfig, SearchVecEnv, Task, load_tables
from avos.env.inputs import TARGET_KEY, VISITED_KEY, VecAgentInputs, VisitCounts, target_row
from avos.evaluation.search import evaluate_search
from avos.training import train

from tests.test_training import PQN_TINY, store  # noqa: F401  (the training store fixture)

torch.set_num_threads(1)


def test_target_row_is_the_flagged_row():
    objects = np.zeros((2, 33, 5), np.float32)
    objects[0, 4] = [1, 0.1, 0.2, 0.3, 0.9]
    objects[1, 30] = [1, 0.5, 0.5, 0.1, 0.2]
    objects[1, 3] = [0, 0.7, 0.7, 0.7, 0.7]
    assert target_row(objects).tolist() == [objects[0, 4].tolist(), objects[1, 30].tolist()]
    assert target_row(objects[1]).tolist() == objects[1, 30].tolist()  # one observation alone


def test_visit_counts_by_hand():
    # four poses on a line: action 1 goes right, 2 goes left; declare (0) and the other moves stay
    next_pose = np.tile(np.arange(4)[:, None], (1, 7))
    next_pose[:3, 1] = [1, 2, 3]
    next_pose[1:, 2] = [0, 1, 2]
    visits = VisitCounts(next_pose.reshape(-1), 2)
    visits.visit(np.array([0, 3]))
    visits.visit(np.array([1, 3]))
    first = visits.features(np.array([1, 3]))
    # slot 0 at pose 1 (once): left (pose 0) visited, right (pose 2) not, the staying moves lead to itself
    np.testing.assert_allclose(first[0], [0, 1, 1, 1, 1, 1, 0.1])
    np.testing.assert_allclose(first[1], [1, 0, 1, 1, 1, 1, 0.2])  # slot 1 stayed at 3 twice: its left (2) unvisited
    visits.restart(np.array([0]))
    assert visits.features(np.array([1]), np.array([0])).tolist() == [[0, 0, 0, 0, 0, 0, 0]]


def test_the_wrapper_counts_each_episode_apart(store):  # noqa: F811
    env = SearchVecEnv(load_tables(store), 3, split="train", seed=0, step_info=True, config=EnvConfig(budget=20))
    wrapped = VecAgentInputs(env, target=True, visited=True)
    obs = wrapped.reset()
    assert np.allclose(obs[VISITED_KEY][:, 6], 0.1) and np.array_equal(obs[TARGET_KEY], target_row(obs["objects"]))
    rng, ended = np.random.default_rng(0), 0
    for _ in range(60):
        before = env.poses.copy()
        obs, _, dones, infos = wrapped.step(rng.integers(1, 7, size=3))
        for i in range(3):
            if dones[i]:
                ended += 1
                assert np.isclose(obs[VISITED_KEY][i, 6], 0.1)  # a new episode: its start seen once
                assert infos[i]["terminal_observation"][VISITED_KEY].shape == (7,)
            elif env.poses[i] == before[i]:  # stayed: seen once more
                assert obs[VISITED_KEY][i, 6] >= 0.19
    assert ended > 0


@pytest.mark.parametrize(
    "inputs", [["net.visited=true"], ["net.target_row=true", "net.visited=true", "net.auxiliary=true"]]
)
def test_an_agent_with_the_extra_inputs_plays_batched_as_one_by_one(store, tmp_path, inputs):  # noqa: F811
    run = tmp_path / "run"
    train("configs/pqn.yaml", store, run, PQN_TINY + inputs)
    env = SearchVecEnv(load_tables(store), 1, split="train")
    names = env.tables.flat_image_names
    tasks = [Task(env.tables.scans[int(env.tables.scan_of[i])], "red_cup", names[i]) for i in range(0, 60, 5)]
    texts = []
    for name, batched in [("one", False), ("batched", True)]:
        evaluate_search(store, tasks, [f"ours:{run}"], tmp_path / name, budget=20, batched=batched)
        texts.append((tmp_path / name / "episodes.csv").read_text())
    assert texts[0] == texts[1]  # with the auxiliary head: real labels batched, zeros one by one, the same play
    rows = list(csv.DictReader(open(tmp_path / "batched" / "episodes.csv")))
    assert len({(r["steps"], r["reward"], r["first_in_view"]) for r in rows}) > 1
    # a seed folder is an agent too, and seed_* names them all
    summary = evaluate_search(store, tasks, [f"ours:{run}/seed_*"], tmp_path / "seed", budget=20)
    assert list(summary.methods) == [f"ours:{run}/seed_0"]
    seed_rows = list(csv.DictReader(open(tmp_path / "seed" / "episodes.csv")))
    assert [r["steps"] for r in seed_rows] == [r["steps"] for r in rows]  # one seed: it is the kept one


def test_the_auxiliary_labels_by_hand_and_the_q_values_ignore_them(store, tmp_path):  # noqa: F811
    from avos.env.inputs import AUXILIARY_KEY, auxiliary_labels
    from sb3_drqn import PQN

    env = SearchVecEnv(load_tables(store), 4, split="train", seed=1)
    env.reset()
    t, poses, rows = env.tables, env.poses.copy(), env.target_rows.copy()
    labels = auxiliary_labels(t, poses, rows)
    flat = poses * 33 + rows
    assert labels[:, 0].tolist() == t.declarable[flat].astype(float).tolist()
    expected = [min(d if d >= 0 else 20, 20) / 20 for d in t.shortest[flat].tolist()]
    np.testing.assert_allclose(labels[:, 1], expected)
    run = tmp_path / "run"
    train("configs/pqn.yaml", store, run, PQN_TINY + ["net.auxiliary=true", "train.total_steps=1024"])
    model = PQN.load(run / "model.zip")
    assert AUXILIARY_KEY in model.observation_space.spaces and model.policy.q_net.auxiliary_head is not None
    # the labels are no input: the Q-values do not move when they change
    model.policy.set_training_mode(False)  # no input noise
    obs = {k: torch.as_tensor(np.asarray(v))[None, None] for k, v in model.observation_space.sample().items()}
    q1, _ = model.policy.q_net(obs)
    obs[AUXILIARY_KEY] = 1 - obs[AUXILIARY_KEY]
    q2, _ = model.policy.q_net(obs)
    assert torch.equal(q1, q2)


def test_drqn_refuses_the_auxiliary_head(store, tmp_path):  # noqa: F811
    from avos import AvosError

    with pytest.raises(AvosError, match="net.auxiliary: only PQN"):
        train("configs/ci.yaml", store, tmp_path / "run", ["train.total_steps=64", "net.auxiliary=true"])
