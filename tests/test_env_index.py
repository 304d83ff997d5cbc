"""Index observations (``observation="index"``): they expand to the full ones step for step, in SearchVecEnv and
SearchEnv; the store-wide lookup tables on disk; and a DRQN that gathers the rows itself."""

import numpy as np
import pytest
import torch
from avos import AvosError
from avos.env import EnvConfig, SearchEnv, SearchVecEnv, Task, load_tables
from avos.env.lookup import LOOKUP_DIR, expand_observation
from avos.env.synthetic import synthetic_tables, write_synthetic_store

TRAIN = ["Home_001_1", "Home_002_1", "Home_003_1"]
TEST = ["Home_004_1"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    torch.set_num_threads(1)
    return write_synthetic_store(tmp_path_factory.mktemp("index") / "store", {"train": TRAIN, "test": TEST}, 3, 8)


def assert_equal(a, b, where):
    assert a.keys() == b.keys(), where
    for key in a:
        assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key]), f"{where}: {key}"


def run_both(make, steps=150, seed=0, dtype="float32"):
    """Step a full and an index env with the same actions; every observation must expand to the full one."""
    full, index = make("full"), make("index")
    tables = index.lookup.arrays()
    assert_equal(expand_observation(index.reset(), tables, dtype), full.reset(), "reset")
    rng = np.random.default_rng(seed)
    ended = 0
    for step in range(steps):
        actions = rng.integers(0, 7, full.num_envs)
        obs, rewards, dones, infos = full.step(actions)
        i_obs, i_rewards, i_dones, i_infos = index.step(actions)
        assert index.observation_space["view"].contains(i_obs["view"][0])
        assert_equal(expand_observation(i_obs, tables, dtype), obs, f"step {step}")
        assert np.array_equal(rewards, i_rewards) and np.array_equal(dones, i_dones), step
        for info, i_info in zip(infos, i_infos, strict=True):
            assert info.keys() == i_info.keys()
            if "terminal_observation" in info:
                terminal = expand_observation(i_info["terminal_observation"], tables, dtype)
                assert_equal(terminal, info["terminal_observation"], f"terminal at step {step}")
                ended += 1
    assert ended > 20
    return index


@pytest.mark.parametrize("dtype", ["float32", "float16"])
def test_training_draws_expand_to_the_full_observations(store, dtype):
    config = EnvConfig(embedding_dtype=dtype)
    tables = load_tables(store)
    index = run_both(lambda mode: SearchVecEnv(tables, 5, seed=4, config=config, observation=mode), dtype=dtype)
    assert index.observation_space["crop"].dtype == np.int64 and index.lookup.paths is not None


def test_tasks_on_other_scans_index_the_same_store_wide_tables(store):
    # scans loaded out of name order, among them a test scan that the training env never loads
    tables = load_tables(store)
    scans = ("Home_004_1", "Home_003_1", "Home_001_1")
    tasks = [Task(s, "red_cup", tables.image_names[tables.scan_index(s)][7 * k]) for k in range(3) for s in scans]
    loaded = load_tables(store, list(scans))
    index = run_both(lambda mode: SearchVecEnv(loaded, 4, tasks=tasks, observation=mode, step_info=True))
    assert index.tables.scans == list(scans)
    train = SearchVecEnv(load_tables(store), 2, seed=0, observation="index")
    assert index.lookup.paths == train.lookup.paths
    assert index.observation_space == train.observation_space  # one model runs on both
    assert len(index.lookup.view) == tables.num_images and len(index.lookup.crop) == len(tables.crops)


def test_in_memory_tables_index_their_own_rows():
    tables = synthetic_tables(2, 3, 8)
    index = run_both(lambda mode: SearchVecEnv(tables, 6, seed=1, observation=mode))
    assert index.lookup.paths is None and index.lookup.view is tables.view


def test_the_store_tables_are_written_once_and_rebuilt_when_features_change(tmp_path):
    store = write_synthetic_store(tmp_path / "store", {"train": TRAIN[:2], "test": TEST}, 3, 8)
    first = SearchVecEnv(load_tables(store), 2, seed=0, observation="index").lookup
    views = [np.load(store / scan / "view.npy") for scan in (*TRAIN[:2], *TEST)]
    old = np.concatenate(views)
    assert np.array_equal(np.load(first.paths["view"]), old)
    crops = np.load(first.paths["crop"])
    assert not crops[0].any() and len(crops) == 1 + sum(len(np.load(store / s / "crops.npy")) for s in TRAIN[:2] + TEST)
    written = first.paths["view"].stat().st_mtime_ns
    again = SearchVecEnv(load_tables(store), 2, seed=0, observation="index").lookup
    assert again.paths["view"].stat().st_mtime_ns == written
    write_synthetic_store(store, {"train": TRAIN[:2], "test": TEST}, 3, 8, seed=1)  # cache-features again
    rebuilt = SearchVecEnv(load_tables(store), 2, seed=0, observation="index").lookup
    views = [np.load(store / scan / "view.npy") for scan in (*TRAIN[:2], *TEST)]
    assert np.array_equal(np.load(rebuilt.paths["view"]), np.concatenate(views))
    assert not np.array_equal(np.load(rebuilt.paths["view"]), old)
    assert sorted(p.name for p in (store / LOOKUP_DIR).iterdir()) == ["crops.npy", "lookup.json", "view.npy"]
    loaded = load_tables(store)
    write_synthetic_store(store, {"train": TRAIN[:2], "test": TEST}, 3, 8, seed=2)  # rebuilt after loading
    with pytest.raises(AvosError, match="changed since the env loaded them"):
        SearchVecEnv(loaded, 2, seed=0, observation="index")


def test_search_env_index_observations_expand_to_its_full_ones(store):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    full, index = SearchEnv(load_tables(store)), SearchEnv(load_tables(store), observation="index")
    check_env(SearchEnv(load_tables(store), observation="index"), skip_render_check=True)
    sb3_check_env(SearchEnv(load_tables(store), observation="index"))
    tables = index.lookup.arrays()
    assert index.observation_space == SearchVecEnv(load_tables(store), 1, observation="index").observation_space
    rng = np.random.default_rng(2)
    for episode in range(30):
        (obs, info), (i_obs, i_info) = full.reset(seed=episode), index.reset(seed=episode)
        done = False
        while not done:
            assert info == i_info and index.observation_space.contains(i_obs)
            assert_equal(expand_observation(i_obs, tables), obs, f"episode {episode}")
            action = int(rng.integers(7))
            obs, reward, terminated, truncated, info = full.step(action)
            i_obs, i_reward, *_, i_info = index.step(action)
            assert reward == i_reward
            done = terminated or truncated


@pytest.mark.parametrize("env", [SearchEnv, lambda tables, **kw: SearchVecEnv(tables, 2, **kw)])
def test_an_unknown_observation_mode_is_refused(store, env):
    with pytest.raises(ValueError, match="'full' or 'index'"):
        env(load_tables(store), observation="rows")


def test_drqn_gathers_the_rows_of_the_store_tables_itself(store):
    from sb3_drqn import DRQN
    from sb3_drqn.policies import RecurrentDuelingQNetwork

    venv = SearchVecEnv(load_tables(store), 4, seed=0, observation="index")
    arch = dict(branches={"view": [8], "crop": [8]}, pre_lstm=[16], lstm_hidden=16, value=[16], advantage=[16])
    lookup = {key: str(path) for key, path in venv.lookup.paths.items()}
    kwargs = dict(net_arch=arch, advantage_extra_key="allowed", lookup_tables=lookup)
    model = DRQN("MultiInputLstmPolicy", venv, policy_kwargs=kwargs, min_episodes=4, batch_size=4, max_len=8,
                 train_freq=8, seed=0, device="cpu")  # fmt: skip
    model.learn(200)
    assert model._n_updates > 0
    full_env = SearchVecEnv(load_tables(store), 4, seed=0)
    full_net = RecurrentDuelingQNetwork(full_env.observation_space, 7, arch, advantage_extra_key="allowed")
    full_net.load_state_dict(model.policy.q_net.state_dict())
    venv.seed(5)
    full_env.seed(5)
    index_obs, full_obs = venv.reset(), full_env.reset()
    with torch.no_grad():
        q_index, _ = model.policy.q_net({k: torch.as_tensor(v)[None] for k, v in index_obs.items()})
        q_full, _ = full_net({k: torch.as_tensor(v)[None] for k, v in full_obs.items()})
    torch.testing.assert_close(q_index, q_full)
