import numpy as np
import pytest

from npst_robot.policies.replay_buffer import ReplayBuffer


def _fill(rb, episodes, length, base=10):
    for e in range(episodes):
        rb.start_episode(np.full((1, 1), e * base))
        for t in range(1, length + 1):
            rb.add(t % 3, float(t), np.full((1, 1), e * base + t), t == length)


def test_stacks_are_rebuilt_exactly_and_padded_at_episode_start():
    rb = ReplayBuffer(64, (1, 1), stack=4)
    _fill(rb, 20, 7)  # wraps the ring several times
    b = rb.sample(256, np.random.default_rng(0))
    obs, nxt = b.obs[:, :, 0, 0], b.next_obs[:, :, 0, 0]
    t = nxt[:, -1] % 10
    assert np.all(b.rewards == t) and np.all(b.terminal == (t == 7))
    assert np.all(obs[:, -1] + 1 == nxt[:, -1])           # consecutive frames
    assert np.all(obs // 10 == nxt[:, -1:] // 10)        # never mixes episodes
    for o, n in zip(obs, nxt):
        assert list(o[1:]) == list(n[:-1])
        first = n[-1] - n[-1] % 10
        expected = [max(n[-1] - m, first) for m in (3, 2, 1, 0)]
        assert list(n) == expected                          # padded with the episode's first frame
    assert rb.frames.nbytes == 64                           # one uint8 per stored frame, no stacks


def test_sequences_stay_in_one_episode_with_burn_in_mask():
    rb = ReplayBuffer(200, (1, 1), stack=1)
    _fill(rb, 10, 12, base=20)
    s = rb.sample_sequences(64, 5, 2, np.random.default_rng(1))
    f = s.frames[:, :, 0, 0, 0]
    for row, mask, acts, rews in zip(f, s.mask, s.actions, s.rewards):
        n = int((rews > 0).sum())
        vals = row[: n + 1]
        assert np.all(np.diff(vals) == 1)                   # consecutive frames
        assert np.all(rews[:n] == vals[1:] % 20)
        starts_episode = vals[0] % 20 == 0
        assert mask[:2].sum() == (min(n, 2) if starts_episode else 0)
        assert mask[n:].sum() == 0


def test_sampling_an_empty_buffer_fails_clearly():
    rb = ReplayBuffer(10, (1, 1))
    rb.start_episode(np.zeros((1, 1)))
    with pytest.raises(RuntimeError, match="not enough stored transitions"):
        rb.sample(4, np.random.default_rng(0))
