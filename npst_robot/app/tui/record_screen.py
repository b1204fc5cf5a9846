"""Record screen: play a scenario by keyboard and save demonstrations.

Grid: one move per arrow key. Catch: the ball falls one row every
``catch_tick_s`` (a timer); the arrows move the paddle on the next tick.
Arm ``no arm`` plays the bare env; an arm backend plays the embodied grid env
(``record_arm.py``). Each finished episode is saved (s) or discarded (d, after
asking); ``n`` over an unsaved episode asks too. ``x``, ``a`` and ``r`` act on
the last saved episode (else the folder's newest): trash, record again, replay
(``record_saved.py``). An unfinished episode left when the app quits is saved
marked interrupted. ``w`` registers a new style
(``app/tui/style_dialog.py``, the rule of ``npst-robot styles new``) and makes it
the behaviour to record.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Footer, Header, Label, Select, Static

from npst_robot.app.recorder import EpisodeRecorder
from npst_robot.app.tui.record_arm import NO_ARM, QUEUE_MAX, ArmRecording
from npst_robot.app.tui.record_saved import SavedEpisodeActions
from npst_robot.app.tui.widgets import CanvasView, ConfirmScreen, behaviour_choices, refresh_select
from npst_robot.drivers.registry import BACKENDS
from npst_robot.envs import make_env
from npst_robot.envs.demos import demo_set_dir, user_demo_set_dir
from npst_robot.vocab import SCENARIOS

SET_SIZE = 5
GRID_KEYS = {"up": 0, "down": 1, "left": 2, "right": 3}
CATCH_KEYS = {"left": 1, "right": 2}
#: (label, value) of the arm choice: "no arm" is the bare env.
BACKEND_OPTIONS = [("no arm", NO_ARM), *((b, b) for b in BACKENDS)]


def _options(values):
    return [(v, v) for v in values]


class RecordScreen(SavedEpisodeActions, ArmRecording):
    CSS_PATH = "record_screen.tcss"
    BINDINGS = [
        Binding("n", "new_episode", "New"),
        Binding("s", "save", "Save"),
        Binding("d", "discard", "Discard"),
        Binding("r", "replay", "Replay"),
        Binding("x", "drop_last", "Trash the last saved episode", show=False),  # the footer keeps E-STOP at 80 cols
        Binding("a", "again", "Record the last saved episode again", show=False),
        Binding("w", "new_style", "Register a new style (name, description) and record its demos", show=False),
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
        self.estopped = False
        self.queue: deque[int] = deque()
        self._behaviours: tuple[str, ...] = ()
        self.pending_catch_action = 0
        self._timer = None
        self._episode_dir: Path | None = None
        self.last_saved: Path | None = None
        self.replay_control = None
        self.replay_report = None
        self.arm_info: dict = {}
        """The arm's state after the last move: reached_cell, joint_position_rad."""

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="record-options", classes="options"):
            yield Label("scenario", classes="opt-label")
            yield Select(_options(sorted(SCENARIOS, key=lambda s: s != "grid")), value="grid", allow_blank=False,
                         id="scenario", compact=True)
            yield Label("behaviour", classes="opt-label")
            self._behaviours = behaviour_choices()
            yield Select(_options(list(self._behaviours)), value="content", allow_blank=False, id="behaviour",
                         compact=True)
            yield Label("arm", classes="opt-label")
            yield Select(BACKEND_OPTIONS, value=NO_ARM, allow_blank=False, id="backend", compact=True)
        with Horizontal(id="record-body"):
            yield CanvasView(id="record-canvas")
            with Vertical(id="record-side"):
                yield Static(id="record-count")
                yield Static("n new episode, arrows play, s save, d discard, r replay the last saved "
                             "episode on the arm, x trash it, a record it again, w a new style, ? all keys", id="record-help")
                yield Static(id="record-arm")
                yield Static(id="record-status")
        yield Footer()

    def on_mount(self) -> None:
        self.app.live_screens["record"] = self
        self.refresh_count()
        self._preview()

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

    def next_number(self) -> int:
        """The number the next episode of the set gets (its seed too: catch's ball column follows it)."""
        from npst_robot.envs.demos import next_episode_path

        return int(next_episode_path(self.set_dir).stem.split("_")[1])

    def refresh_count(self) -> None:
        n = self.existing()
        count = f"{n} of {SET_SIZE} episodes" if n <= SET_SIZE else f"{n} episodes (a set needs {SET_SIZE})"
        self.query_one("#record-count", Static).update(f"{self.scenario}/{self.behaviour}: {count} in {self.set_dir}")

    def on_select_changed(self, event: Select.Changed) -> None:
        self.refresh_count()
        if event.select.id == "scenario" and self.recorder is None:
            self._preview()
        elif self.recorder is not None:
            self.status(f"the episode in progress stays {self.recorder.scenario}/{self.recorder.behaviour}; "
                        "s saves it, d discards it")

    def _preview(self) -> None:
        """A fresh frame of the chosen scenario (the old canvas never stays after a switch)."""
        env = make_env(self.scenario)
        env.reset(seed=0)
        self._canvas(env)

    def _canvas(self, env) -> None:
        self.query_one("#record-canvas", CanvasView).show_env(env)

    def action_choose(self, widget_id: str) -> None:
        select = self.query_one(f"#{widget_id}", Select)
        select.focus()
        select.expanded = True

    def action_new_style(self) -> None:
        """The "new style" dialog (``styles new`` for the chosen scenario); the style is then the behaviour."""
        from npst_robot.app.tui.style_dialog import NewStyleScreen

        def registered(name: str | None) -> None:
            if name is None:
                self.status("no style registered")
                return
            select = self.query_one("#behaviour", Select)
            self._behaviours = refresh_select(select, self._behaviours, behaviour_choices(), "content")
            if self.recorder is None:
                select.value = name
                self.status(f"registered style {name!r} ({self.scenario}): n records its first demo")
            else:
                self.status(f"registered style {name!r}; the episode in progress stays "
                            f"{self.recorder.behaviour} (choose {name} after saving or discarding it)")
            self.refresh_count()

        self.app.push_screen(NewStyleScreen(self.scenario), registered)

    # -------------------------------------------------------------- episodes

    def _unsaved(self) -> bool:
        return self.recorder is not None and self.recorder.length > 0

    def action_new_episode(self) -> None:
        if self.busy:
            self.status("busy: wait for the arm to finish its move")
            return
        if self._unsaved():
            self.app.push_screen(ConfirmScreen(
                f"The episode in progress has {self.recorder.length} unsaved steps. Throw them away and "
                "start a new episode?", yes="Throw away", no="Keep it"),
                lambda yes: self._new_episode() if yes else self.status("kept the episode: s saves it"))
            return
        self._new_episode()

    def _new_episode(self, seed: int | None = None) -> None:
        self._drop_episode()
        if self.backend != NO_ARM and self.scenario != "grid":
            self.status("the arms drive the grid scenario only; choose arm 'no arm' for catch")
            return
        self.query_one("#record-canvas", CanvasView).focus()
        self._recover()  # an earlier session's journal becomes an episode before this one is numbered
        self.busy, self.estopped = True, False
        # the folder is chosen once, here (set_dir: the one rule), and the episode is saved into it
        self._start_episode(self.scenario, self.behaviour, self.backend,
                            self.next_number() if seed is None else seed, self.set_dir)

    def _recover(self) -> list:
        """Save the episodes an earlier session left in journals (it died mid-episode), marked interrupted."""
        from npst_robot.app.recorder import recover_journals

        try:
            recovered = recover_journals(self.set_dir)
        except (OSError, ValueError) as exc:
            self.status(f"a journal in {self.set_dir} cannot be recovered: {exc}")
            return []
        if recovered:
            self.app.notify(f"recovered {len(recovered)} episode(s) cut off by a crash: "
                            + ", ".join(p.name for _, p in recovered) + " (marked interrupted)", timeout=8)
            self.refresh_count()
        return recovered

    @work(thread=True, exclusive=True, group="record")
    def _start_episode(self, scenario: str, behaviour: str, backend: str, seed: int, directory: Path) -> None:
        env = None
        try:
            if backend != NO_ARM:
                from npst_robot.app.pipeline.embodied import open_embodied
                from npst_robot.control.rig import RigConfig

                self.app.call_from_thread(self.status, f"opening the {backend} arm ...")
                env = open_embodied(RigConfig(backend=backend, realtime=self.app.sim_clock == "realtime"))
                self.app.call_from_thread(self._arm_opened, env)
            rec = EpisodeRecorder(scenario, behaviour, seed, recorder="tui", env=env,
                                  extra={"backend": backend}, journal_dir=directory)
            _, info = rec.reset()
            self.arm_info = dict(info) if env is not None else {}
        except Exception as exc:  # noqa: BLE001 - shown, not raised: the UI stays up
            self.app.call_from_thread(self._start_failed, env, f"cannot start: {type(exc).__name__}: {exc}")
            return
        # published on the UI thread, so a key pressed right after the start is never lost
        self.app.call_from_thread(self._started, env, rec, directory)

    def _start_failed(self, env, text: str) -> None:
        self.busy = False
        if self.estopped:
            text = "E-STOP: the arm was stopped and disabled on its way to the start cell; n starts again"
        if env is not None:
            self.env = env
            self._close_env()
        self.status(text)

    def _started(self, env, rec: EpisodeRecorder, directory: Path) -> None:
        self.env, self.recorder, self._episode_dir = env, rec, directory
        self.busy = False
        self.queue.clear()
        self._show(f"recording {rec.scenario}/{rec.behaviour} (seed {rec.seed})")
        if rec.scenario == "catch":
            self.pending_catch_action = 0
            self._timer = self.set_interval(self.app.catch_tick_s, self._catch_tick)

    def _show(self, text: str) -> None:
        rec = self.recorder
        if rec is not None:
            self._canvas(rec.env)
            if rec.done:
                text += f" | episode over after {rec.length} steps: s save, d discard"
        self.status(text)
        self._show_arm()

    def action_move(self, key: str) -> None:
        rec = self.recorder
        if rec is None or rec.done:
            return
        if rec.scenario == "catch":
            self.pending_catch_action = CATCH_KEYS.get(key, 0)
            return
        if self.env is None:
            rec.step(GRID_KEYS[key])
            self._show(f"step {rec.length}")
            return
        if self.estopped:
            self.status("the arm is e-stopped: s keeps the steps (interrupted), d discards, n starts again")
            return
        if self.busy:
            if len(self.queue) >= QUEUE_MAX:
                self.status(f"busy: {QUEUE_MAX} keys already queued; this one is dropped")
                return
            self.queue.append(GRID_KEYS[key])
            self._show_arm()
            return
        self.busy = True
        self._arm_step(GRID_KEYS[key])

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
        if self.busy:
            self.status("busy: the arm is moving; save when it has finished")
            return
        if rec is None or rec.length == 0:
            self.status("nothing to save")
            return
        self._stop_timer()
        interrupted = not rec.done
        try:
            self.last_saved = rec.save(directory=self._episode_dir, interrupted=interrupted)
        except (ValueError, OSError) as exc:
            self.status(f"not saved: {exc}")
            return
        self._close_env()
        self.recorder = None
        self.refresh_count()
        self.status(f"saved {self.last_saved}" + (" (marked interrupted: the episode was not over)"
                                                  if interrupted else ""))

    def action_discard(self) -> None:
        if self.busy:
            self.status("busy: the arm is moving; discard when it has finished")
            return
        if not self._unsaved():
            self._drop_episode()
            self.status("nothing to discard")
            return
        self.app.push_screen(ConfirmScreen(f"Discard the episode ({self.recorder.length} steps)? It is not "
                                           "saved.", yes="Discard", no="Keep it"), self._discard_answer)

    def _discard_answer(self, yes: bool | None) -> None:
        if yes:
            self._drop_episode()
            self.status("episode discarded")
        else:
            self.status("kept the episode")

    def _drop_episode(self) -> None:
        self._stop_timer()
        self.queue.clear()
        if self.recorder is not None:
            self.recorder.discard()
        self.recorder = None
        self._close_env()

    # ------------------------------------------------------------ app exit

    def quit_blockers(self) -> list[str]:
        return ["a replay is on the arm"] if self.replay_control is not None else []

    def prepare_quit(self) -> None:
        self._stop_timer()
        self.queue.clear()
        if self.replay_control is not None:
            self.replay_control.estop()

    def keep_work(self) -> None:
        """Quitting keeps what was recorded: an unfinished episode is saved marked interrupted."""
        self._stop_timer()
        rec = self.recorder
        if rec is not None and rec.length and not self.busy:
            from npst_robot.io import write_or_rescue

            steps = rec.length  # saving clears the recorder
            # a demo root that cannot be written never drops the episode: it goes to runs/rescued/ and
            # the note printed after the UI closes says where
            try:
                self.last_saved = write_or_rescue(lambda d: rec.save(directory=d, interrupted=not rec.done),
                                                  self._episode_dir, f"record-{rec.scenario}-{rec.behaviour}")
            except (ValueError, OSError) as exc:
                self.app.exit_notes.append(f"the unsaved {rec.scenario}/{rec.behaviour} episode ({steps} "
                                           f"steps): {exc}")
            self.recorder = None
        elif rec is not None and not rec.length:
            rec.discard()  # a started episode without a step: its journal goes too
        self._close_env()

    def on_unmount(self) -> None:
        self.keep_work()
