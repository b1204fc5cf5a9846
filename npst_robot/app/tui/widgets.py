"""Small widgets shared by the screens: the screens' base class (the protocol the app calls), the canvas
views, the legend, the confirm and help dialogs.

The canvas is readable without colour: every cell has a glyph as well as a
colour (``GRID_GLYPHS``), and :data:`GRID_LEGEND` names them.
"""

from __future__ import annotations

import numpy as np
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen, Screen
from textual.widgets import Button, Static

class ModeScreen(Screen):
    """One of the app's five screens (keys 1-5): what the app asks of every one of them.

    A screen registers itself in ``app.live_screens`` under its mode name when mounted; on
    ``q`` the app asks each live screen for :meth:`quit_blockers` and, once quitting, calls
    :meth:`prepare_quit` on each, waits for the workers, then :meth:`keep_work` on each. The
    defaults do nothing, so a screen overrides only what it has.
    """

    def quit_blockers(self) -> list[str]:
        """What quitting now would stop, one short phrase each ("a training runs"); [] when nothing."""
        return []

    def prepare_quit(self) -> None:
        """Stop the screen's work (e-stop a run, cancel a training) before the app waits for its workers."""

    def keep_work(self) -> None:
        """Save what the user would lose (an unfinished episode, marked interrupted); after the workers end."""


#: (two characters, style) per grid cell kind; the glyph alone tells them apart.
GRID_GLYPHS = {
    "empty": (" .", "#5a5a78 on #1a1a2e"),
    "start": ("S ", "bold #ffffff on #2a6a2a"),
    "target": ("T ", "bold #ffffff on #e63c3c"),
    "painted": ("##", "#dfe9ff on #3c8cff"),
    "current": ("@@", "bold #000000 on #ffffff"),
}
#: The legend, as the canvas border's (title, subtitle).
GRID_LEGEND = ("@@ arm  ## painted", "T target  S start")
CATCH_LEGEND = ("o ball  = paddle", "two rows a line")


def grid_text(painted: np.ndarray, row: int, col: int, target, start=None) -> Text:
    """The painting grid, two characters per cell: a glyph and a colour for each kind."""
    text = Text()
    n = painted.shape[0]
    for r in range(n):
        for c in range(n):
            if (r, c) == (row, col):
                key = "current"
            elif (r, c) == tuple(target):
                key = "target"
            elif start is not None and (r, c) == tuple(start):
                key = "start"
            elif painted[r, c]:
                key = "painted"
            else:
                key = "empty"
            glyph, style = GRID_GLYPHS[key]
            text.append(glyph, style=style)
        if r < n - 1:
            text.append("\n")
    return text


def catch_text(ball_row: int, ball_col: int, paddle: int, size: int, paddle_width: int) -> Text:
    """The catch screen, two cell rows per text line: ``o`` the ball, ``=`` the paddle."""
    cells = np.zeros((size, size), dtype=np.uint8)
    half = paddle_width // 2
    cells[size - 1, max(0, paddle - half): min(size, paddle + half + 1)] = 1
    cells[ball_row, ball_col] = 2
    glyphs = {0: (" ", "on #101018"), 1: ("=", "bold #50c8ff on #101018"), 2: ("o", "bold #ffc828 on #101018")}
    text = Text()
    for r in range(0, size, 2):
        for c in range(size):
            pair = (int(cells[r, c]), int(cells[min(r + 1, size - 1), c]))
            glyph, style = glyphs[max(pair)]
            text.append(glyph, style=style)
        if r < size - 2:
            text.append("\n")
    return text


class CanvasView(Static, can_focus=True):
    """Shows a scenario's frame; focusable so the arrow keys reach the screen, not a Select."""

    DEFAULT_CSS = """
    CanvasView { width: auto; height: auto; border: round $primary; padding: 0 1;
                 border-title-color: $text-muted; border-subtitle-color: $text-muted; }
    CanvasView:focus { border: round $accent; }
    """

    def on_mount(self) -> None:
        self._legend(GRID_LEGEND)

    def _legend(self, legend) -> None:
        self.border_title, self.border_subtitle = legend

    def show_env(self, env) -> None:
        base = env.unwrapped
        state = base.state
        if hasattr(state, "painted"):
            self._legend(GRID_LEGEND)
            self.update(grid_text(state.painted, state.row, state.col, base.config.target, base.config.start))
        else:
            cfg = base.config
            self._legend(CATCH_LEGEND)
            self.update(catch_text(state.ball_row, state.ball_col, state.paddle, cfg.grid_size, cfg.paddle_width))

    def show_grid(self, painted, row, col, target, start=None) -> None:
        self._legend(GRID_LEGEND)
        self.update(grid_text(painted, row, col, target, start))


class ConfirmScreen(ModalScreen[bool]):
    """A yes/no question; dismissed with True (y, Enter on Yes) or False (n, Esc)."""

    DEFAULT_CSS = """
    ConfirmScreen { align: center middle; }
    ConfirmScreen > Vertical { width: 64; height: auto; border: thick $warning; background: $surface; padding: 1 2; }
    ConfirmScreen Horizontal { height: auto; margin-top: 1; }
    ConfirmScreen Button { margin-right: 2; }
    """
    BINDINGS = [Binding("y", "answer(True)", "Yes"), Binding("n", "answer(False)", "No"),
                Binding("escape", "answer(False)", "No")]

    def __init__(self, question: str, yes: str = "Yes", no: str = "No"):
        super().__init__()
        self.question, self.yes, self.no = question, yes, no

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(self.question, id="confirm-question")
            with Horizontal():
                yield Button(f"{self.yes} (y)", variant="warning", id="confirm-yes")
                yield Button(f"{self.no} (n / Esc)", variant="primary", id="confirm-no")

    def on_mount(self) -> None:
        self.query_one("#confirm-no", Button).focus()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "confirm-yes")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


class HelpScreen(ModalScreen[None]):
    """Every key of the screen it was opened on (``?`` / F1), and the app's keys."""

    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > Vertical { width: 72; max-height: 90%; height: auto; border: thick $accent;
                            background: $surface; padding: 0 1; overflow-y: auto; }
    """
    BINDINGS = [Binding("escape,q,question_mark,f1", "dismiss_help", "Close")]

    def __init__(self, title: str, rows: list[tuple[str, str]]):
        super().__init__()
        self.title_text, self.rows = title, rows

    def compose(self) -> ComposeResult:
        width = max((len(k) for k, _ in self.rows), default=4) + 2
        lines = [f"[b]{self.title_text}[/b]  (Esc closes)", ""]
        lines += [f"[b]{k.ljust(width)}[/b]{d}" for k, d in self.rows]
        with Vertical():
            yield Static("\n".join(lines), id="help-keys")

    def action_dismiss_help(self) -> None:
        self.dismiss(None)


def behaviour_choices(scenario: str | None = None, styles_only: bool = False,
                      learned_only: bool = False) -> tuple[str, ...]:
    """The select options for a behaviour (content, then every registered style; ``styles_only``: the
    styles alone; ``learned_only``: only those with a net of some architecture for ``scenario``), read
    from the style registry when the screen is built. A broken style file in runs/styles/ leaves the
    paper's names rather than stopping the app (``npst-robot styles list`` names the file)."""
    from npst_robot.styles import StyleError, behaviour_names
    from npst_robot.vocab import ARCHS, BEHAVIOURS

    try:
        found = behaviour_names(scenario)
    except StyleError:
        found = tuple(BEHAVIOURS)
    if styles_only:
        found = tuple(b for b in found if b != "content")
    if learned_only and scenario is not None:
        from npst_robot.policies.artifacts import model_candidates

        found = tuple(b for b in found if any(model_candidates(scenario, b, a) for a in ARCHS))
    return found



def refresh_select(select, shown: tuple, values, default: str) -> tuple:
    """Give ``select`` (now offering ``shown``) the options ``values`` where they differ, keeping its
    choice when it is still one of them (else ``default``, else the first); returns what it offers now."""
    values = tuple(values)
    if values == tuple(shown) or not values:
        return tuple(shown)
    chosen = select.value
    select.set_options([(v, v) for v in values])
    select.value = chosen if chosen in values else (default if default in values else values[0])
    return values
