"""Record screen: play a scenario by keyboard and save demonstrations.

Grid: one move per arrow key. Catch: the ball falls one row every
``catch_tick_s`` (a timer); the arrows move the paddle on the next tick.
Backend ``none`` plays the bare env; ``sim``/``yarp``/``can`` play the
embodied grid env (every move is an arm move, run in a worker so the UI
stays live; keys pressed during a move are dropped). Each finished episode
is saved (s) or discarded (d); an unfinished one left when the app closes is
saved marked interrupted.
"""

from __future__ import annotations

from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Select, Static

from npst_robot.app.recorder import EpisodeRecorder
from npst_robot.app.tui.widgets import CanvasView
from npst_robot.envs.demos import demo_set_dir, user_demo_set_dir
from npst_robot.drivers.registry import BACKENDS
from npst_robot.vocab import BEHAVIOURS, SCENARIOS

SET_SIZE = 5
GRID_KEYS = {"up": 0, "down": 1, "left": 2, "right": 3}
CATCH_KEYS = {"left": 1, "right": 2}


def _options(values):
    return [(v, v) for v in values]


class RecordScreen(Screen):
    CSS_PATH = "record_screen.tcss"
    BINDINGS = [
        Binding("n", "new_episode", "New episode"),
        Binding("s", "save", "Save"),
        Binding("d", "discard", "Discard"),
        Binding("up", "move('up')", "Up", show=False),
        Binding("down", "move('down')", "Down", show=False),
        Binding("left", "move('left')", "Left", show=False),
        Binding("right", "move('right')", "Right", show=False),
    ]

    def __init__(self):
        super().__init__()
        self.recorder: EpisodeRecorder | None = None
        self.env = None
        self.busy = False
        self.pending_catch_action = 0
        self._timer = None
        self.last_saved: Path | None = None

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="record-options"):
            yield Select(_options(sorted(SCENARIOS, key=lambda s: s != "grid")), value="grid", allow_blank=False, id="scenario")
            yield Select(_options(list(BEHAVIOURS)), value="content", allow_blank=False, id="behaviour")
            yield Select(_options(["none", *BACKENDS]), value="none", allow_blank=False, id="backend")
        with Horizontal(id="record-body"):
            yield CanvasView(id="record-canvas")
            with Vertical(id="record-side"):
                yield Static(id="record-count")
                yield Static("n: new episode   arrows: play   s: save   d: discard", id="record-help")
                yield Static(id="record-status")
        yield Footer()

    def on_mount(self) -> None:
        self.refresh_count()

    # ------------------------------------------------------------ selections

    @property
    def scenario(self) -> str:
        return str(self.query_one("#scenario", Select).value)

    @property
    def behaviour(self) -> str:
        return str(self.query_one("#behaviour", Select).value)

    @property
    def backend(self) -> str:
        return str(self.query_one("#backend", Select).value)

    @property
    def set_dir(self) -> Path:
        if self.app.demo_root is None:  # recordings go to runs/demos/, apart from the shipped data/demos/
            return user_demo_set_dir(self.scenario, self.behaviour)
        return demo_set_dir(self.scenario, self.behaviour, self.app.demo_root)

    def existing(self) -> int:
        d = self.set_dir
        return len(list(d.glob("episode_*.json"))) if d.exists() else 0

    def refresh_count(self) -> None:
        n = self.existing()
        self.query_one("#record-count", Static).update(
            f"{self.scenario}/{self.behaviour}: {n} of {SET_SIZE} episodes in {self.set_dir}")

    def on_select_changed(self, event: Select.Changed) -> None:
        self.refresh_count()

    def status(self, text: str) -> None:
        self.query_one("#record-status", Static).update(text)

    # -------------------------------------------------------------- episodes

    def action_new_episode(self) -> None:
        if self.busy:
            return
        self._drop_episode()
        if self.backend != "none" and self.scenario != "grid":
            self.status("the arm backends drive the grid scenario only; choose backend none for catch")
            return
        self.query_one("#record-canvas", CanvasView).focus()
        self._start_episode(self.scenario, self.behaviour, self.backend, self.existing())

    @work(thread=True, exclusive=True, group="record")
    def _start_episode(self, scenario: str, behaviour: str, backend: str, seed: int) -> None:
        self.busy = True
        try:
            env = None
            if backend != "none":
                from npst_robot.app.pipeline.embodied import open_embodied
                from npst_robot.control.rig import RigConfig

                self.app.call_from_thread(self.status, f"opening the {backend} arm ...")
                env = open_embodied(RigConfig(backend=backend, realtime=self.app.sim_clock == "realtime"))
            rec = EpisodeRecorder(scenario, behaviour, seed, recorder="tui", env=env,
                                  extra={"backend": backend})
            rec.reset()
        except Exception as exc:  # noqa: BLE001 - shown, not raised: the UI stays up
            self.busy = False
            self.app.call_from_thread(self.status, f"cannot start: {type(exc).__name__}: {exc}")
            return
        # published on the UI thread, so a key pressed right after the start is never lost
        self.app.call_from_thread(self._started, env, rec)

    def _started(self, env, rec: EpisodeRecorder) -> None:
        self.env, self.recorder = env, rec
        self.busy = False
        self._show(f"recording {self.recorder.scenario}/{self.recorder.behaviour} (seed {self.recorder.seed})")
        if rec.scenario == "catch":
            self.pending_catch_action = 0
            self._timer = self.set_interval(self.app.catch_tick_s, self._catch_tick)

    def _show(self, text: str) -> None:
        if self.recorder is not None:
            self.query_one("#record-canvas", CanvasView).show_env(self.recorder.env)
            if self.recorder.done:
                text += f" | episode over after {self.recorder.length} steps: s save, d discard"
        self.status(text)

    def action_move(self, key: str) -> None:
        rec = self.recorder
        if rec is None or rec.done or self.busy:
            return
        if rec.scenario == "catch":
            self.pending_catch_action = CATCH_KEYS.get(key, 0)
            return
        if self.env is None:
            rec.step(GRID_KEYS[key])
            self._show(f"step {rec.length}")
        else:
            self.busy = True
            self._arm_step(GRID_KEYS[key])

    @work(thread=True, exclusive=True, group="record")
    def _arm_step(self, action: int) -> None:
        try:
            self.recorder.step(action)
            text = f"step {self.recorder.length}"
        except Exception as exc:  # noqa: BLE001 - a backend failure ends the episode, steps kept
            text = f"arm stopped: {exc}; s keeps the {self.recorder.length} steps (interrupted)"
        self.busy = False
        self.app.call_from_thread(self._show, text)

    def _catch_tick(self) -> None:
        rec = self.recorder
        if rec is None or rec.done:
            self._stop_timer()
            return
        rec.step(self.pending_catch_action)
        self.pending_catch_action = 0
        self._show(f"step {rec.length}")
        if rec.done:
            self._stop_timer()

    def _stop_timer(self) -> None:
        if self._timer is not None:
            self._timer.stop()
            self._timer = None

    def action_save(self) -> None:
        rec = self.recorder
        if rec is None or self.busy or rec.length == 0:
            self.status("nothing to save")
            return
        self._stop_timer()
        try:
            self.last_saved = rec.save(directory=self.set_dir, interrupted=not rec.done)
        except (ValueError, OSError) as exc:
            self.status(f"not saved: {exc}")
            return
        self._close_env()
        self.recorder = None
        self.refresh_count()
        self.status(f"saved {self.last_saved}")

    def action_discard(self) -> None:
        if self.busy:
            return
        self._drop_episode()
        self.status("episode discarded")

    def _drop_episode(self) -> None:
        self._stop_timer()
        if self.recorder is not None:
            self.recorder.discard()
        self.recorder = None
        self._close_env()

    def _close_env(self) -> None:
        if self.env is not None:
            self.env.stop_arm()
            self.env.close()
        self.env = None

    def on_unmount(self) -> None:
        """Closing mid-episode keeps what was recorded (marked interrupted)."""
        self._stop_timer()
        rec = self.recorder
        if rec is not None and rec.length and not self.busy:
            try:
                rec.save(directory=self.set_dir, interrupted=not rec.done)
            except (ValueError, OSError):
                pass
        self._close_env()
