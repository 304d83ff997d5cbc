"""Episode replay of sb3_drqn: storage, n-step returns, the three samplers, balance, masks."""

import numpy as np
import pytest
from gymnasium import spaces
from sb3_drqn.buffers import EpisodeReplayBuffer, n_step_targets

OBS_SPACE = spaces.Box(-1e6, 1e6, shape=(1,), dtype=np.float32)
ACTIONS = spaces.Discrete(2)
SUCCESS_MARK = 1000.0  # observations of successful episodes are offset by this, to tell them apart in batches


def fill(buffer, lengths, success=False, truncated=False, env=0):
    """Add episodes whose observation at step t is t (+ SUCCESS_MARK when successful), reward t + 1."""
    for length in lengths:
        offset = SUCCESS_MARK if success else 0.0
        for t in range(length):
            obs = np.zeros((buffer.n_envs, 1), np.float32)
            obs[env] = t + offset
            done = np.zeros(buffer.n_envs, bool)
            infos = [{} for _ in range(buffer.n_envs)]
            if t == length - 1:
                done[env] = True
                infos[env] = {
                    "terminal_observation": np.array([length + offset], np.float32),
                    "is_success": success,
                    "TimeLimit.truncated": truncated,
                }
            buffer.add(obs, np.full(buffer.n_envs, t % 2), np.full(buffer.n_envs, t + 1.0), done, infos)


def test_each_step_is_stored_once_with_the_final_observation():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=10)
    fill(buffer, [5])
    (episode,) = buffer.memories[0]
    assert episode.observations["obs"][:, 0].tolist() == [0, 1, 2, 3, 4, 5]
    assert episode.actions.tolist() == [0, 1, 0, 1, 0]
    assert episode.rewards.tolist() == [1, 2, 3, 4, 5]


def test_unfinished_episodes_of_several_envs_are_kept_apart():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, n_envs=2, capacity=10)
    fill(buffer, [3], env=1)
    assert buffer.sizes() == [1]
    assert len(buffer._steps[0]) == 3  # env 0 is still mid-episode
    assert buffer.memories[0][0].observations["obs"][:, 0].tolist() == [0, 1, 2, 3]


def test_n_step_targets_terminated_and_truncated():
    rewards = np.array([1.0, 2.0, 3.0], np.float32)
    returns, steps, discounts = n_step_targets(rewards, terminated=True, gamma=0.5, n_steps=2)
    assert returns.tolist() == [1 + 0.5 * 2, 2 + 0.5 * 3, 3]
    assert steps.tolist() == [2, 2, 1]
    assert discounts.tolist() == [0.25, 0.0, 0.0]  # the last two bootstrap from the terminal state
    _, _, discounts = n_step_targets(rewards, terminated=False, gamma=0.5, n_steps=2)
    assert discounts.tolist() == [
        0.25,
        0.25,
        0.5,
    ]  # a truncated episode bootstraps from its final observation


def test_capacity_drops_the_oldest_episodes():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=3)
    fill(buffer, [2, 3, 4, 5, 6])
    assert [e.length for e in buffer.memories[0]] == [4, 5, 6]


def test_ready_needs_min_episodes_in_every_memory():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=50, success_fraction=0.5, min_episodes=3)
    fill(buffer, [4] * 5, success=False)
    fill(buffer, [4] * 2, success=True)
    assert buffer.sizes() == [2, 5] and not buffer.ready()
    with pytest.raises(RuntimeError, match="needs 3 per memory"):
        buffer.sample(4)
    fill(buffer, [4], success=True)
    assert buffer.ready()


def test_tail_sampler_one_length_per_batch_ending_at_the_episode_end():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=50, seed=1)
    fill(buffer, [3, 10, 25, 40])
    seen_lengths = set()
    for _ in range(40):
        batch = buffer.sample(8, "tail", max_len=12)
        obs = batch.observations[..., 0].numpy()
        mask = batch.loss_mask.numpy()
        trained = mask.sum(axis=0)
        tail = int(trained.max())
        assert 1 <= tail <= 12
        seen_lengths.add(tail)
        for b in range(8):
            n = int(trained[b])
            # trained steps come first (zero state at the first one) and are the episode's last n steps
            assert mask[:n, b].all() and not mask[n:, b].any()
            final = obs[n, b]  # the observation after the last trained step is the final observation
            length = int(final)
            assert n == min(tail, length)
            assert obs[: n + 1, b].tolist() == list(range(length - n, length + 1))
    assert len(seen_lengths) > 5  # L varies between batches


def test_window_sampler_burn_in_is_not_trained_on():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=50, n_steps=3, seed=2)
    fill(buffer, [50])
    for _ in range(30):
        batch = buffer.sample(4, "window", max_len=10, burn_in=5)
        obs = batch.observations[..., 0].numpy()
        mask = batch.loss_mask.numpy()
        for b in range(4):
            first_trained = int(np.argmax(mask[:, b]))
            n_trained = int(mask[:, b].sum())
            start = int(obs[0, b])  # the first replayed step
            assert not mask[:first_trained, b].any()  # burn-in steps: replayed, not trained on
            assert 1 <= n_trained <= 10 and mask[first_trained : first_trained + n_trained, b].all()
            # burn-in is only shortened at the episode start; a window is only shortened at the episode's ends
            assert first_trained == min(5, start + first_trained)
            first_step = start + first_trained
            assert n_trained == 10 or first_step == 0 or first_step + n_trained == 50
        # each trained step bootstraps n = 3 steps later, inside the same sequence
        index = batch.bootstrap_index.numpy()
        rows, cols = np.nonzero(mask)
        assert np.all(obs[index[rows, cols], cols] == np.minimum(obs[rows, cols] + 3, 50))


def test_window_sampler_trains_on_every_step_equally_often():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=50, seed=5)
    fill(buffer, [3], success=True)  # marked apart: the short episode's steps are counted separately
    fill(buffer, [60])
    counts = np.zeros(63)
    for _ in range(500):
        batch = buffer.sample(16, "window", max_len=10, burn_in=4)
        obs = batch.observations[..., 0].numpy()[batch.loss_mask.numpy()]
        short = obs >= SUCCESS_MARK
        np.add.at(counts, (obs[short] - SUCCESS_MARK).astype(int), 1)
        np.add.at(counts, 3 + obs[~short].astype(int), 1)
    # 12 + 69 windows of 10 overlap the two episodes, each drawn with chance 1/81; every step lies in 10 of them
    expected = 500 * 16 * 10 / 81
    # the three steps of the short episode, the first and the last of the long one, and all between
    assert np.all(np.abs(counts / expected - 1) < 0.15), counts / expected


def test_episode_sampler_pads_whole_episodes():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=50, seed=3)
    fill(buffer, [4, 9])
    batch = buffer.sample(16, "episode")
    mask = batch.loss_mask.numpy()
    assert mask.shape == (10, 16)  # the longest episode: 9 steps and its final observation
    assert sorted(set(mask.sum(axis=0).tolist())) == [4, 9]
    assert not mask[-1].any()  # the final observation is never a trained step


def test_balanced_batches_hold_the_configured_fraction():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=50, success_fraction=0.25, seed=4)
    fill(buffer, [6] * 5, success=True)
    fill(buffer, [6] * 20, success=False)
    for _ in range(10):
        batch = buffer.sample(16, "episode")
        successful = batch.observations[0, :, 0].numpy() >= SUCCESS_MARK
        assert successful.sum() == 4


def test_unknown_sampler_is_refused():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS)
    fill(buffer, [3])
    with pytest.raises(ValueError, match="Unknown sampler 'bogus'"):
        buffer.sample(2, "bogus")


def test_stored_states_travel_with_their_steps_and_start_each_sequence():
    buffer = EpisodeReplayBuffer(OBS_SPACE, ACTIONS, capacity=10, lstm_state_shape=(2, 3), seed=0)
    with pytest.raises(ValueError, match="lstm_states must be given"):
        fill(buffer, [3])
    for length in (12, 7):  # the state given with step t is h = t, c = -t in every unit
        for t in range(length):
            done = np.array([t == length - 1])
            info = {"terminal_observation": np.array([length], np.float32)} if done[0] else {}
            state = (np.full((2, 1, 3), t, np.float32), np.full((2, 1, 3), -t, np.float32))
            buffer.add(np.array([[t]], np.float32), np.zeros(1), np.ones(1), done, [info], state)
    assert buffer.memories[0][0].lstm_states.shape == (12, 2, 2, 3)
    for sampler in ("window", "tail", "episode"):
        batch = buffer.sample(16, sampler, max_len=4, burn_in=2)
        h, c = batch.initial_states
        assert h.shape == c.shape == (2, 16, 3)
        first_obs = batch.observations[0, :, 0]  # the observation at step t is t
        assert (h == first_obs[None, :, None]).all() and (c == -first_obs[None, :, None]).all()
