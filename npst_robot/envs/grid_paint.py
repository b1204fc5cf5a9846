"""Grid-world paint: move a brush over a 16x16 canvas to reach a target cell.

Start (row 8, col 0); target (row 8, col 15), the vertical centre of the right
side; rows count from the top. Actions 0 up, 1 down, 2 left, 3 right; a move
into a wall leaves the cell unchanged. Every visited cell is painted. The
observation is a 16x16 float image: empty 0.0, target 0.3, painted 0.6,
current cell 1.0. Terminated on reaching the target (a win); truncated after
60 steps. A partial win is ending in the target's column.

``reset(options={"start": (row, col)})`` starts one episode elsewhere (the
evaluation's random starts, docs/npst.md); without it the start is the config's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium
import numpy as np
from gymnasium import spaces

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
ACTION_NAMES = ("up", "down", "left", "right")
MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))

EMPTY, TARGET, PAINTED, CURRENT = 0.0, 0.3, 0.6, 1.0


@dataclass(frozen=True)
class GridPaintConfig:
    """Geometry and horizon of the painting grid (defaults are the paper's)."""

    size: int = 16
    """Cells per side."""
    start: tuple[int, int] = (8, 0)
    """Start cell (row, col)."""
    target: tuple[int, int] = (8, 15)
    """Target cell (row, col)."""
    max_steps: int = 60
    """Steps before truncation."""

    def __post_init__(self) -> None:
        if not isinstance(self.size, (int, np.integer)) or self.size < 2:
            raise ValueError(f"GridPaint size must be an integer >= 2, got {self.size!r}")
        if not isinstance(self.max_steps, (int, np.integer)) or self.max_steps <= 0:
            raise ValueError(f"GridPaint max_steps must be a positive integer, got {self.max_steps!r}")
        for name in ("start", "target"):
            cell = tuple(getattr(self, name))
            if len(cell) != 2 or not all(isinstance(v, (int, np.integer)) for v in cell):
                raise ValueError(f"GridPaint {name} must be a (row, col) pair of integers, got {cell!r}")
            if not all(0 <= v < self.size for v in cell):
                raise ValueError(
                    f"GridPaint {name} {cell} is outside the {self.size}x{self.size} grid"
                )
            object.__setattr__(self, name, (int(cell[0]), int(cell[1])))
        if self.start == self.target:
            raise ValueError(f"GridPaint start and target must differ, both are {self.start}")

    @property
    def n_cells(self) -> int:
        return self.size * self.size

    def cell_index(self, row: int, col: int) -> int:
        return int(row) * self.size + int(col)


@dataclass(frozen=True)
class GridPaintState:
    """The canvas's internal state."""

    row: int
    col: int
    step: int
    painted: np.ndarray = field(repr=False, compare=False)

    FIELDS = ("row", "col")

    def to_array(self) -> np.ndarray:
        return np.array([self.row, self.col], dtype=np.int64)


def grid_step(row: int, col: int, action: int, size: int) -> tuple[int, int]:
    """The cell after ``action``; moves into a wall leave the cell unchanged."""
    dr, dc = MOVES[int(action)]
    r, c = row + dr, col + dc
    if 0 <= r < size and 0 <= c < size:
        return r, c
    return int(row), int(col)


class GridPaintEnv(gymnasium.Env):
    """Gymnasium env of the paper's Grid-world paint scenario."""

    metadata = {"render_modes": ["rgb_array", "ansi"], "render_fps": 5}

    def __init__(self, render_mode: str | None = None, size: int = 16, start=(8, 0), target=(8, 15),
                 max_steps: int = 60):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.config = GridPaintConfig(size=size, start=tuple(start), target=tuple(target),
                                      max_steps=max_steps)
        self.render_mode = render_mode
        n = self.config.size
        self.observation_space = spaces.Box(0.0, 1.0, shape=(n, n), dtype=np.float32)
        self.action_space = spaces.Discrete(4)
        self._row = self._col = self._step = 0
        self._painted = np.zeros((n, n), dtype=bool)
        self._started = False

    @property
    def horizon(self) -> int:
        """The most steps an episode can take (it is truncated after them)."""
        return int(self.config.max_steps)

    @property
    def state(self) -> GridPaintState:
        if not self._started:
            raise RuntimeError("GridPaintEnv: call reset() before reading the state")
        return GridPaintState(self._row, self._col, self._step, self._painted.copy())

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._row, self._col = self._start_cell(options)
        self._step = 0
        self._painted[:] = False
        self._painted[self._row, self._col] = True
        self._started = True
        return self._observation(), self._info()

    def _start_cell(self, options: dict | None) -> tuple[int, int]:
        """The config's start, or ``options["start"]`` (checked: inside the grid, not the target)."""
        cell = (options or {}).get("start")
        if cell is None:
            return self.config.start
        n = self.config.size
        ok = (isinstance(cell, (tuple, list)) and len(cell) == 2
              and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in cell))
        if not ok or not all(0 <= v < n for v in cell):
            raise ValueError(f"GridPaintEnv: start {cell!r} must be a (row, col) pair inside the {n}x{n} grid")
        if tuple(int(v) for v in cell) == self.config.target:
            raise ValueError(f"GridPaintEnv: start {tuple(cell)} is the target")
        return int(cell[0]), int(cell[1])

    def step(self, action):
        if not self._started:
            raise RuntimeError("GridPaintEnv: call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"GridPaintEnv: invalid action {action!r}; valid: 0 up, 1 down, 2 left, 3 right")
        if self._at_target() or self._step >= self.config.max_steps:
            raise RuntimeError("GridPaintEnv: episode is over; call reset()")
        self._row, self._col = grid_step(self._row, self._col, int(action), self.config.size)
        return self._advance()

    def paint_cell(self, row: int, col: int):
        """Step by declaring the cell reached (the embodied env's measured cell).

        Counts as one step, exactly like :meth:`step`, but the new cell comes
        from outside (for example the arm's measured end-effector).
        """
        if not self._started:
            raise RuntimeError("GridPaintEnv: call reset() before paint_cell()")
        n = self.config.size
        if not (0 <= row < n and 0 <= col < n):
            raise ValueError(f"GridPaintEnv: cell ({row}, {col}) is outside the {n}x{n} grid")
        self._row, self._col = int(row), int(col)
        return self._advance()

    def _advance(self):
        self._step += 1
        self._painted[self._row, self._col] = True
        terminated = self._at_target()
        truncated = (not terminated) and self._step >= self.config.max_steps
        reward = 1.0 if terminated else 0.0
        return self._observation(), reward, terminated, truncated, self._info()

    def _at_target(self) -> bool:
        return (self._row, self._col) == self.config.target

    def _info(self) -> dict:
        return {"row": self._row, "col": self._col, "step": self._step,
                "win": self._at_target(), "partial_win": self._col == self.config.target[1]}

    def _codes(self) -> np.ndarray:
        """Cell codes: 0 empty, 1 target, 2 painted, 3 current."""
        codes = np.where(self._painted, 2, 0).astype(np.uint8)
        tr, tc = self.config.target
        if not self._painted[tr, tc]:
            codes[tr, tc] = 1
        codes[self._row, self._col] = 3
        return codes

    def _observation(self) -> np.ndarray:
        return _CODE_VALUES[self._codes()]

    def render(self):
        if self.render_mode is None or not self._started:
            return None
        codes = self._codes()
        if self.render_mode == "ansi":
            chars = np.array([".", "T", "#", "@"])
            return "\n".join("".join(chars[row]) for row in codes) + "\n"
        palette = np.array([[20, 20, 40], [230, 60, 60], [60, 140, 255], [255, 255, 255]], dtype=np.uint8)
        return np.kron(palette[codes], np.ones((16, 16, 1), dtype=np.uint8))


_CODE_VALUES = np.array([EMPTY, TARGET, PAINTED, CURRENT], dtype=np.float32)
