"""Catch-ball: a paddle on the bottom row catches a ball falling from the top.

Screen 80x80 px (single channel, uint8 0/255) showing a logical grid of 40x40
cells of 2x2 px. The ball starts in row 0 at a uniformly random column and
falls one row per step; the paddle (5 cells wide, centred at start) moves one
cell per step. The episode ends when the ball reaches the paddle row (39
steps): a win if the ball's column is under the paddle.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np
from gymnasium import spaces

STAY, LEFT, RIGHT = 0, 1, 2
ACTION_NAMES = ("stay", "left", "right")


@dataclass(frozen=True)
class CatchBallConfig:
    """Geometry of the catch-ball game (defaults are the paper's)."""

    grid_size: int = 40
    """Logical cells per side."""
    cell_px: int = 2
    """Pixels per logical cell side (40 x 2 = 80 px screen)."""
    paddle_width: int = 5
    """Paddle width in cells (odd, so it has a centre cell)."""

    def __post_init__(self) -> None:
        for name in ("grid_size", "cell_px", "paddle_width"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value <= 0:
                raise ValueError(f"CatchBall {name} must be a positive integer, got {value!r}")
        if self.paddle_width % 2 != 1:
            raise ValueError(f"CatchBall paddle_width must be odd, got {self.paddle_width}")
        if self.paddle_width >= self.grid_size:
            raise ValueError(
                f"CatchBall paddle_width ({self.paddle_width}) must be smaller than "
                f"grid_size ({self.grid_size})"
            )
        if self.grid_size < 3:
            raise ValueError(f"CatchBall grid_size must be at least 3, got {self.grid_size}")

    @property
    def half(self) -> int:
        return self.paddle_width // 2

    @property
    def paddle_min(self) -> int:
        return self.half

    @property
    def paddle_max(self) -> int:
        return self.grid_size - 1 - self.half

    @property
    def n_paddle_positions(self) -> int:
        return self.paddle_max - self.paddle_min + 1

    @property
    def paddle_start(self) -> int:
        return self.grid_size // 2

    @property
    def paddle_row(self) -> int:
        return self.grid_size - 1

    @property
    def episode_steps(self) -> int:
        return self.grid_size - 1

    @property
    def screen_px(self) -> int:
        return self.grid_size * self.cell_px


@dataclass(frozen=True)
class CatchBallState:
    """The game's internal state; ``paddle`` is the paddle's centre column."""

    ball_row: int
    ball_col: int
    paddle: int
    step: int

    FIELDS = ("ball_row", "ball_col", "paddle")

    def to_array(self) -> np.ndarray:
        return np.array([self.ball_row, self.ball_col, self.paddle], dtype=np.int64)


def paddle_step(paddle: int, action: int, config: CatchBallConfig) -> int:
    """The paddle centre after ``action`` (clipped at the borders)."""
    delta = (0, -1, 1)[int(action)]
    return int(min(max(paddle + delta, config.paddle_min), config.paddle_max))


def is_catch(ball_col: int, paddle: int, config: CatchBallConfig) -> bool:
    return abs(int(ball_col) - int(paddle)) <= config.half


class CatchBallEnv(gymnasium.Env):
    """Gymnasium env of the paper's Catch-ball game. Actions: 0 stay, 1 left, 2 right."""

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, grid_size: int = 40, cell_px: int = 2,
                 paddle_width: int = 5):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.config = CatchBallConfig(grid_size=grid_size, cell_px=cell_px, paddle_width=paddle_width)
        self.render_mode = render_mode
        px = self.config.screen_px
        self.observation_space = spaces.Box(0, 255, shape=(px, px), dtype=np.uint8)
        self.action_space = spaces.Discrete(3)
        self._state: CatchBallState | None = None

    @property
    def horizon(self) -> int:
        """The steps of every episode: the ball falls one row per step to the paddle's row."""
        return int(self.config.paddle_row)

    @property
    def state(self) -> CatchBallState:
        if self._state is None:
            raise RuntimeError("CatchBallEnv: call reset() before reading the state")
        return self._state

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        col = int(self.np_random.integers(0, self.config.grid_size))
        self._state = CatchBallState(ball_row=0, ball_col=col, paddle=self.config.paddle_start, step=0)
        return self._observation(), self._info()

    def column_seeds(self, first: int = 0) -> list[int]:
        """For each ball column 0..grid_size-1, the first seed >= ``first`` whose reset starts it there.

        The start column is the game's only random draw, so these grid_size episodes are
        every distinct episode a deterministic policy can play. Leaves the env reset.
        """
        seeds: dict[int, int] = {}
        seed = int(first)
        while len(seeds) < self.config.grid_size:
            seeds.setdefault(int(self.reset(seed=seed)[1]["ball_col"]), seed)
            seed += 1
        return [seeds[c] for c in range(self.config.grid_size)]

    def set_state(self, state: CatchBallState) -> None:
        """Put the game in a given state (for latent-model checks and replays)."""
        self._state = state

    def step(self, action):
        if self._state is None:
            raise RuntimeError("CatchBallEnv: call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"CatchBallEnv: invalid action {action!r}; valid: 0 stay, 1 left, 2 right")
        s = self._state
        if s.ball_row >= self.config.paddle_row:
            raise RuntimeError("CatchBallEnv: episode is over; call reset()")
        paddle = paddle_step(s.paddle, int(action), self.config)
        self._state = CatchBallState(s.ball_row + 1, s.ball_col, paddle, s.step + 1)
        terminated = self._state.ball_row >= self.config.paddle_row
        reward = 0.0
        if terminated:
            reward = 1.0 if is_catch(self._state.ball_col, paddle, self.config) else -1.0
        return self._observation(), reward, terminated, False, self._info()

    def _info(self) -> dict:
        s = self._state
        info = {"ball_row": s.ball_row, "ball_col": s.ball_col, "paddle": s.paddle, "step": s.step}
        if s.ball_row >= self.config.paddle_row:
            info["win"] = is_catch(s.ball_col, s.paddle, self.config)
        return info

    def _cells(self) -> np.ndarray:
        """The logical grid: 0 empty, 1 paddle, 2 ball."""
        c = self.config
        s = self._state
        grid = np.zeros((c.grid_size, c.grid_size), dtype=np.uint8)
        grid[c.paddle_row, s.paddle - c.half : s.paddle + c.half + 1] = 1
        grid[s.ball_row, s.ball_col] = 2
        return grid

    def _observation(self) -> np.ndarray:
        cells = (self._cells() > 0).astype(np.uint8) * 255
        k = self.config.cell_px
        return np.kron(cells, np.ones((k, k), dtype=np.uint8))

    def render(self):
        if self.render_mode is None or self._state is None:
            return None
        if self.render_mode == "ansi":
            chars = np.array([".", "=", "o"])
            rows = ["".join(chars[row]) for row in self._cells()]
            return "\n".join(rows) + "\n"
        cells = self._cells()
        palette = np.array([[16, 16, 24], [80, 200, 255], [255, 200, 40]], dtype=np.uint8)
        img = palette[cells]
        scale = 4 * self.config.cell_px
        return np.kron(img, np.ones((scale, scale, 1), dtype=np.uint8))
