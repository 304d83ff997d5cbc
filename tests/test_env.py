"""SearchEnv on a hand-built store of a few images: every reward rule, episode ends, info, bad input."""

import warnings

import gymnasium
import numpy as np
import pytest
from avos import AvosError
from avos.dataset.instances import INSTANCE_IDS, NUM_INSTANCES
from avos.env import ENV_ID, EnvConfig, Rewards, SearchEnv, Task, load_tables
from avos.env.rules import reward_for, reward_table
from avos.store import write_scan_features, write_store_info
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

SCAN = "Home_001_1"
OTHER = "Home_002_1"
TARGET = "red_cup"  # a training object
ROW = INSTANCE_IDS[TARGET] - 1
DIM = 8
# Three positions P0, P1, P2 in a row; image 2p + h is position p facing +x (h = 0) or -x (h = 1).
# forward/backward move along the row; left/right never exist; the two rotations swap the heading.
NAMES = [f"00011000{i + 1:03d}0101.jpg" for i in range(6)]
DECLARABLE = (2, 4)  # P1 and P2 facing +x
IN_VIEW = (2, 4, 5)  # the cup is also in view from P2 facing -x, but its top box is wrong there


def line_moves() -> np.ndarray:
    moves = np.full((6, 6), -1, dtype=np.int32)
    for p in range(3):
        for h in range(2):
            i = 2 * p + h
            ahead = p + (1 if h == 0 else -1)
            behind = p - (1 if h == 0 else -1)
            moves[i, 0] = 2 * ahead + h if 0 <= ahead < 3 else -1
            moves[i, 1] = 2 * behind + h if 0 <= behind < 3 else -1
            moves[i, 4] = moves[i, 5] = 2 * p + (1 - h)
    return moves


def scan_arrays(declarable_images=DECLARABLE, in_view_images=IN_VIEW) -> dict:
    n = len(NAMES)
    objects = np.tile(np.array([-1, -1, -1, 0], np.float32), (n, NUM_INSTANCES, 1))
    top_boxes = np.full((n, NUM_INSTANCES, 4), -1, np.float32)
    crop_index = np.full((n, NUM_INSTANCES), -1, np.int32)
    for i in in_view_images:
        objects[i, ROW] = [0.5, 0.5, 0.1, 0.9]
        top_boxes[i, ROW] = [10 * i, 20, 10 * i + 50, 80]
        crop_index[i, ROW] = i
    declarable = np.zeros((n, NUM_INSTANCES), bool)
    declarable[list(declarable_images), ROW] = True
    in_view = np.zeros((n, NUM_INSTANCES), bool)
    in_view[list(in_view_images), ROW] = True
    in_view[0, INSTANCE_IDS["paper_plate"] - 1] = True  # present but never a training target
    in_view[1, INSTANCE_IDS["crystal_hot_sauce"] - 1] = True  # unfamiliar: not a training object
    return {
        "objects": objects,
        "top_boxes": top_boxes,
        "view": np.arange(n * DIM, dtype=np.float32).reshape(n, DIM) / 10,
        "crop_index": crop_index,
        "crops": -np.arange(n * DIM, dtype=np.float32).reshape(n, DIM) / 10 - 1,
        "declarable": declarable,
        "in_view": in_view,
        "moves": line_moves(),
        "positions": np.repeat(np.array([[0, 0], [0.5, 0], [1.0, 0]], np.float32), 2, axis=0),
        "headings": np.tile(np.array([0, np.pi], np.float32), 3),
    }


def make_store(root, info_extra=None, scan_settings=None):
    for scan in (SCAN, OTHER):
        settings = scan_settings or {"proposals": "gt", "embedding_model": "test"}
        names = NAMES if scan == SCAN else [n.replace("00011", "00021", 1) for n in NAMES]
        write_scan_features(root / scan, scan, names, scan_arrays(), settings)
    info = {
        "proposals": "gt",
        "embedding_model": "test",
        "splits": {"train": {SCAN: ""}, "test": {OTHER: "simple"}},
    }
    write_store_info(root, {**info, **(info_extra or {})})
    return root


@pytest.fixture
def store(tmp_path):
    return make_store(tmp_path / "store")


def run(env, start, actions, target=TARGET):
    """Rewards and the last step's (terminated, truncated, info) of ``actions`` from image ``start``."""
    env.reset(options={"task": Task(SCAN, target, NAMES[start])})
    rewards = []
    for a in actions:
        _, reward, terminated, truncated, info = env.step(a)
        rewards.append(reward)
    return rewards, terminated, truncated, info


def test_enter_stay_illegal_leave_and_correct_declaration(store):
    env = SearchEnv(load_tables(store))
    # 0 -fwd-> 2 (enter) -fwd-> 4 (stay) -fwd-> blocked (illegal while declarable) -rot-> 5 (leave) -rot-> 4
    rewards, terminated, truncated, info = run(env, 0, [1, 1, 1, 6, 5, 0])
    assert rewards == [10, 0, -5, -10, 10, 50]
    assert terminated and not truncated
    assert info["is_success"] and info["declarable"] and info["step"] == 6
    assert info["declared_box"].tolist() == [40, 20, 90, 80]


def test_plain_move_illegal_move_and_wrong_declaration(store):
    env = SearchEnv(load_tables(store))
    rewards, terminated, truncated, info = run(env, 1, [5, 3, 4, 2, 0])  # rotate, left, right, backward, declare
    assert rewards == [-2, -5, -5, -5, -50]
    assert terminated and not truncated and info["is_success"] is False
    assert info["image"] == NAMES[0]  # illegal moves stay put


def test_declaring_where_the_target_is_only_in_view_is_wrong(store):
    rewards, terminated, _, info = run(SearchEnv(load_tables(store)), 5, [0])
    assert rewards == [-50] and terminated and info["target_in_view"] and not info["is_success"]


def test_truncation_at_the_budget(store):
    env = SearchEnv(load_tables(store))
    env.reset(options={"task": Task(SCAN, TARGET, NAMES[0])})
    for step in range(1, 126):
        _, reward, terminated, truncated, info = env.step(6)  # rotate in place between images 0 and 1
        assert reward == -2 and not terminated
        assert truncated == (step == 125)
        assert ("is_success" in info) == (step == 125)
    assert info["is_success"] is False and info["step"] == 125
    with pytest.raises(RuntimeError, match="reset"):
        env.step(6)


def test_budget_and_rewards_come_from_the_config(store):
    config = EnvConfig(budget=2, rewards=Rewards(step=-1.0, enter=3.0))
    rewards, terminated, truncated, _ = run(SearchEnv(load_tables(store), config=config), 1, [5, 1])
    assert rewards == [-1, 3] and truncated and not terminated


def test_reward_table_matches_the_rules():
    rewards = Rewards()
    table = reward_table(rewards)
    values = {float(v) for v in table}
    assert values == {-2.0, 10.0, -10.0, 0.0, -5.0, 50.0, -50.0}
    assert reward_for(False, False, True, True, rewards) == -5  # illegal overrides stay
    assert reward_for(True, True, True, True, rewards) == 50


def test_observation_and_info(store):
    env = SearchEnv(load_tables(store))
    obs, info = env.reset(options={"task": Task(SCAN, TARGET, NAMES[2])})
    assert obs["objects"].dtype == np.float32 and obs["objects"].shape == (NUM_INSTANCES, 5)
    assert obs["objects"][:, 0].tolist() == [1.0 if r == ROW else 0.0 for r in range(NUM_INSTANCES)]
    assert obs["objects"][ROW, 1:].tolist() == pytest.approx([0.5, 0.5, 0.1, 0.9])
    assert obs["objects"][0, 1:].tolist() == [-1, -1, -1, 0]
    assert obs["view"] == pytest.approx(np.arange(2 * DIM, 3 * DIM) / 10, abs=1e-2)
    assert obs["crop"] == pytest.approx(-np.arange(2 * DIM, 3 * DIM) / 10 - 1, abs=1e-2)
    assert obs["allowed"].tolist() == [1, 1, 1, 0, 0, 1, 1]
    assert env.action_masks().tolist() == [True, True, True, False, False, True, True]
    assert info == {
        "scan": SCAN,
        "target": TARGET,
        "image": NAMES[2],
        "step": 0,
        "declarable": True,
        "target_in_view": True,
        "shortest_path": 1,
    }
    obs, *_ = env.step(5)  # to image 3: the cup has no box there
    assert not obs["crop"].any() and obs["allowed"].tolist() == [1, 1, 1, 0, 0, 1, 1]
    obs, info = env.reset(options={"task": Task(SCAN, TARGET, NAMES[4])})
    assert obs["allowed"].tolist() == [1, 0, 1, 0, 0, 1, 1]


@pytest.mark.parametrize(("start", "expected"), [(0, 2), (1, 3), (2, 1), (3, 2), (5, 2)])
def test_shortest_path_counts_moves_and_the_declaration(store, start, expected):
    _, info = SearchEnv(load_tables(store)).reset(options={"task": Task(SCAN, TARGET, NAMES[start])})
    assert info["shortest_path"] == expected


def test_shortest_path_is_minus_one_without_a_declarable_pose(tmp_path):
    root = tmp_path / "s"
    write_scan_features(root / SCAN, SCAN, NAMES, scan_arrays(declarable_images=()), {"proposals": "gt"})
    write_store_info(root, {"proposals": "gt", "splits": {"train": {SCAN: ""}}})
    _, info = SearchEnv(load_tables(root)).reset(seed=0)
    assert info["shortest_path"] == -1


def test_the_visibility_flag_does_not_leak_from_the_previous_episode(store):
    env = SearchEnv(load_tables(store))
    run(env, 0, [1, 1])  # ends the steps in a declarable pose, episode not finished
    rewards, *_ = run(env, 0, [1])  # a fresh start outside: entering must pay +10 again
    assert rewards == [10]
    rewards, *_ = run(env, 2, [1])  # starting declarable: moving on to another declarable pose is "stay"
    assert rewards == [0]


def test_training_draws_use_the_split_and_training_objects_present(store):
    env = SearchEnv(load_tables(store))
    seen = set()
    for seed in range(40):
        _, info = env.reset(seed=seed)
        seen.add((info["scan"], info["target"], info["image"]))
    assert {s for s, _, _ in seen} == {SCAN}  # the test scan is never drawn in training
    assert {t for _, t, _ in seen} == {TARGET}  # paper_plate and crystal_hot_sauce are never targets
    assert {i for _, _, i in seen} == set(NAMES)
    first = env.reset(seed=7)
    again = env.reset(seed=7)
    assert first[1] == again[1]


def test_task_list_runs_in_order_and_restarts_on_seed(store):
    tasks = [
        Task(SCAN, TARGET, NAMES[0]),
        Task(OTHER, TARGET, "000210000030101"),
        Task(SCAN, TARGET, NAMES[5]),
    ]
    env = SearchEnv(load_tables(store), tasks=tasks)
    images = [env.reset()[1]["image"] for _ in range(4)]
    assert images == [NAMES[0], "000210000030101.jpg", NAMES[5], NAMES[0]]
    assert env.reset(seed=1)[1]["image"] == NAMES[0]
    assert env.reset(seed=1)[1]["scan"] == SCAN


def test_gymnasium_and_sb3_checkers_pass(store):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3 only suggests flattening the 33 × 5 matrix
        gym_check_env(SearchEnv(load_tables(store)))
        gym_check_env(gymnasium.make(ENV_ID, tables=load_tables(store), render_mode="rgb_array").unwrapped)
        sb3_check_env(SearchEnv(load_tables(store)))


def test_float16_embeddings_pass_the_checkers(store):
    env = SearchEnv(load_tables(store), config=EnvConfig(embedding_dtype="float16"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs["view"].dtype == obs["crop"].dtype == np.float16 and obs["objects"].dtype == np.float32


def test_registered_id_makes_the_env(store):
    env = gymnasium.make(ENV_ID, tables=load_tables(store), split="train")
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["scan"] == SCAN


def test_render_without_world_draws_a_plain_panel(store):
    env = SearchEnv(load_tables(store), render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.step(1)
    assert not np.array_equal(env.render(), frame)  # the pose moved on the map
    with pytest.warns(UserWarning, match="render_mode"):
        assert SearchEnv(load_tables(store)).render() is None


@pytest.mark.parametrize("action", [-1, 7, 2.5, "1", np.array([1, 2])])
def test_actions_outside_the_space_are_refused(store, action):
    env = SearchEnv(load_tables(store))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_integer_like_actions_are_accepted(store):
    env = SearchEnv(load_tables(store))
    env.reset(options={"task": Task(SCAN, TARGET, NAMES[0])})
    for action in (np.int64(1), np.array(1), np.array([1])):
        env.step(action)


def test_store_built_with_other_proposals_is_refused(store):
    with pytest.raises(AvosError, match="proposals='gt'.*expects 'rpn'"):
        SearchEnv(load_tables(store), config=EnvConfig(proposals="rpn"))
    with pytest.raises(AvosError, match="embedding_model"):
        SearchEnv(load_tables(store), config=EnvConfig(embedding_model="inception_v3"))
    SearchEnv(load_tables(store), config=EnvConfig(proposals="gt", embedding_model="test"))


def test_scan_manifest_that_disagrees_with_the_store_is_refused(tmp_path):
    root = make_store(tmp_path / "s", scan_settings={"proposals": "rpn"})
    with pytest.raises(AvosError, match="manifest.json.*proposals"):
        SearchEnv(load_tables(root))


def test_missing_scan_and_unknown_split_are_refused(store):
    with pytest.raises(AvosError, match="no split 'val'"):
        SearchEnv(load_tables(store), split="val")
    write_store_info(store, {"proposals": "gt", "splits": {"train": {SCAN: "", "Home_009_1": ""}}})
    with pytest.raises(AvosError, match="Home_009_1"):
        SearchEnv(load_tables(store))


def test_an_env_over_tables_without_its_scans_says_how_to_load_them(store):
    tables = load_tables(store, [OTHER])  # the test scan only
    with pytest.raises(AvosError, match=f"scan '{SCAN}' is not loaded .*load_tables"):
        SearchEnv(tables, split="train")
    with pytest.raises(AvosError, match="built with proposals='gt' but the environment expects 'rpn'"):
        SearchEnv(tables, split="test", config=EnvConfig(proposals="rpn"))  # the tables' store is checked too


@pytest.mark.parametrize(
    ("task", "message"),
    [
        (Task(SCAN, "red_mug", NAMES[0]), "task 0 .*unknown object 'red_mug'"),
        (Task(SCAN, TARGET, "000110000990101.jpg"), "task 0 .*no image '000110000990101.jpg'"),
        (Task("Home_003_1", TARGET, NAMES[0]), "no features for scan 'Home_003_1'"),
    ],
)
def test_bad_tasks_are_refused_naming_them(store, task, message):
    with pytest.raises(AvosError, match=message):
        SearchEnv(load_tables(store, [task.scan]), tasks=[task])


def test_a_scan_built_with_another_embedding_model_is_refused(tmp_path):
    root = make_store(tmp_path / "s")
    write_scan_features(root / SCAN, SCAN, NAMES, scan_arrays(), {"proposals": "gt", "embedding_model": "other"})
    SearchEnv(load_tables(root))  # nothing expected: any model
    with pytest.raises(AvosError, match=f"{SCAN}/manifest.json.*embedding_model='other', not 'test'"):
        load_tables(root, config=EnvConfig(embedding_model="test"))


def test_embedding_model_is_also_found_in_store_json_settings(tmp_path):
    root = make_store(tmp_path / "s")
    info = {"proposals": "gt", "settings": {"embedding_model": "test"}, "splits": {"train": {SCAN: ""}}}
    write_store_info(root, info)
    SearchEnv(load_tables(root), config=EnvConfig(embedding_model="test"))
    with pytest.raises(AvosError, match="store.json.*embedding_model='test'"):
        SearchEnv(load_tables(root), config=EnvConfig(embedding_model="other"))


def test_pointers_outside_the_scan_are_refused(tmp_path):
    for name, bad in (("moves", 6), ("crop_index", 6)):
        arrays = scan_arrays()
        arrays[name][0, 0] = bad
        root = tmp_path / name
        write_scan_features(root / SCAN, SCAN, NAMES, arrays, {"proposals": "gt"})
        write_store_info(root, {"proposals": "gt", "splits": {"train": {SCAN: ""}}})
        with pytest.raises(AvosError, match=f"{name}.npy points"):
            SearchEnv(load_tables(root))
