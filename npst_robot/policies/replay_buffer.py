"""A compact replay buffer: single uint8 frames in a ring, stacks rebuilt on sampling.

Each slot holds one frame and the transition that led to it (action, reward,
terminal), plus the frame's position in its episode (0 = the frame after
reset). A stack of k frames for slot i is frames[i - min(m, pos_i)] for
m = k-1..0, so no stack is stored twice and the first frames of an episode
are padded with its first frame, exactly as the acting-time stack is. DRQN
samples windows of consecutive transitions of one episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Batch:
    obs: np.ndarray        # (B, k, H, W) uint8
    actions: np.ndarray    # (B,) int64
    rewards: np.ndarray    # (B,) float32
    next_obs: np.ndarray   # (B, k, H, W) uint8
    terminal: np.ndarray   # (B,) float32


@dataclass
class SequenceBatch:
    frames: np.ndarray     # (B, L+1, 1, H, W) uint8, left-aligned, zero-padded
    actions: np.ndarray    # (B, L) int64
    rewards: np.ndarray    # (B, L) float32
    terminal: np.ndarray   # (B, L) float32
    mask: np.ndarray       # (B, L) float32: 1 where the step is trained on
    lengths: np.ndarray | None = None
    """(B,) int64: transitions in each window, so frames 0..n are real and the rest padding
    (None: treat every frame as real)."""


class ReplayBuffer:
    def __init__(self, capacity: int, frame_shape: tuple[int, int], stack: int = 4):
        if capacity < 2 or stack < 1:
            raise ValueError(f"replay capacity must be >= 2 and stack >= 1, got {capacity}, {stack}")
        self.capacity, self.stack = int(capacity), int(stack)
        self.frames = np.zeros((capacity, *frame_shape), dtype=np.uint8)
        self.pos = np.zeros(capacity, dtype=np.int64)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminal = np.zeros(capacity, dtype=np.float32)
        self.head = 0
        self.size = 0
        self._episode_pos = -1

    @property
    def n_transitions(self) -> int:
        return int(np.count_nonzero(self.pos[: self.size] > 0)) if self.size < self.capacity else \
            int(np.count_nonzero(self.pos > 0))

    def _write(self, frame, pos, action=0, reward=0.0, terminal=False) -> None:
        h = self.head
        self.frames[h] = frame
        self.pos[h], self.actions[h], self.rewards[h], self.terminal[h] = pos, action, reward, terminal
        self.head = (h + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def start_episode(self, first_frame: np.ndarray) -> None:
        self._episode_pos = 0
        self._write(first_frame, 0)

    def add(self, action: int, reward: float, next_frame: np.ndarray, terminal: bool) -> None:
        if self._episode_pos < 0:
            raise RuntimeError("ReplayBuffer: start_episode() before add()")
        self._episode_pos += 1
        self._write(next_frame, self._episode_pos, action, reward, terminal)

    def _slot_of_age(self, age: np.ndarray) -> np.ndarray:
        return (self.head - 1 - age) % self.capacity

    def _stacks(self, slots: np.ndarray) -> np.ndarray:
        back = np.arange(self.stack - 1, -1, -1)
        offsets = np.minimum(back[None, :], self.pos[slots][:, None])
        return self.frames[(slots[:, None] - offsets) % self.capacity]

    def _sample_slots(self, batch: int, rng: np.random.Generator, reach) -> np.ndarray:
        """Slots j (with a transition) whose frames back to j - reach(pos_j) are still stored."""
        chosen = []
        need = batch
        for _ in range(100):
            age = rng.integers(0, self.size, size=2 * need + 8)
            j = self._slot_of_age(age)
            p = self.pos[j]
            ok = (p >= 1) & (age + reach(p) < self.size)
            chosen.append(j[ok][:need])
            need -= len(chosen[-1])
            if need <= 0:
                return np.concatenate(chosen)
        raise RuntimeError("ReplayBuffer: not enough stored transitions to sample from")

    def sample(self, batch: int, rng: np.random.Generator) -> Batch:
        j = self._sample_slots(batch, rng, lambda p: np.minimum(p, self.stack))
        prev = (j - 1) % self.capacity
        return Batch(self._stacks(prev), self.actions[j], self.rewards[j], self._stacks(j), self.terminal[j])

    def sample_sequences(self, batch: int, length: int, burn_in: int, rng: np.random.Generator) -> SequenceBatch:
        """Windows of up to ``length`` transitions ending at a random transition.

        A window that starts at its episode's first frame starts from the
        LSTM's zero state exactly as acting does, so every step is trained on;
        otherwise the first ``burn_in`` steps only warm up the hidden state.
        """
        j = self._sample_slots(batch, rng, lambda p: np.minimum(p, length))
        n = np.minimum(self.pos[j], length)                  # transitions in each window
        start = j - n                                        # first frame slot
        steps = np.arange(length + 1)
        frame_slots = (start[:, None] + np.minimum(steps[None, :], n[:, None])) % self.capacity
        frames = self.frames[frame_slots][:, :, None]
        valid = steps[None, :length] < n[:, None]
        frames[~np.concatenate([np.ones((len(j), 1), bool), valid], 1)] = 0
        trans_slots = (frame_slots[:, 1:]) % self.capacity
        mask = valid.astype(np.float32)
        from_start = self.pos[start % self.capacity] == 0
        mask[~from_start, :burn_in] = 0.0
        return SequenceBatch(frames, np.where(valid, self.actions[trans_slots], 0),
                             np.where(valid, self.rewards[trans_slots], 0).astype(np.float32),
                             np.where(valid, self.terminal[trans_slots], 0).astype(np.float32), mask, n)
