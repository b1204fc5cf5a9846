"""Run screen: NPST live on the embodied grid.

Pick style, architecture and arm (and the sim clock: stepped or real time); the lines
below say which model files the run uses (shipped or the user's, and how
their training ended: ``artifacts.resolve_model``). g starts a run in a worker
thread (``npst_robot.app.pipeline.run.run``). The screen shows the canvas as
painted, the arm's joints after each move, the Q-values of the content net C
and the generated net G at the state acted on, and the losses. p pauses /
resumes between steps; e (the app's e-stop, on every screen) calls
``arm.stop()`` and ``arm.disable()`` at once, from the UI thread, and the
episode ends with the steps so far written to the run folder. Quitting
mid-run asks, then e-stops the run and waits for its partial folder.
Telemetry is throttled to ``UPDATE_S``; the final state is always shown.
"""

from __future__ import annotations

from typing import Any

import math
import time

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Footer, Header, Label, Select, Sparkline, Static

from npst_robot.app.pipeline.run import SCENARIO, RunConfig, RunControl, RunReport, run
from npst_robot.app.tui.widgets import CanvasView, ModeScreen, behaviour_choices, refresh_select
from npst_robot.drivers.registry import BACKENDS
from npst_robot.envs.grid_paint import ACTION_NAMES, GridPaintEnv
from npst_robot.vocab import ARCHS

UPDATE_S = 0.1


def provenance_line(role: str, scenario: str, behaviour: str, arch: str, given=None, prefer_shipped=False) -> str:
    """"content net: shipped model models/... (complete)", or what is missing."""
    from npst_robot.policies.artifacts import describe_model, resolve_model

    art = describe_model(given) if given else resolve_model(scenario, behaviour, arch, prefer_shipped)
    if art is None:
        return f"{role}: no usable {scenario}/{behaviour}-{arch} model (train it on the Train screen)"
    return f"{role}: {art.describe()}"


class RunScreen(ModeScreen):
    CSS_PATH = "run_screen.tcss"
    BINDINGS = [
        Binding("g", "start", "Start"),
        Binding("p", "pause", "Pause"),
    ]

    def __init__(self):
        super().__init__()
        self._styles: tuple[str, ...] = ()
        self.control: RunControl | None = None
        self.report: RunReport | None = None
        self.error: str | None = None
        self.last_event: dict | None = None
        self.events_seen = 0
        self._last_update = 0.0
        self._l_content: list[float] = []

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="run-options", classes="options"):
            yield Label("style", classes="opt-label")
            styles = self._styles = self.learned_styles()
            yield Select([(s, s) for s in styles], value="nervous" if "nervous" in styles else styles[0],
                         allow_blank=False, id="style", compact=True)
            yield Label("arch", classes="opt-label")
            yield Select([(a, a) for a in ARCHS], value="dqn", allow_blank=False, id="arch", compact=True)
            yield Label("arm", classes="opt-label")
            yield Select([(b, b) for b in BACKENDS], value="sim", allow_blank=False, id="backend", compact=True)
            yield Label("clock", classes="opt-label")
            yield Select([("stepped", "stepped"), ("real time", "realtime")], value="stepped", allow_blank=False,
                         id="clock", compact=True)
        yield Static(id="run-models", classes="provenance")
        with Horizontal(id="run-body"):
            yield CanvasView(id="run-canvas")
            with Vertical(id="run-side"):
                yield Static("Arm joints (deg)", classes="panel-title")
                yield Static(id="joints")
                yield Static("Q-values at the state acted on", classes="panel-title")
                yield DataTable(id="qvalues", show_cursor=False)
                yield Static(id="losses")
                yield Sparkline([], id="loss-curve")
        yield Static("g start, p pause, e E-STOP, ? all keys", id="run-status")
        yield Footer()

    def on_mount(self) -> None:
        self.app.live_screens["run"] = self
        q = self.query_one("#qvalues", DataTable)
        q.add_columns("action", "q_C", "q_G")
        self._clear_panels()
        self.show_models()

    def on_select_changed(self, event: Select.Changed) -> None:
        self.show_models()

    @staticmethod
    def learned_styles() -> tuple[str, ...]:
        return behaviour_choices("grid", styles_only=True, learned_only=True) or ("nervous",)

    def on_screen_resume(self) -> None:
        """Coming back to Run: a style learned meanwhile (Train's l, or ``styles learn``) is in the list."""
        self._styles = refresh_select(self.query_one("#style", Select), self._styles, self.learned_styles(), "nervous")

    def show_models(self) -> None:
        cfg = self.config()
        lines = [provenance_line("content net", SCENARIO, "content", cfg.arch, cfg.content_model, cfg.shipped),
                 provenance_line("style net", SCENARIO, cfg.style, cfg.arch, cfg.style_model, cfg.shipped)]
        self.query_one("#run-models", Static).update("\n".join(lines))

    def _clear_panels(self) -> None:
        """An empty grid and empty panels: the previous run's never stay when a new one starts."""
        env = GridPaintEnv()
        env.reset()
        self.query_one("#run-canvas", CanvasView).show_env(env)
        self.query_one("#joints", Static).update("-")
        self.query_one("#qvalues", DataTable).clear()
        self.query_one("#losses", Static).update("")
        self.query_one("#loss-curve", Sparkline).data = []

    def status(self, text: str) -> None:
        self.query_one("#run-status", Static).update(text)

    @property
    def running(self) -> bool:
        return self.control is not None and self.report is None and self.error is None

    # --------------------------------------------------------------- actions

    def config(self) -> RunConfig:
        fields: dict[str, Any] = dict(style=str(self.query_one("#style", Select).value), arch=str(self.query_one("#arch", Select).value),
                      backend=str(self.query_one("#backend", Select).value),
                      realtime=self.query_one("#clock", Select).value == "realtime")
        fields.update(self.app.run_defaults)
        return RunConfig(**fields)

    def action_start(self):
        if self.running:
            self.status("a run is on the arm already: p pauses it, e stops it")
            return None
        self.report, self.error, self.last_event, self.events_seen = None, None, None, 0
        self._l_content = []
        self._clear_panels()
        self.control = RunControl()
        self.app.arm_enabled("Run", self.control.estop, self._estop_report)
        cfg = self.config()
        self.show_models()
        self.status(f"running {cfg.style}/{cfg.arch} on {cfg.backend} ...")
        return self._run(cfg, self.control)

    def action_pause(self) -> None:
        if not self.running:
            self.status("no run to pause: g starts one")
            return
        if self.control.paused:
            self.control.resume()
            self.status("resumed")
        else:
            self.control.pause()
            self.status("paused (p resumes)")

    def _estop_report(self) -> None:
        """After the app's e-stop halted the arm: the worker ends the episode and writes the folder."""
        if self.running:
            self.status("E-STOP: arm stopped and disabled; writing the partial run folder ...")

    # ------------------------------------------------------------ app exit

    def quit_blockers(self) -> list[str]:
        return ["a run is on the arm"] if self.running else []

    def prepare_quit(self) -> None:
        if self.running:
            self.control.estop()

    # ---------------------------------------------------------------- worker

    @work(thread=True, exclusive=True, group="run")
    def _run(self, cfg: RunConfig, control: RunControl) -> None:
        try:
            label = f"{cfg.style}/{cfg.arch}"
            report = run(cfg, control=control, on_step=self._on_step,
                         on_strength=lambda done, total, value: self._on_strength(label, done, total, value))
        except Exception as exc:  # noqa: BLE001 - shown on screen
            self.app.call_from_thread(self._failed, f"{type(exc).__name__}: {exc}")
            return
        self.app.call_from_thread(self._finished, report)

    def _on_strength(self, label: str, done: int, total: int, value: float) -> None:
        """Worker thread: the strength rule is searching this pair (once per pair of nets; then stored)."""
        self.app.call_from_thread(self.status, f"choosing the style strength for {label}: "
                                               f"{done} of {total} validation episodes (value {value:g}) ...")

    def _failed(self, error: str) -> None:
        self.error = error
        self.app.arm_released("Run")
        self.status(f"run did not start: {error}")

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
        self.app.arm_released("Run")
        if self.last_event is not None:
            self._show(self.last_event)
        s = report.summary
        strength = s.get("strength") or {}
        self.status(f"{s['status']}: {s['steps']} steps, win {s['win']}, partial win {s['partial_win']}, "
                    f"nervous moves {s['nervous_moves']}" + (f" ({s['cause']})" if s["cause"] else "")
                    + (f", {strength['knob']} {strength['value']:g} ({strength['source']})"
                       if strength.get("knob") else "")
                    + f"\nrun folder: {s['run_dir']}")

    def _show(self, ev: dict) -> None:
        self.query_one("#run-canvas", CanvasView).show_grid(ev["painted"], ev["row"], ev["col"], ev["target"])
        if ev["joint_position_rad"] is not None:
            self.query_one("#joints", Static).update("\n".join(
                f"{name:<22}{math.degrees(float(q)):8.2f}" for name, q in zip(ev["joint_names"], ev["joint_position_rad"])))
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
