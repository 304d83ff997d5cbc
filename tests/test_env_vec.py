"""SearchVecEnv: the same trajectories as seeded SearchEnvs, SB3's VecEnv interface, observation buffers."""

import numpy as np
import pytest
import torch
from avos.env import EnvConfig, SearchEnv, SearchVecEnv, Task, load_tables
from avos.env.synthetic import write_synthetic_store
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

TRAIN = ["Home_001_1", "Home_002_1", "Home_003_1"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    torch.set_num_threads(1)
    return write_synthetic_store(
        tmp_path_factory.mktemp("vec") / "store", {"train": TRAIN, "test": ["Home_004_1"]}, side=3, dim=8
    )


def assert_same_value(a, b, where):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same_value(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == np.asarray(b).dtype and np.array_equal(a, b), where
    else:
        assert a == b and type(a) is type(b), (where, a, b)


def compare(venv, reference, steps, seed, all_infos):
    rng = np.random.default_rng(seed)
    assert_same_value(venv.reset(), reference.reset(), "reset")
    assert_same_value(venv.reset_infos, reference.reset_infos, "reset_infos")
    episodes = 0
    for step in range(steps):
        # mostly moves, so that some episodes also reach the budget
        actions = np.where(rng.random(venv.num_envs) < 0.03, 0, rng.integers(1, 7, venv.num_envs))
        obs, rewards, dones, infos = venv.step(actions)
        ref_obs, ref_rewards, ref_dones, ref_infos = reference.step(actions)
        assert_same_value(obs, ref_obs, f"obs at step {step}")
        assert rewards.dtype == np.float32 and np.array_equal(rewards, ref_rewards), step
        assert np.array_equal(dones, ref_dones), step
        for i, (info, ref_info) in enumerate(zip(infos, ref_infos, strict=True)):
            if all_infos or dones[i]:
                assert_same_value(info, ref_info, f"info {i} at step {step}")
            else:
                assert info == {}
        episodes += int(dones.sum())
    return episodes


@pytest.mark.parametrize("step_info", [True, False])
def test_training_draws_equal_seeded_search_envs(store, step_info):
    n, seed = 4, 11
    venv = SearchVecEnv(load_tables(store), n, seed=seed, step_info=step_info)
    reference = DummyVecEnv([lambda: SearchEnv(load_tables(store))] * n)
    reference.seed(seed)
    episodes = compare(venv, reference, 400, seed, all_infos=step_info)
    assert episodes > 20


def test_float16_embeddings_are_equal_too(store):
    config = EnvConfig(embedding_dtype="float16")
    venv = SearchVecEnv(load_tables(store), 3, seed=8, config=config)
    reference = DummyVecEnv([lambda: SearchEnv(load_tables(store), config=config)] * 3)
    reference.seed(8)
    compare(venv, reference, 100, 2, all_infos=False)
    assert venv.reset()["view"].dtype == np.float16 and venv.observation_space["crop"].dtype == np.float16


def test_budget_endings_are_equal_too(store):
    config = EnvConfig(budget=9)
    venv = SearchVecEnv(load_tables(store), 3, seed=5, config=config, step_info=True)
    reference = DummyVecEnv([lambda: SearchEnv(load_tables(store), config=config)] * 3)
    reference.seed(5)
    compare(venv, reference, 60, 0, all_infos=True)


def test_task_lists_are_dealt_round_robin(store):
    tasks = [Task(TRAIN[k % 3], "red_cup", f"0{k % 3 + 1:03d}1{5 * k + 1:06d}0101.jpg") for k in range(7)]
    n = 3
    venv = SearchVecEnv(load_tables(store), n, tasks=tasks, step_info=True)
    reference = DummyVecEnv([lambda i=i: SearchEnv(load_tables(store), tasks=tasks[i::n]) for i in range(n)])
    compare(venv, reference, 100, 1, all_infos=True)


def test_seed_after_construction_and_reseeding_repeat_the_run(store):
    venv = SearchVecEnv(load_tables(store), 5)
    venv.seed(3)
    first = venv.reset()["objects"].copy()
    first_infos = [dict(i) for i in venv.reset_infos]
    venv.seed(3)
    assert np.array_equal(venv.reset()["objects"], first) and venv.reset_infos == first_infos
    seeded = SearchVecEnv(load_tables(store), 5, seed=3)
    seeded.reset()
    assert seeded.reset_infos == first_infos


def test_observations_stay_valid_for_one_more_step(store):
    venv = SearchVecEnv(load_tables(store), 6, seed=0)
    obs = venv.reset()
    kept = {k: v.copy() for k, v in obs.items()}
    next_obs, *_ = venv.step(np.full(6, 6))
    assert all(np.array_equal(obs[k], kept[k]) for k in kept)  # still intact after the next step
    assert next_obs["view"] is not obs["view"]
    fresh = SearchVecEnv(load_tables(store), 6, seed=0, copy_obs=True)
    a = fresh.reset()
    b, *_ = fresh.step(np.full(6, 6))
    c, *_ = fresh.step(np.full(6, 6))
    assert a["view"] is not c["view"] and b["view"] is not c["view"]


def test_action_masks_for_maskable_algorithms(store):
    from sb3_contrib.common.maskable.utils import get_action_masks

    venv = SearchVecEnv(load_tables(store), 4, seed=2)
    venv.reset()
    masks = get_action_masks(venv)
    assert masks.shape == (4, 7) and masks.dtype == bool and masks[:, 0].all() and masks[:, 5:].all()
    obs = venv.reset()
    assert np.array_equal(venv.action_masks(), obs["allowed"] > 0)
    with pytest.raises(AttributeError, match="action_masks"):
        venv.env_method("render")


@pytest.mark.parametrize(
    "actions", [np.array([0, 7, 1, 1]), np.array([-1, 0, 0, 0]), np.zeros(3, int), np.full(4, 1.0)]
)
def test_bad_actions_are_refused(store, actions):
    venv = SearchVecEnv(load_tables(store), 4, seed=0)
    venv.reset()
    with pytest.raises(ValueError, match="action"):
        venv.step(actions)


def test_loaded_tables_are_shared_between_envs(store):
    tables = load_tables(store)
    assert tables.scans == [*TRAIN, "Home_004_1"]
    envs = [SearchEnv(tables), SearchVecEnv(tables, 2, seed=0), SearchEnv(tables, split="test")]
    assert all(env.tables is tables for env in envs)
    assert envs[2].reset(seed=0)[1]["scan"] == "Home_004_1"


def test_sb3_algorithms_run_on_it(store):
    from stable_baselines3 import PPO

    venv = VecMonitor(SearchVecEnv(load_tables(store), 4, seed=0))
    model = PPO("MultiInputPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    assert model.num_timesteps == 64
    assert venv.get_attr("render_mode") == [None] * 4
