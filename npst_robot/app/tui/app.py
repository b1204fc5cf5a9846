"""The terminal UI's app: four screens as modes (keys 1-4), shared settings."""

from __future__ import annotations

from pathlib import Path

from textual.app import App
from textual.binding import Binding

from npst_robot.app.tui.record_screen import RecordScreen
from npst_robot.app.tui.results_screen import ResultsScreen
from npst_robot.app.tui.run_screen import RunScreen
from npst_robot.app.tui.train_screen import TrainScreen


class NpstApp(App):
    """``npst-robot tui``.

    ``demo_root``: demo folder root for the Record screen (default data/demos).
    ``run_defaults``: extra :class:`RunConfig` fields for the Run screen (model
    paths, output folder, ...). ``sim_clock``: the Record screen's sim clock.
    ``catch_tick_s``: how often the ball falls when recording catch. ``runs_root``: where
    the Train screen writes and the Results screen reads (default runs/).
    """

    TITLE = "npst-robot"
    SUB_TITLE = "Neural Policy Style Transfer on TEO's right arm"
    CSS_PATH = "app.tcss"
    MODES = {"record": RecordScreen, "train": TrainScreen, "run": RunScreen, "results": ResultsScreen}
    BINDINGS = [
        Binding("1", "switch_mode('record')", "Record"),
        Binding("2", "switch_mode('train')", "Train"),
        Binding("3", "switch_mode('run')", "Run"),
        Binding("4", "switch_mode('results')", "Results"),
        Binding("q", "quit", "Quit"),
    ]

    def __init__(self, demo_root: Path | None = None, first_screen: str = "record", run_defaults: dict | None = None,
                 sim_clock: str = "stepped", catch_tick_s: float = 0.25, runs_root: Path | None = None):
        super().__init__()
        self.demo_root = Path(demo_root) if demo_root is not None else None
        self.first_screen = first_screen
        self.run_defaults = dict(run_defaults or {})
        self.sim_clock = sim_clock
        self.catch_tick_s = float(catch_tick_s)
        self.runs_root = Path(runs_root) if runs_root is not None else None

    def on_mount(self) -> None:
        self.switch_mode(self.first_screen)
