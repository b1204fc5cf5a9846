"""Acting with a Q-network: frame encoding, stacking, greedy actions, episodes.

The same encoding is used for acting, for the replay buffer and for NPST, so a
network sees identical inputs everywhere: frames are stored as uint8 codes
(catch: the 0/255 pixels; grid: 10 x the canvas value, 0/3/6/10) and decoded
to floats in [0, 1] for the network.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import torch

from npst_robot.envs import make_env
from npst_robot.policies.qnets import default_frames


@dataclass(frozen=True)
class FrameCodec:
    scale: float

    def encode(self, obs: np.ndarray) -> np.ndarray:
        if self.scale == 255.0:
            return np.asarray(obs, dtype=np.uint8)
        return np.rint(np.asarray(obs) * self.scale).astype(np.uint8)

    def decode(self, frames) -> torch.Tensor:
        t = torch.as_tensor(np.asarray(frames))
        return t.to(torch.float32) / self.scale


CODECS = {"catch": FrameCodec(255.0), "grid": FrameCodec(10.0)}


def check_epsilon(epsilon) -> None:
    """ValueError naming ``epsilon`` unless it is a number in [0, 1]."""
    if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float, np.floating)) or not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be a number in [0, 1], got {epsilon!r}")


def acting_rng(seed: int) -> np.random.Generator:
    """The generator of epsilon-greedy acting for repetition ``seed`` (the same for every row of a table)."""
    return np.random.default_rng([int(seed), 0xAC7])


class QPolicy:
    """Greedy (or epsilon-greedy) acting with a Q-network; DRQN carries its hidden state."""

    def __init__(self, net: torch.nn.Module, arch: str, scenario: str):
        self.net, self.arch, self.scenario = net, arch, scenario
        self.codec = CODECS[scenario]
        self.frames = default_frames(arch)
        self.recurrent = arch == "drqn"
        self.reset()

    def reset(self) -> None:
        self.stack: deque = deque(maxlen=self.frames)
        self.hidden = None

    def observe(self, obs: np.ndarray) -> np.ndarray:
        """Push a raw env frame; returns the current encoded stack (k, H, W)."""
        frame = self.codec.encode(obs)
        if not self.stack:
            self.stack.extend([frame] * self.frames)
        else:
            self.stack.append(frame)
        return np.stack(self.stack)

    def input_tensor(self) -> torch.Tensor:
        """The network input for the current stack: (1, k, H, W)."""
        return self.codec.decode(np.stack(self.stack))[None]

    @torch.no_grad()
    def q_values(self) -> np.ndarray:
        """Q(s, .) at the current stack; for DRQN advances the hidden state."""
        x = self.input_tensor()
        device = next(self.net.parameters()).device
        if device.type != "cpu":
            x = x.to(device)
        if self.recurrent:
            q, self.hidden = self.net(x, self.hidden)
        else:
            q = self.net(x)
        return q[0].float().cpu().numpy()

    def act(self, epsilon: float = 0.0, rng: np.random.Generator | None = None) -> tuple[int, np.ndarray]:
        q = self.q_values()
        if epsilon > 0 and rng is not None and rng.random() < epsilon:
            return int(rng.integers(len(q))), q
        return int(np.argmax(q)), q

    def action(self, epsilon: float, rng: np.random.Generator, n_actions: int) -> int:
        """What :meth:`act` picks, with the same draws from ``rng``, without the Q-values.

        A feed-forward net is not run when the random action is taken; a recurrent one
        always is (its hidden state must follow the episode). Training acts this way:
        at a mean epsilon near 0.5 it skips about half of the forward passes.
        """
        if self.recurrent or epsilon <= 0:
            return self.act(epsilon, rng)[0]
        if rng.random() < epsilon:
            return int(rng.integers(n_actions))
        return int(np.argmax(self.q_values()))


def run_episode(policy: QPolicy, seed: int, epsilon: float = 0.0, rng=None, env=None) -> dict:
    """Play one episode; returns states (T+1, d), actions and the Q-values seen."""
    env = env or make_env(policy.scenario)
    obs, _ = env.reset(seed=int(seed))
    policy.reset()
    policy.observe(obs)
    states, actions, qs = [env.unwrapped.state.to_array()], [], []
    done = False
    while not done:
        a, q = policy.act(epsilon, rng)
        obs, _, term, trunc, _ = env.step(a)
        policy.observe(obs)
        states.append(env.unwrapped.state.to_array())
        actions.append(a)
        qs.append(q)
        done = term or trunc
    return {"states": np.asarray(states), "actions": np.asarray(actions), "q": np.asarray(qs)}
