"""Run screen: NPST live on the embodied grid.

Pick style, architecture and backend (and the sim's real-time clock), then
g starts a run in a worker thread (``npst_robot.app.pipeline.run.run``). The screen
shows the canvas as painted, the arm's joints after each move, the Q-values
of the content net C and the generated net G at the state acted on, and the
losses. p pauses / resumes between steps; e is the e-stop: ``arm.stop()`` and
``arm.disable()`` at once, from the UI thread, and the episode ends with the
steps so far written to the run folder. Telemetry is throttled to
``UPDATE_S``; the final state is always shown.
"""

from __future__ import annotations

import math
import time

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Label, Select, Sparkline, Static, Switch

from npst_robot.app.pipeline.run import RunConfig, RunControl, RunReport, run
from npst_robot.app.tui.widgets import CanvasView
from npst_robot.envs.grid_paint import ACTION_NAMES, GridPaintEnv
from npst_robot.drivers.registry import BACKENDS
from npst_robot.vocab import ARCHS, STYLES

UPDATE_S = 0.1


class RunScreen(Screen):
    CSS_PATH = "run_screen.tcss"
    BINDINGS = [
        Binding("g", "start", "Start"),
        Binding("p", "pause", "Pause/resume"),
        Binding("e", "estop", "E-STOP", priority=True),
    ]

    def __init__(self):
        super().__init__()
        self.control: RunControl | None = None
        self.report: RunReport | None = None
        self.error: str | None = None
        self.last_event: dict | None = None
        self.events_seen = 0
        self._last_update = 0.0
        self._l_content: list[float] = []

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="run-options"):
            yield Select([(s, s) for s in STYLES], value="nervous", allow_blank=False, id="style")
            yield Select([(a, a) for a in ARCHS], value="dqn", allow_blank=False, id="arch")
            yield Select([(b, b) for b in BACKENDS], value="sim", allow_blank=False, id="backend")
            yield Label("real time", id="realtime-label")
            yield Switch(value=False, id="realtime")
        with Horizontal(id="run-body"):
            yield CanvasView(id="run-canvas")
            with Vertical(id="run-side"):
                yield Static("Arm joints", classes="panel-title")
                yield DataTable(id="joints", show_cursor=False)
                yield Static("Q-values at the state acted on", classes="panel-title")
                yield DataTable(id="qvalues", show_cursor=False)
                yield Static(id="losses")
                yield Sparkline([], id="loss-curve")
        yield Static("g: start   p: pause   e: E-STOP", id="run-status")
        yield Footer()

    def on_mount(self) -> None:
        joints = self.query_one("#joints", DataTable)
        joints.add_columns("joint", "position (deg)")
        q = self.query_one("#qvalues", DataTable)
        q.add_columns("action", "q_C", "q_G")
        env = GridPaintEnv()
        env.reset()
        self.query_one("#run-canvas", CanvasView).show_env(env)

    def status(self, text: str) -> None:
        self.query_one("#run-status", Static).update(text)

    @property
    def running(self) -> bool:
        return self.control is not None and self.report is None and self.error is None

    # --------------------------------------------------------------- actions

    def config(self) -> RunConfig:
        fields = dict(style=str(self.query_one("#style", Select).value), arch=str(self.query_one("#arch", Select).value),
                      backend=str(self.query_one("#backend", Select).value),
                      realtime=bool(self.query_one("#realtime", Switch).value))
        fields.update(self.app.run_defaults)
        return RunConfig(**fields)

    def action_start(self):
        if self.running:
            return None
        self.report, self.error, self.last_event, self.events_seen = None, None, None, 0
        self._l_content = []
        self.control = RunControl()
        cfg = self.config()
        self.status(f"running {cfg.style}/{cfg.arch} on {cfg.backend} ...")
        return self._run(cfg, self.control)

    def action_pause(self) -> None:
        if not self.running:
            return
        if self.control.paused:
            self.control.resume()
            self.status("resumed")
        else:
            self.control.pause()
            self.status("paused (p resumes)")

    def action_estop(self) -> None:
        if self.control is None:
            return
        self.control.estop()
        self.status("E-STOP: arm stopped and disabled")

    # ---------------------------------------------------------------- worker

    @work(thread=True, exclusive=True, group="run")
    def _run(self, cfg: RunConfig, control: RunControl) -> None:
        try:
            report = run(cfg, control=control, on_step=self._on_step)
        except Exception as exc:  # noqa: BLE001 - shown on screen
            self.error = f"{type(exc).__name__}: {exc}"
            self.app.call_from_thread(self.status, f"run did not start: {self.error}")
            return
        self.app.call_from_thread(self._finished, report)

    def _on_step(self, event: dict) -> None:
        """Worker thread: keep the newest event; hand it to the UI at most every UPDATE_S."""
        self.last_event = event
        self.events_seen += 1
        self._l_content.append(event["l_content"])
        now = time.monotonic()
        if now - self._last_update >= UPDATE_S:
            self._last_update = now
            self.app.call_from_thread(self._show, event)

    def _finished(self, report: RunReport) -> None:
        self.report = report
        if self.last_event is not None:
            self._show(self.last_event)
        s = report.summary
        self.status(f"{s['status']}: {s['steps']} steps, win {s['win']}, partial win {s['partial_win']}, "
                    f"nervous moves {s['nervous_moves']}" + (f" ({s['cause']})" if s["cause"] else "")
                    + f" | {s['run_dir']}")

    def _show(self, ev: dict) -> None:
        self.query_one("#run-canvas", CanvasView).show_grid(ev["painted"], ev["row"], ev["col"], ev["target"])
        joints = self.query_one("#joints", DataTable)
        joints.clear()
        if ev["joint_position_rad"] is not None:
            for name, q in zip(ev["joint_names"], ev["joint_position_rad"]):
                joints.add_row(name, f"{math.degrees(float(q)):8.2f}")
        qt = self.query_one("#qvalues", DataTable)
        qt.clear()
        best = int(np.argmax(ev["q_g"]))
        for a, name in enumerate(ACTION_NAMES):
            mark = " <" if a == best else ""
            qt.add_row(name + mark, f"{ev['q_c'][a]:.4f}", f"{ev['q_g'][a]:.4f}")
        self.query_one("#losses", Static).update(
            f"step {ev['step']}  cell {ev['reached_cell']}  L_content {ev['l_content']:.4g}  "
            f"L_style {ev['l_style']:.4g}")
        self.query_one("#loss-curve", Sparkline).data = list(self._l_content)
