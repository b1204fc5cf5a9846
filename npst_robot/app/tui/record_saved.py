"""The Record screen's actions on its last saved episode: trash it (``x``), record it again with the same
seed (``a``, trash first, both after asking; ``npst-robot demos restore`` or the Episodes screen's ``u``
bring it back), and replay it on the chosen arm (``r``; sim when none is chosen) with the screen's live view.

:class:`SavedEpisodeActions` is mixed into :class:`~npst_robot.app.tui.record_screen.RecordScreen`, whose
state (``last_saved``, ``set_dir``, ``busy``, ``recorder``, ``env``, ``replay_control``) it uses.
"""

from __future__ import annotations

from pathlib import Path

from textual import work
from textual.widgets import Static

from npst_robot.app.tui.record_arm import NO_ARM, RecordParts, joints_line
from npst_robot.app.tui.widgets import CanvasView, ConfirmScreen


class SavedEpisodeActions(RecordParts):
    """``x``, ``a`` and ``r`` of the Record screen (see the module's docstring)."""

    def action_drop_last(self) -> None:
        self._ask_drop(again=False)

    def action_again(self) -> None:
        self._ask_drop(again=True)

    def _ask_drop(self, again: bool) -> None:
        from npst_robot.envs.demos import DemoError, load_episode

        if self.busy or self._unsaved() or self.replay_control is not None:
            self.status("save or discard the episode in progress first" if self._unsaved() else "busy: wait")
            return
        path = self.last_saved if self.last_saved is not None and self.last_saved.exists() else self._newest_episode()
        if path is None:
            self.status(f"no saved episode in {self.set_dir}")
            return
        try:
            ep = load_episode(path)
        except DemoError as exc:
            self.status(f"cannot read {path.name}: {exc}")
            return
        then = " and record it again with the same seed" if again else ""
        self.app.push_screen(ConfirmScreen(f"Move {path.name} ({ep.scenario}/{ep.behaviour}, {ep.length} steps) to "
                                           f"the trash{then}? `npst-robot demos restore` brings it back.",
                                           yes="Trash it", no="Keep it"),
                             lambda yes: self._drop_last(path, ep.seed, again) if yes else self.status("kept"))

    def _drop_last(self, path: Path, seed: int, again: bool) -> None:
        from npst_robot.envs.demo_tools import trash_episode
        from npst_robot.envs.demos import DemoError

        try:
            entry = trash_episode(path)
        except (DemoError, OSError) as exc:
            self.status(f"not moved: {exc}")
            return
        if self.last_saved == path:
            self.last_saved = None
        self.refresh_count()
        self.status(f"moved {path.name} to the trash ({entry.id})")
        if again:
            self._new_episode(seed=seed)

    def action_replay(self) -> None:
        path = self.last_saved or self._newest_episode()
        if path is None:
            self.status(f"nothing to replay: no saved episode in {self.set_dir}")
            return
        refused = self.start_replay(path, self.backend if self.backend != NO_ARM else "sim")
        if refused:
            self.status(refused)

    def start_replay(self, path: Path, backend: str) -> str | None:
        """Replay a demo file or a run folder on ``backend`` with this screen's live view; why not, or None."""
        if self.busy or self.replay_control is not None:
            return "busy: wait for the arm to finish"
        if self.recorder is not None and self.env is not None:
            return "save or discard the episode on the arm before replaying"
        from npst_robot.app.pipeline.run import RunControl

        self.replay_control = RunControl()
        self.replay_report = None
        self.app.arm_enabled("Record replay", self.replay_control.estop)
        self.status(f"replaying {path} on the {backend} arm ...")
        self._replay(path, backend, self.replay_control)
        return None

    def _newest_episode(self) -> Path | None:
        d = self.set_dir
        files = sorted(d.glob("episode_*.json")) if d.exists() else []
        return files[-1] if files else None

    @work(thread=True, exclusive=True, group="record-replay")
    def _replay(self, path: Path, backend: str, control) -> None:
        from npst_robot.app.pipeline.replay import replay_file
        from npst_robot.control.rig import RigConfig

        def on_step(ev):
            self.app.call_from_thread(self._replay_step, ev)

        try:
            report = replay_file(path, RigConfig(backend=backend, realtime=self.app.sim_clock == "realtime"),
                                 control=control, on_step=on_step)
            text = (f"replay {report.status}: {report.matches} of {report.steps} steps reached their recorded cell"
                    + (f" ({report.cause})" if report.cause else "") + f" | {path}")
        except Exception as exc:  # noqa: BLE001 - shown on screen (a bad file, a backend that cannot open)
            report, text = None, f"replay did not start: {type(exc).__name__}: {exc}"
        self.app.call_from_thread(self._replay_done, report, text)

    def _replay_step(self, ev: dict) -> None:
        canvas = self.query_one("#record-canvas", CanvasView)
        canvas.show_grid(ev["painted"], ev["row"], ev["col"], ev["target"], ev["start"])
        self.query_one("#record-arm", Static).update(
            f"replay step {ev['step']}: reached {tuple(ev['reached_cell'])}, recorded {tuple(ev['recorded_cell'])}\n"
            "joints (deg):\n" + joints_line(ev["joint_names"], ev["joint_position_rad"]))

    def _replay_done(self, report, text: str) -> None:
        self.replay_report = report
        self.replay_control = None
        self.app.arm_released("Record replay")
        self.status(text)
