"""Latent state spaces and features for MaxEnt IRL (docs/architecture.md, "The paper's parts"; docs/irl.md).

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

**The generic latent** (``kind = "moves"``, :func:`generic_latent`) needs no code per
style: s = (the agent's position, its last k moves), where a move is the displacement
the step made (grid: up, down, left, right or none, a blocked move being none; catch:
stay, left, right). Grid k = 2: 256 x 5^2 = 6400 states; catch (the paddle only): 36 x
3^2 = 324. phi(s) is one-hot: the k-move pattern, then the position (grid: its row, and
its column where asked; catch: the paddle position), so a reward net can learn any mood made of
where the agent goes and how it moves there. The grid's column is left out of phi by
default (``[irl] generic_columns``): how far along the canvas the agent is, is the task's
business, and with it a style's reward learns the demos' path as much as their mood. Before the first move the moves are none
(grid) or stay (catch). The grid's target cell ends an episode (terminal), as in the env.
k is ``[irl] generic_moves`` in the presets.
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
    """How histories map to s: 'catch_pair', 'paddle3', 'cell', 'row3' or 'moves' (the generic latent)."""
    config: object
    spec: dict = None
    """How it was built (``{"kind": "paper"}`` or ``{"kind": "generic", "moves": k}``), as reward files store it."""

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
        if self.kind == "moves":
            return _moves_indices(self, h)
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

    @property
    def window(self) -> int:
        """How many of the latest states decide the latent state (the rest of a history does not matter)."""
        if self.kind in ("paddle3", "row3"):
            return 3
        if self.kind == "moves":
            return int(self.spec["moves"]) + 1
        return 1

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


GENERIC, PAPER = "generic", "paper"
DEFAULT_MOVES = 2
PAPER_LATENTS = {("catch", "nervous"), ("catch", "fall"), ("grid", "nervous"), ("grid", "fall")}
"""The paper's hand-made style latents (the content latents are the task's, for every style)."""


def latent_spec(scenario: str, behaviour: str, latent: str | None = None, moves: int = DEFAULT_MOVES,
                columns: bool = False) -> dict:
    """How ``(scenario, behaviour)``'s latent is built: the task's for content; for a style, ``latent``
    ("paper" or "generic"; None: the style's registry entry), refused where it has no paper latent."""
    if behaviour == "content":
        return {"kind": PAPER}
    if latent is None:
        from npst_robot.styles import get

        latent = get(behaviour, scenario).latent
    if latent == PAPER:
        if (scenario, behaviour) not in PAPER_LATENTS:
            raise ValueError(f"{scenario}/{behaviour} has no hand-made (paper) latent; use the generic one")
        return {"kind": PAPER}
    if latent != GENERIC:
        raise ValueError(f"latent must be {GENERIC!r} or {PAPER!r}, got {latent!r}")
    if not isinstance(moves, int) or isinstance(moves, bool) or not 1 <= moves <= 3:
        raise ValueError(f"generic latent: moves must be 1, 2 or 3, got {moves!r}")
    return {"kind": GENERIC, "moves": moves, "columns": bool(columns) and scenario == "grid"}


def _grid_config(env_kwargs) -> GridPaintConfig:
    return GridPaintConfig(**{k: (tuple(v) if k in ("start", "target") else v) for k, v in env_kwargs.items()})


def _displacement(scenario: str, config, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The move symbol of each step (arrays of positions before and after)."""
    if scenario == "catch":  # 0 stay, 1 left, 2 right: the action's own numbering
        d = after - before
        return np.where(d < 0, 1, np.where(d > 0, 2, 0))
    dr, dc = after[..., 0] - before[..., 0], after[..., 1] - before[..., 1]
    out = np.full(dr.shape, 4)  # none
    for i, (mr, mc) in enumerate(((-1, 0), (1, 0), (0, -1), (0, 1))):
        out[(dr == mr) & (dc == mc)] = i
    return out


def _moves_indices(latent: LatentSpace, h: np.ndarray) -> np.ndarray:
    k, scenario, cfg = latent.spec["moves"], latent.scenario, latent.config
    n_sym = 3 if scenario == "catch" else 5
    if scenario == "catch":
        pos = h[:, 2] - cfg.paddle_min
        pos_idx = pos
        moves = _displacement("catch", cfg, pos[:-1], pos[1:])
    else:
        pos = h[:, :2]
        pos_idx = pos[:, 0] * cfg.size + pos[:, 1]
        moves = _displacement("grid", cfg, pos[:-1], pos[1:])
    none = 0 if scenario == "catch" else 4
    padded = np.concatenate([np.full(k, none), moves])
    code = np.zeros(len(h), dtype=np.int64)
    for j in range(k):  # the k moves ending at t, oldest first
        code = code * n_sym + padded[j:j + len(h)]
    return pos_idx * n_sym**k + code


def generic_latent(scenario: str, behaviour: str, moves: int = DEFAULT_MOVES, columns: bool = False,
                   **env_kwargs) -> LatentSpace:
    """The generic latent of the module's doc for any style of ``scenario`` (``columns``: the grid's
    column one-hot in phi too)."""
    k = int(moves)
    if scenario == "catch":
        c = CatchBallConfig(**env_kwargs)
        n_pos, n_sym, none, n_actions = c.n_paddle_positions, 3, 0, 3
        pos = np.arange(n_pos)
        after = np.stack([np.clip(pos + d, 0, n_pos - 1) for d in (0, -1, 1)], 1)  # (n_pos, A)
        start = c.paddle_start - c.paddle_min
        pos_features = [(f"paddle_{p}", pos == p) for p in range(n_pos)]
        desc_pos = [pos / max(n_pos - 1, 1)]
        config = c
        step_symbol = _displacement("catch", c, pos[:, None], after)
    else:
        g = _grid_config(env_kwargs)
        n_pos, n_sym, none, n_actions = g.n_cells, 5, 4, 4
        rows, cols = np.divmod(np.arange(n_pos), g.size)
        after = np.empty((n_pos, 4), dtype=np.int64)
        for a in range(4):
            for s in range(n_pos):
                after[s, a] = g.cell_index(*grid_step(int(rows[s]), int(cols[s]), a, g.size))
        start = g.cell_index(*g.start)
        pos_features = ([(f"row_{r}", rows == r) for r in range(g.size)]
                        + ([(f"col_{c}", cols == c) for c in range(g.size)] if columns else []))
        desc_pos = [rows / (g.size - 1), cols / (g.size - 1)]
        config = g
        ar, ac = np.divmod(after, g.size)
        step_symbol = _displacement("grid", g, np.stack([rows, cols], -1)[:, None, :],
                                    np.stack([ar, ac], -1))
    n_codes = n_sym**k
    n = n_pos * n_codes
    idx = np.arange(n)
    p, code = idx // n_codes, idx % n_codes
    nxt = (after[p] * n_codes + ((code[:, None] * n_sym) % n_codes + step_symbol[p]))
    symbols = np.stack([(code // n_sym**(k - 1 - j)) % n_sym for j in range(k)], 1)  # oldest first
    names = ["moves_" + "".join(str(int(v)) for v in np.unravel_index(c, (n_sym,) * k)) for c in range(n_codes)]
    phi = np.concatenate([(code[:, None] == np.arange(n_codes)[None, :]),
                          np.stack([f[p] for _, f in pos_features], 1)], 1).astype(np.float32)
    desc = np.stack([d[p] for d in desc_pos] + [symbols[:, j] / (n_sym - 1) for j in range(k)], 1)
    init = np.zeros(n)
    init[start * n_codes + sum(none * n_sym**j for j in range(k))] = 1.0
    # the env's own ends: a grid episode ends on the target cell (catch: at the paddle row, which the
    # paddle-only latent cannot see; its episodes all have the same length)
    terminal = (p == config.cell_index(*config.target)) if scenario == "grid" else np.zeros(n, dtype=bool)
    return LatentSpace(scenario, behaviour, n, n_actions, tuple(names) + tuple(nm for nm, _ in pos_features),
                       phi, desc.astype(np.float32), nxt.astype(np.int64), init, terminal,
                       "moves", config, {"kind": GENERIC, "moves": k,
                                         "columns": bool(columns) and scenario == "grid"})


def latent_space(scenario: str, behaviour: str, spec: dict | None = None, **env_kwargs) -> LatentSpace:
    """The latent space of ``(scenario, behaviour)`` for an env built with ``env_kwargs``.

    ``spec``: :func:`latent_spec`'s dict (as a reward's irl.json stores it); None: the
    style's registered latent (the task's for content).
    """
    check_scenario(scenario)
    env_kwargs = {k: v for k, v in env_kwargs.items() if k != "render_mode"}
    if behaviour != "content":
        from npst_robot.styles import is_behaviour_name

        if not is_behaviour_name(behaviour):
            check_behaviour(behaviour)  # raises, naming the registered ones
    spec = dict(spec) if spec is not None else latent_spec(scenario, behaviour)
    if spec.get("kind") == GENERIC:
        return generic_latent(scenario, behaviour, spec.get("moves", DEFAULT_MOVES), bool(spec.get("columns")),
                              **env_kwargs)
    if spec.get("kind") != PAPER:
        raise ValueError(f"unknown latent kind {spec.get('kind')!r}; valid: {GENERIC}, {PAPER}")
    if behaviour != "content" and (scenario, behaviour) not in PAPER_LATENTS:
        raise ValueError(f"{scenario}/{behaviour} has no hand-made (paper) latent; use the generic one")
    out = _paper_latent(scenario, behaviour, env_kwargs)
    return LatentSpace(**{**out.__dict__, "spec": {"kind": PAPER}})


def _paper_latent(scenario: str, behaviour: str, env_kwargs: dict) -> LatentSpace:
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
    g = _grid_config(env_kwargs)
    if behaviour in ("content", "fall"):
        return _grid_cells(behaviour, g)

    def row_step(y, a):
        dy = (-1, 1, 0, 0)[a]
        return np.clip(y + dy, 0, g.size - 1)

    return _three_positions("grid", "nervous", g.size, row_step, g.start[0],
                            lambda y0, y1, y2: (y0 == y2) & (y1 != y2), "up_down_up", 4, g)
