"""Small widgets shared by the screens: the canvas views."""

from __future__ import annotations

import numpy as np
from rich.text import Text
from textual.widgets import Static

GRID_STYLES = {"empty": "on #1a1a2e", "target": "on #e63c3c", "painted": "on #3c8cff", "current": "on #ffffff"}


def grid_text(painted: np.ndarray, row: int, col: int, target) -> Text:
    """The painting grid, two characters per cell."""
    text = Text()
    n = painted.shape[0]
    for r in range(n):
        for c in range(n):
            if (r, c) == (row, col):
                key = "current"
            elif painted[r, c]:
                key = "painted"
            elif (r, c) == tuple(target):
                key = "target"
            else:
                key = "empty"
            text.append("  ", style=GRID_STYLES[key])
        if r < n - 1:
            text.append("\n")
    return text


def catch_text(ball_row: int, ball_col: int, paddle: int, size: int, paddle_width: int) -> Text:
    """The catch screen with half blocks: two cell rows per text line."""
    cells = np.zeros((size, size), dtype=np.uint8)
    half = paddle_width // 2
    cells[size - 1, max(0, paddle - half): min(size, paddle + half + 1)] = 1
    cells[ball_row, ball_col] = 2
    colours = {0: "#101018", 1: "#50c8ff", 2: "#ffc828"}
    text = Text()
    for r in range(0, size, 2):
        for c in range(size):
            top, bottom = colours[int(cells[r, c])], colours[int(cells[min(r + 1, size - 1), c])]
            text.append("▀", style=f"{top} on {bottom}")
        if r < size - 2:
            text.append("\n")
    return text


class CanvasView(Static, can_focus=True):
    """Shows a scenario's frame; focusable so the arrow keys reach the screen, not a Select."""

    DEFAULT_CSS = """
    CanvasView { width: auto; height: auto; border: round $primary; padding: 0 1; }
    CanvasView:focus { border: round $accent; }
    """

    def show_env(self, env) -> None:
        base = env.unwrapped
        state = base.state
        if hasattr(state, "painted"):
            self.update(grid_text(state.painted, state.row, state.col, base.config.target))
        else:
            cfg = base.config
            self.update(catch_text(state.ball_row, state.ball_col, state.paddle, cfg.grid_size, cfg.paddle_width))

    def show_grid(self, painted, row, col, target) -> None:
        self.update(grid_text(painted, row, col, target))
