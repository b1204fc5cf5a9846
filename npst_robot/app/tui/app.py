"""The terminal UI's app: five screens as modes (keys 1-5), shared settings.

App-wide keys: ``q`` quits (asking first while a training, a run or a replay
is going; an unfinished Record episode is saved marked interrupted), ``?`` /
F1 lists every key of the current screen, ``e`` is the e-stop on every screen
while any arm is enabled (the arms are halted where the key arrives, in the
input thread, ahead of the UI's queue; the screens then report it), Ctrl+P
opens the command palette, which holds the app's own commands as well as
Textual's.
"""

from __future__ import annotations

import threading
import time
from functools import partial
from pathlib import Path
from typing import Callable, Iterable

from textual import events
from textual.app import App, SystemCommand
from textual.binding import Binding
from textual.screen import Screen

from npst_robot.app.tui.episodes_screen import EpisodesScreen
from npst_robot.app.tui.record_screen import RecordScreen
from npst_robot.app.tui.results_screen import ResultsScreen
from npst_robot.app.tui.run_screen import RunScreen
from npst_robot.app.tui.train_screen import TrainScreen
from npst_robot.app.tui.widgets import ConfirmScreen, HelpScreen, ModeScreen

#: (title, help, mode, action on that screen) for the command palette.
PALETTE = (
    ("Record: new episode", "start recording an episode (Record screen, n)", "record", "new_episode"),
    ("Record: save episode", "save the episode (Record screen, s)", "record", "save"),
    ("Record: discard episode", "throw the episode away, after asking (Record screen, d)", "record", "discard"),
    ("Record: replay the last saved episode", "play it on the arm (Record screen, r)", "record", "replay"),
    ("Record: trash the last saved episode", "after asking; restorable (Record screen, x)", "record", "drop_last"),
    ("Record: record the last saved episode again", "trash it after asking, then record with its seed "
     "(Record screen, a)", "record", "again"),
    ("Record: new style", "register a style of your own (name, description), then record its demos "
     "(Record screen, w)", "record", "new_style"),
    ("Switch scenario", "choose grid or catch (Record screen)", "record", "choose('scenario')"),
    ("Switch behaviour", "choose content or a registered style (Record screen)", "record", "choose('behaviour')"),
    ("Switch backend", "choose no arm or an arm backend (Record screen)", "record", "choose('backend')"),
    ("Train IRL", "learn a reward from the demo set (Train screen, i)", "train", "irl"),
    ("Train net", "train a Q-network on the reward (Train screen, t)", "train", "train"),
    ("Train: learn a style", "the chosen style's reward and net, as `styles learn` (Train screen, l)", "train",
     "learn_style"),
    ("Cancel training", "stop the running job (Train screen, c)", "train", "cancel"),
    ("Run style on the arm", "NPST live on the chosen backend (Run screen, g)", "run", "start"),
    ("Pause or resume the run", "between steps (Run screen, p)", "run", "pause"),
    ("Open results", "evaluation tables and runs (Results screen, 4)", "results", None),
    ("Browse episodes", "the episodes of a demo set: replay, trash, restore (Episodes screen, 5)", "episodes", None),
    ("Episodes: replay the selected episode", "step by step on the env picture (Episodes screen, Enter)",
     "episodes", "play"),
    ("Episodes: pause or resume the replay", "between steps (Episodes screen, space)", "episodes", "pause"),
    ("Episodes: trash the selected episode", "after asking; restorable (Episodes screen, x)", "episodes", "trash"),
    ("Episodes: restore the newest trashed episode", "of the folder shown (Episodes screen, u)", "episodes",
     "restore"),
    ("Results: load the newest evaluation", "the newest saved evaluation report (Results screen, l)", "results",
     "load"),
    ("Results: evaluate the vanilla nets", "evaluate and save the table (Results screen, v)", "results", "vanilla"),
    ("Results: refresh the runs", "read the run folders again (Results screen, f)", "results", "refresh_runs"),
    ("Results: replay the selected run", "play its trace on the arm (Results screen, r)", "results", "replay"),
)


#: Screen actions that are keys, not commands (a direction each): the only bindings not in PALETTE.
KEYS_ONLY = ("move", "step")


class NpstApp(App):
    """``npst-robot tui``.

    ``demo_root``: demo folder root for the Record screen (default data/demos).
    ``run_defaults``: extra :class:`RunConfig` fields for the Run screen (model
    paths, output folder, ...). ``sim_clock``: the Record screen's sim clock.
    ``catch_tick_s``: how often the ball falls when recording catch. ``runs_root``: where
    the Train screen writes and the Results screen reads (default runs/). ``replay_tick_s``: how often
    the Episodes screen's replay steps.
    """

    TITLE = "npst-robot"
    SUB_TITLE = "Neural Policy Style Transfer on TEO's right arm"
    CSS_PATH = "app.tcss"
    MODES = {"record": RecordScreen, "train": TrainScreen, "run": RunScreen, "results": ResultsScreen,
             "episodes": EpisodesScreen}
    VERTICAL_BREAKPOINTS = [(0, "-short"), (30, "-tall")]
    BINDINGS = [
        Binding("q", "quit", "Quit"),
        Binding("question_mark,f1", "help", "Help", key_display="?"),
        Binding("e", "estop", "E-STOP", priority=True),
        Binding("1", "switch_mode('record')", "Record", show=False),
        Binding("2", "switch_mode('train')", "Train", show=False),
        Binding("3", "switch_mode('run')", "Run", show=False),
        Binding("4", "switch_mode('results')", "Results", show=False),
        Binding("5", "switch_mode('episodes')", "Episodes", show=False),
        Binding("escape", "close_panels", "Close the keys panel", show=False),
    ]

    def __init__(self, demo_root: Path | None = None, first_screen: str = "record", run_defaults: dict | None = None,
                 sim_clock: str = "stepped", catch_tick_s: float = 0.25, runs_root: Path | None = None,
                 replay_tick_s: float = 0.15):
        super().__init__()
        self.demo_root = Path(demo_root) if demo_root is not None else None
        self.first_screen = first_screen
        self.run_defaults = dict(run_defaults or {})
        self.sim_clock = sim_clock
        self.catch_tick_s = float(catch_tick_s)
        self.replay_tick_s = float(replay_tick_s)
        self.runs_root = Path(runs_root) if runs_root is not None else None
        #: The screens made so far, by mode name (they register themselves on mount).
        self.live_screens: dict[str, ModeScreen] = {}
        #: Enabled arms: name -> (halt: stops and disables it now, any thread; report: says so, UI thread).
        self.enabled_arms: dict[str, tuple[Callable[[], None], Callable[[], None] | None]] = {}
        #: The last e-stop: when its key arrived, when every arm was halted, which arms (monotonic seconds).
        self.last_estop: dict | None = None
        self._halted_for_key = False
        #: True once the e-stop watches the input where keys arrive (:meth:`_watch_input_for_estop`).
        self.estop_at_input = False
        self._estop_lock = threading.RLock()
        #: What the user must read after the UI has closed (an episode rescued on quit): printed by `npst-robot tui`.
        self.exit_notes: list[str] = []

    # ------------------------------------------------------------ the e-stop

    def on_mount(self) -> None:
        self._watch_input_for_estop()
        self.switch_mode(self.first_screen)

    def _watch_input_for_estop(self) -> None:
        """Halt the arms where the ``e`` key arrives (the driver's input thread), ahead of the UI's queue.

        A busy UI (a redraw, a table update, a loaded machine) then never delays the e-stop; the
        binding that follows only reports it on screen.

        Textual has no public hook for keys before its message queue, so this is the one place
        that uses its private API (the app's ``_driver`` and the driver's ``send_message``, which
        every driver and the test pilot deliver keys through). On a Textual without them the
        binding alone stops the arms and ``estop_at_input`` stays False;
        tests/app/test_tui_flows.py fails on such a Textual.
        """
        driver = getattr(self, "_driver", None)
        forward = getattr(driver, "send_message", None)
        if not callable(forward):
            return

        def send_message(message) -> None:
            if isinstance(message, events.Key) and message.key == "e":
                self._halt_from_input(message.time)
            forward(message)

        driver.send_message = send_message
        self.estop_at_input = True

    def _halt_from_input(self, key_time: float) -> None:
        with self._estop_lock:
            if not self.enabled_arms:
                return
            try:
                focused = self.focused
                if focused is not None and focused.check_consume_key("e", "e"):
                    return  # typed into a text box (the palette's search): the UI handles it
            except Exception:  # noqa: BLE001 - the screen stack may be changing: halt anyway
                pass
            self._halt_all(key_time)
            self._halted_for_key = True

    def _halt_all(self, key_time: float) -> None:
        names = list(self.enabled_arms)
        for name in names:
            halt, _ = self.enabled_arms.get(name, (None, None))
            if halt is not None:
                halt()
        self.last_estop = {"key_time": key_time, "halted_at": time.monotonic(), "arms": names}

    def arm_enabled(self, name: str, halt: Callable[[], None], report: Callable[[], None] | None = None) -> None:
        """A screen has an enabled arm: ``halt()`` stops and disables it at once and may be called from
        any thread; ``report()`` then says so on the screen (UI thread)."""
        with self._estop_lock:
            self.enabled_arms[name] = (halt, report)

    def arm_released(self, name: str) -> None:
        with self._estop_lock:
            self.enabled_arms.pop(name, None)

    def action_estop(self) -> None:
        """Stop and disable every enabled arm now (done already where the key arrived), and say so."""
        with self._estop_lock:
            if not self._halted_for_key:
                self._halt_all(time.monotonic())
            self._halted_for_key = False
            names = list(self.last_estop["arms"]) if self.last_estop else []
            reports = [self.enabled_arms[n][1] for n in names if n in self.enabled_arms]
        for report in reports:
            if report is not None:
                report()
        if names:
            self.notify(f"E-STOP: the arm of {', '.join(names)} is stopped and disabled", severity="error",
                        timeout=6)
        else:
            self.notify("E-STOP: no arm is enabled, nothing to stop", timeout=3)

    # ------------------------------------------------------------------ quit

    async def action_quit(self) -> None:
        """Quit; ask first while a job runs. An unfinished episode is saved marked interrupted."""
        if isinstance(self.screen, ConfirmScreen):
            return  # already asking
        busy = [text for s in self.live_screens.values() for text in s.quit_blockers()]
        if not busy:
            await self._quit_now()
            return

        async def answered(yes: bool | None) -> None:
            if yes:
                await self._quit_now()

        self.push_screen(ConfirmScreen("Quit while " + "; ".join(busy) + "?\n\nQuitting stops it: a run is "
                                       "e-stopped and its partial folder written, a training is cancelled "
                                       "(its partial model is marked cancelled).", yes="Quit", no="Stay"),
                         answered)

    async def _quit_now(self) -> None:
        for s in self.live_screens.values():
            s.prepare_quit()
        await self.workers.wait_for_complete()
        for s in self.live_screens.values():
            s.keep_work()
        self.exit()

    # ------------------------------------------------------- help and palette

    def action_help(self) -> None:
        screen = self.screen
        if isinstance(screen, HelpScreen):
            return
        rows, seen = [], set()
        for key, active in screen.active_bindings.items():
            b = active.binding
            if not b.description or b.action in seen:
                continue
            seen.add(b.action)
            rows.append((b.key_display or self.get_key_display(b), b.description))
        rows.append(("ctrl+p", "command palette: every command of the app, by name"))
        self.push_screen(HelpScreen(f"Keys of the {type(screen).__name__.removesuffix('Screen')} screen", rows))

    def action_close_panels(self) -> None:
        if self.screen.query("HelpPanel"):
            self.action_hide_help_panel()

    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        yield from super().get_system_commands(screen)
        yield SystemCommand("E-stop", "stop and disable every enabled arm now (e)", self.action_estop)
        yield SystemCommand("Help: keys of this screen", "every key of the current screen (?)", self.action_help)
        for title, help_text, mode, action in PALETTE:
            yield SystemCommand(title, help_text, partial(self.run_on, mode, action))

    async def run_on(self, mode: str, action: str | None) -> None:
        """Switch to ``mode`` and run ``action`` on its screen."""
        if self.current_mode != mode:
            await self.switch_mode(mode)
        if action:
            await self.screen.run_action(action)
