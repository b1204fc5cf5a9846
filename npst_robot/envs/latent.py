"""Latent state spaces and features for MaxEnt IRL (DESIGN section 4).

Each (scenario, behaviour) pair has a small discrete latent space computed
from the env's state history, a feature vector phi(s), an exact deterministic
transition table ``next_state[s, a]`` (not a dense S x A x S matrix) and the
env's initial distribution mapped to latent states.

State histories are integer arrays of shape (T+1, d): the env states' compact
form (``state.to_array()``), as stored in demonstrations: catch
``(ball_row, ball_col, paddle)``, grid ``(row, col)``.

| scenario | behaviour | latent s                               | phi(s)                            |
|----------|-----------|----------------------------------------|-----------------------------------|
| catch    | content   | (ball column, paddle centre), 40 x 36  | ball above the paddle span        |
| catch    | nervous   | last three paddle positions, 36^3      | p[t-2] == p[t] and p[t-1] != p[t] |
| catch    | fall      | last three paddle positions, 36^3      | p[t] < p[t-1] (moved left)        |
| grid     | content   | cell index, 256                        | cell is the target                |
| grid     | fall      | cell index, 256                        | cell is in the bottom row         |
| grid     | nervous   | last three rows, 16^3                  | y[t-2] == y[t] and y[t-1] != y[t] |

Catch content: the design's latent is "ball column minus paddle centre"; that
difference alone is not Markov at the walls (a blocked move leaves it
unchanged), so the latent keeps the pair, from which the difference and the
feature follow exactly. ``description`` carries the normalised difference.

Histories shorter than three states (the first steps) are padded by repeating
the first state, so the start latent of the three-position spaces is
(p0, p0, p0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from npst_robot.envs import check_behaviour, check_scenario
from npst_robot.envs.catch_ball import CatchBallConfig, is_catch, paddle_step
from npst_robot.envs.grid_paint import GridPaintConfig, grid_step


@dataclass(frozen=True)
class LatentSpace:
    """A discrete latent MDP skeleton for one (scenario, behaviour)."""

    scenario: str
    behaviour: str
    n_states: int
    n_actions: int
    feature_names: tuple[str, ...]
    features: np.ndarray
    """phi(s): (n_states, k) float32 in [0, 1]."""
    description: np.ndarray
    """A normalised description of s: (n_states, d) float32 in [0, 1]."""
    next_state: np.ndarray
    """Deterministic transitions: (n_states, n_actions) int64."""
    initial: np.ndarray
    """The env's initial distribution over latent states: (n_states,) float64, sums to 1."""
    terminal: np.ndarray
    """States where the env's episode ends (absorbing in the model): (n_states,) bool."""
    kind: str
    """How histories map to s: 'catch_pair', 'paddle3', 'cell' or 'row3'."""
    config: object

    def indices(self, history) -> np.ndarray:
        """The latent state at every time step of a state history (T+1, d) -> (T+1,)."""
        h = np.asarray(history, dtype=np.int64)
        if h.ndim != 2 or len(h) == 0:
            raise ValueError(f"history must be a non-empty (T+1, d) array, got shape {h.shape}")
        if self.kind == "catch_pair":
            c: CatchBallConfig = self.config
            return h[:, 1] * c.n_paddle_positions + (h[:, 2] - c.paddle_min)
        if self.kind == "cell":
            g: GridPaintConfig = self.config
            return h[:, 0] * g.size + h[:, 1]
        if self.kind == "paddle3":
            c = self.config
            v, base = h[:, 2] - c.paddle_min, c.n_paddle_positions
        else:  # row3
            v, base = h[:, 0], self.config.size
        p2 = v
        p1 = np.concatenate([v[:1], v[:-1]])
        p0 = np.concatenate([v[:1], v[:1], v[:-2]])[: len(v)]
        return (p0 * base + p1) * base + p2

    def index(self, history) -> int:
        """The latent state at the end of a state history."""
        return int(self.indices(history)[-1])

    def phi(self, s: int) -> np.ndarray:
        return self.features[int(s)]


def _one_hot(flag: np.ndarray) -> np.ndarray:
    return flag.astype(np.float32)[:, None]


def _catch_content(c: CatchBallConfig) -> LatentSpace:
    n_pad = c.n_paddle_positions
    ball = np.repeat(np.arange(c.grid_size), n_pad)
    paddle = np.tile(np.arange(c.paddle_min, c.paddle_max + 1), c.grid_size)
    n = len(ball)
    nxt = np.empty((n, 3), dtype=np.int64)
    for a in range(3):
        moved = np.array([paddle_step(int(p), a, c) for p in paddle])
        nxt[:, a] = ball * n_pad + (moved - c.paddle_min)
    phi = _one_hot(np.array([is_catch(b, p, c) for b, p in zip(ball, paddle)]))
    diff = (ball - paddle + (c.grid_size - 1)) / (2 * (c.grid_size - 1))
    desc = np.stack([diff, ball / (c.grid_size - 1), (paddle - c.paddle_min) / max(n_pad - 1, 1)], 1)
    init = np.zeros(n)
    init[np.arange(c.grid_size) * n_pad + (c.paddle_start - c.paddle_min)] = 1.0 / c.grid_size
    return LatentSpace("catch", "content", n, 3, ("ball_above_paddle",), phi, desc.astype(np.float32),
                       nxt, init, np.zeros(n, dtype=bool), "catch_pair", c)


def _three_positions(scenario, behaviour, base, step_fn, start, feature, name, n_actions, config):
    idx = np.arange(base**3)
    p0, p1, p2 = idx // (base * base), (idx // base) % base, idx % base
    nxt = np.empty((len(idx), n_actions), dtype=np.int64)
    for a in range(n_actions):
        moved = step_fn(p2, a)
        nxt[:, a] = (p1 * base + p2) * base + moved
    phi = _one_hot(feature(p0, p1, p2))
    desc = (np.stack([p0, p1, p2], 1) / (base - 1)).astype(np.float32)
    init = np.zeros(len(idx))
    init[(start * base + start) * base + start] = 1.0
    return LatentSpace(scenario, behaviour, len(idx), n_actions, (name,), phi, desc, nxt, init,
                       np.zeros(len(idx), dtype=bool), "paddle3" if scenario == "catch" else "row3",
                       config)


def _grid_cells(behaviour: str, g: GridPaintConfig) -> LatentSpace:
    n = g.n_cells
    rows, cols = np.divmod(np.arange(n), g.size)
    nxt = np.empty((n, 4), dtype=np.int64)
    for a in range(4):
        for s in range(n):
            r, c = grid_step(int(rows[s]), int(cols[s]), a, g.size)
            nxt[s, a] = g.cell_index(r, c)
    target = g.cell_index(*g.target)
    if behaviour == "content":
        phi, name = _one_hot(np.arange(n) == target), "at_target"
    else:
        phi, name = _one_hot(rows == g.size - 1), "bottom_row"
    desc = (np.stack([rows, cols], 1) / (g.size - 1)).astype(np.float32)
    init = np.zeros(n)
    init[g.cell_index(*g.start)] = 1.0
    terminal = np.arange(n) == target
    return LatentSpace("grid", behaviour, n, 4, (name,), phi, desc, nxt, init, terminal, "cell", g)


def latent_space(scenario: str, behaviour: str, **env_kwargs) -> LatentSpace:
    """The latent space of ``(scenario, behaviour)`` for an env built with ``env_kwargs``."""
    check_scenario(scenario)
    check_behaviour(behaviour)
    env_kwargs = {k: v for k, v in env_kwargs.items() if k != "render_mode"}
    if scenario == "catch":
        c = CatchBallConfig(**env_kwargs)
        if behaviour == "content":
            return _catch_content(c)
        lo, hi = 0, c.n_paddle_positions - 1

        def step(p, a):
            return np.clip(p + (0, -1, 1)[a], lo, hi)

        if behaviour == "nervous":
            feat, name = (lambda p0, p1, p2: (p0 == p2) & (p1 != p2)), "back_and_forth"
        else:
            feat, name = (lambda p0, p1, p2: p2 < p1), "moved_left"
        return _three_positions("catch", behaviour, c.n_paddle_positions, step,
                                c.paddle_start - c.paddle_min, feat, name, 3, c)
    g = GridPaintConfig(**{k: (tuple(v) if k in ("start", "target") else v) for k, v in env_kwargs.items()})
    if behaviour in ("content", "fall"):
        return _grid_cells(behaviour, g)

    def row_step(y, a):
        dy = (-1, 1, 0, 0)[a]
        return np.clip(y + dy, 0, g.size - 1)

    return _three_positions("grid", "nervous", g.size, row_step, g.start[0],
                            lambda y0, y1, y2: (y0 == y2) & (y1 != y2), "up_down_up", 4, g)
