"""Property tests over random action sequences: rewards, episode ends and no leak across resets."""

import numpy as np
import pytest
from avos.dataset.instances import INSTANCE_IDS
from avos.env import SearchEnv, Task, load_tables
from avos.env.synthetic import write_synthetic_store
from avos.store import open_store
from hypothesis import given, settings
from hypothesis import strategies as st

SCANS = ["Home_001_1", "Home_002_1"]
ALLOWED_REWARDS = {-2.0, 10.0, -10.0, 0.0, -5.0, 50.0, -50.0}
# mostly moves (declare 1 in 61), so that episodes also run into the 125-action budget
ACTIONS = st.lists(st.sampled_from([0] + [1, 2, 3, 4, 5, 6] * 10), min_size=1, max_size=400)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    store = write_synthetic_store(tmp_path_factory.mktemp("props") / "store", {"train": SCANS}, side=3, dim=4)
    features = {scan: open_store(store).scan(scan) for scan in SCANS}
    return store, features, SearchEnv(load_tables(store))


def expected_step(f, image: int, action: int, row: int) -> tuple[float, int]:
    """SPEC §3 restated over the store's own arrays: the reward and the next image (no memory at all)."""
    was = bool(f.declarable[image, row])
    if action == 0:
        return (50.0 if was else -50.0), image
    target = int(f.moves[image, action - 1])
    if target < 0:
        return -5.0, image
    now = bool(f.declarable[target, row])
    if now and not was:
        return 10.0, target
    if was and not now:
        return -10.0, target
    return (0.0 if was else -2.0), target


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), actions=ACTIONS)
def test_every_reward_follows_the_rules_and_episodes_end_right(world, seed, actions):
    _, features, env = world
    obs, info = env.reset(seed=seed)
    steps = 0
    for action in actions:
        f = features[info["scan"]]
        row = INSTANCE_IDS[info["target"]] - 1
        reward, image = expected_step(f, f.image_index(info["image"]), action, row)
        obs, got, terminated, truncated, info = env.step(action)
        steps += 1
        assert got == reward and got in ALLOWED_REWARDS
        assert info["image"] == f.image_names[image] and info["step"] == steps
        assert env.observation_space.contains(obs)
        assert obs["objects"][:, 0].sum() == 1 and obs["objects"][row, 0] == 1
        assert np.array_equal(obs["allowed"] > 0, env.action_masks())
        assert terminated == (action == 0)
        assert truncated == (action != 0 and steps == 125)
        if terminated or truncated:
            assert info["is_success"] == (reward == 50.0)
            obs, info = env.reset()
            steps = 0
        else:
            assert "is_success" not in info


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), before=ACTIONS, after=ACTIONS, start=st.integers(0, 50))
def test_nothing_leaks_from_one_episode_into_the_next(world, seed, before, after, start):
    store, features, env = world
    f = features[SCANS[0]]
    target = next(name for name, i in INSTANCE_IDS.items() if f.declarable[:, i - 1].any())
    task = Task(SCANS[0], target, f.image_names[start % f.num_images])

    def episode(e):
        e.reset(options={"task": task})
        rewards = []
        for action in after:
            _, reward, terminated, truncated, _ = e.step(action)
            rewards.append(reward)
            if terminated or truncated:
                break
        return rewards

    env.reset(seed=seed)
    for action in before:  # any history, finished or not
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    assert episode(env) == episode(SearchEnv(load_tables(store)))
