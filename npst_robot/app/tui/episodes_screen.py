"""Episodes screen: browse a demonstration set, replay an episode step by step, trash and restore.

The table lists the episodes of the chosen scenario, behaviour and source (yours:
``runs/demos/`` or the app's demo root; shipped: ``data/demos/``, read-only) with their
length, outcome (grid: win / partial / -, catch: caught / missed; "cut short" when the
recorder marked it) and recorder. Enter replays the selected episode on the env picture,
one step every ``app.replay_tick_s``; space pauses and resumes, ``,`` and ``.`` step
back and forward. ``x`` moves the selected episode to the trash after asking;
``u`` restores the newest trashed episode of this folder.
"""

from __future__ import annotations

from pathlib import Path

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Footer, Header, Label, Select, Static

from npst_robot.app.tui.widgets import CanvasView, ConfirmScreen, ModeScreen, behaviour_choices
from npst_robot.envs import make_env
from npst_robot.envs.demos import DemoError, Episode, demo_set_dir, is_interrupted, load_episode, \
    user_demo_set_dir
from npst_robot.envs.metrics import episode_metrics
from npst_robot.vocab import SCENARIOS

SOURCES = [("yours", "user"), ("shipped", "shipped")]
HEADERS = ("episode", "steps", "outcome", "recorder")


def outcome(ep: Episode) -> str:
    m = episode_metrics(ep.scenario, ep.states)
    if is_interrupted(ep):
        return "cut short"
    if ep.scenario == "grid":
        return "win" if m["win"] else ("partial" if m["partial_win"] else "-")
    return "caught" if m["win"] else "missed"


class EpisodesScreen(ModeScreen):
    CSS_PATH = "episodes_screen.tcss"
    AUTO_FOCUS = "#episodes-table"  # the arrows move through the episodes; Tab reaches the selects
    BINDINGS = [
        Binding("enter", "play", "Replay"),
        Binding("space", "pause", "Pause"),
        Binding("comma", "step(-1)", "Step back", key_display=",", show=False),  # E-STOP stays in the footer
        Binding("full_stop", "step(1)", "Step forward", key_display=".", show=False),
        Binding("x", "trash", "Trash"),
        Binding("u", "restore", "Restore"),
    ]

    def __init__(self):
        super().__init__()
        self.episodes: list[Episode] = []
        self.bad: list[str] = []
        self.current: Episode | None = None
        self.env = None
        self.t = 0
        self._timer = None
        self.trashed: list = []
        """Trash entries made on this screen, newest last (u restores the newest of the shown folder)."""

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="episodes-options", classes="options"):
            yield Label("scenario", classes="opt-label")
            yield Select([(s, s) for s in sorted(SCENARIOS, key=lambda s: s != "grid")], value="grid",
                         allow_blank=False, id="ep-scenario", compact=True)
            yield Label("behaviour", classes="opt-label")
            yield Select([(b, b) for b in behaviour_choices()], value="content", allow_blank=False, id="ep-behaviour",
                         compact=True)
            yield Label("source", classes="opt-label")
            yield Select(SOURCES, value="user", allow_blank=False, id="ep-source", compact=True)
        with Horizontal(id="episodes-body"):
            with Vertical(id="episodes-left"):
                yield DataTable(id="episodes-table", cursor_type="row", zebra_stripes=True)
                yield Static(id="episodes-folder", classes="provenance")
            with Vertical(id="episodes-right"):
                yield CanvasView(id="episodes-canvas")
                yield Static(id="episodes-status")
        yield Footer()

    def on_mount(self) -> None:
        self.app.live_screens["episodes"] = self
        self.query_one("#episodes-table", DataTable).add_columns(*HEADERS)
        self.reload()

    # ------------------------------------------------------------ the list

    @property
    def scenario(self) -> str:
        return str(self.query_one("#ep-scenario", Select).value)

    @property
    def behaviour(self) -> str:
        return str(self.query_one("#ep-behaviour", Select).value)

    @property
    def shipped(self) -> bool:
        return self.query_one("#ep-source", Select).value == "shipped"

    @property
    def folder(self) -> Path:
        if self.shipped:
            return demo_set_dir(self.scenario, self.behaviour)
        if self.app.demo_root is None:
            return user_demo_set_dir(self.scenario, self.behaviour)
        return demo_set_dir(self.scenario, self.behaviour, self.app.demo_root)

    def on_select_changed(self, event: Select.Changed) -> None:
        self.reload()

    def on_screen_resume(self) -> None:
        self.reload()  # the Record screen may have added episodes meanwhile

    def reload(self) -> None:
        self._stop()
        table = self.query_one("#episodes-table", DataTable)
        table.clear()
        self.episodes, self.bad = [], []
        files = sorted(self.folder.glob("episode_*.json")) if self.folder.is_dir() else []
        for f in files:
            try:
                ep = load_episode(f)
            except DemoError:
                self.bad.append(f.name)
                continue
            self.episodes.append(ep)
            table.add_row(f.stem.removeprefix("episode_"), str(ep.length), outcome(ep), ep.recorder[:18], key=f.name)
        note = f"{len(self.episodes)} episodes in {self.folder}" + (" (read-only)" if self.shipped else "")
        if self.bad:
            note += f"; not valid: {', '.join(self.bad)}"
        self.query_one("#episodes-folder", Static).update(note)
        self.status("Enter replays the selected episode" if self.episodes else "no episodes here yet")
        self._preview()

    def _preview(self) -> None:
        env = make_env(self.scenario)
        env.reset(seed=0)
        self.query_one("#episodes-canvas", CanvasView).show_env(env)

    def selected(self) -> Episode | None:
        table = self.query_one("#episodes-table", DataTable)
        if not self.episodes or table.cursor_row is None or not (0 <= table.cursor_row < len(self.episodes)):
            return None
        return self.episodes[table.cursor_row]

    def status(self, text: str) -> None:
        self.query_one("#episodes-status", Static).update(text)

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.action_play()

    # ------------------------------------------------------------ replay

    def action_play(self) -> None:
        ep = self.selected()
        if ep is None:
            self.status("no episode selected")
            return
        self._stop()
        self.current = ep
        self._goto(0)
        self._timer = self.set_interval(self.app.replay_tick_s, self._tick)

    def _goto(self, t: int) -> None:
        """Show the episode's state after ``t`` steps (replayed from its seed)."""
        ep = self.current
        t = max(0, min(ep.length, t))
        if self.env is None or t < self.t:
            if self.env is not None:
                self.env.close()
            self.env = make_env(ep.scenario, **ep.env_kwargs)
            self.env.reset(seed=int(ep.seed))
            self.t = 0
        while self.t < t:
            self.env.step(int(ep.actions[self.t]))
            self.t += 1
        self.query_one("#episodes-canvas", CanvasView).show_env(self.env)
        name = Path(ep.path).name if ep.path else "episode"
        state = tuple(int(v) for v in ep.states[self.t])
        self.status(f"{name}: step {self.t} of {ep.length}, state {state}"
                    + (" | end" if self.t == ep.length else ""))

    def _tick(self) -> None:
        if self.current is None or self.t >= self.current.length:
            self._pause_timer()
            return
        self._goto(self.t + 1)
        if self.t >= self.current.length:
            self._pause_timer()

    def _pause_timer(self) -> None:
        if self._timer is not None:
            self._timer.stop()
            self._timer = None

    def _stop(self) -> None:
        self._pause_timer()
        if self.env is not None:
            self.env.close()
        self.env, self.current, self.t = None, None, 0

    def action_pause(self) -> None:
        if self.current is None:
            self.action_play()
        elif self._timer is not None:
            self._pause_timer()
            self.status(f"paused at step {self.t}: space goes on, ',' and '.' step")
        else:
            if self.t >= self.current.length:
                self._goto(0)
            self._timer = self.set_interval(self.app.replay_tick_s, self._tick)

    def action_step(self, delta: int) -> None:
        if self.current is None:
            ep = self.selected()
            if ep is None:
                return
            self.current = ep
            self._goto(0)
            return
        self._pause_timer()
        self._goto(self.t + int(delta))

    # ------------------------------------------------------------ trash

    def action_trash(self) -> None:
        ep = self.selected()
        if ep is None:
            self.status("no episode selected")
            return
        if self.shipped:
            self.status("the shipped demonstrations are read-only (`npst-robot demos rm --allow-shipped` can)")
            return
        self.app.push_screen(ConfirmScreen(f"Move {Path(ep.path).name} ({ep.length} steps, {outcome(ep)}) to the "
                                           "trash? u brings it back.", yes="Trash it", no="Keep it"),
                             lambda yes: self._trash(ep) if yes else self.status("kept"))

    def _trash(self, ep: Episode) -> None:
        from npst_robot.envs.demo_tools import trash_episode

        try:
            entry = trash_episode(ep.path)
        except (DemoError, OSError) as exc:
            self.status(f"not moved: {exc}")
            return
        self.trashed.append(entry)
        self.reload()
        self.status(f"moved {entry.file} to the trash ({entry.id}); u restores it")

    def action_restore(self) -> None:
        from npst_robot.envs.demo_tools import list_trash, restore_entry

        here = self.folder.resolve()
        try:
            entries = [e for e in list_trash() if e.original.parent == here]
        except DemoError as exc:
            self.status(f"the trash cannot be read: {exc}")
            return
        if not entries:
            self.status("nothing of this folder is in the trash")
            return
        try:
            path = restore_entry(entries[0])
        except (DemoError, OSError) as exc:
            self.status(f"not restored: {exc}")
            return
        self.reload()
        self.status(f"restored {path.name}")

    def on_unmount(self) -> None:
        self._stop()
