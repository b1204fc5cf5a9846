"""The Record screen's "new style" dialog: a name and a one-line description, registered at once.

The same rule and the same registry as ``npst-robot styles new`` (``npst_robot.styles.create``):
a refused name (bad characters, taken, ``content``) keeps the dialog open with the reason,
so what was typed is not lost; Esc cancels and nothing is written.
"""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Static


class NewStyleScreen(ModalScreen["str | None"]):
    """Register a style for ``scenario``; dismissed with its name, or None when cancelled."""

    DEFAULT_CSS = """
    NewStyleScreen { align: center middle; }
    NewStyleScreen > Vertical { width: 72; height: auto; border: thick $accent; background: $surface;
                                padding: 1 2; }
    NewStyleScreen Input { margin-bottom: 1; }
    NewStyleScreen #new-style-error { color: $error; height: auto; }
    NewStyleScreen Horizontal { height: auto; margin-top: 1; }
    NewStyleScreen Button { margin-right: 2; }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, scenario: str):
        super().__init__()
        self.scenario = scenario

    def compose(self) -> ComposeResult:
        from npst_robot.styles import NAME_TEXT

        with Vertical():
            yield Static(f"A new {self.scenario} style: its demos are what you record next. Name: {NAME_TEXT}.",
                         id="new-style-title")
            yield Input(placeholder="name, e.g. calm", id="new-style-name", max_length=32)
            yield Input(placeholder="one line: how the arm moves in this mood (optional)", id="new-style-description",
                        max_length=200)
            yield Static("", id="new-style-error")
            with Horizontal():
                yield Button("Register (Enter)", variant="primary", id="new-style-ok")
                yield Button("Cancel (Esc)", id="new-style-cancel")

    def on_mount(self) -> None:
        self.query_one("#new-style-name", Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "new-style-name":
            self.query_one("#new-style-description", Input).focus()
        else:
            self.register()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "new-style-ok":
            self.register()
        else:
            self.dismiss(None)

    def action_cancel(self) -> None:
        self.dismiss(None)

    def register(self) -> None:
        from npst_robot.styles import StyleError, create

        name = self.query_one("#new-style-name", Input).value.strip()
        description = self.query_one("#new-style-description", Input).value.strip()
        try:
            create(name, [self.scenario], description)
        except (StyleError, OSError) as exc:
            self.query_one("#new-style-error", Static).update(f"refused: {exc}")
            return
        self.dismiss(name)
