"""Recording on an arm: each grid move of the episode is an arm move, run in a worker so the UI stays
live; keys pressed during a move are queued (at most ``QUEUE_MAX``) and played in order; the arm's joints
and reached cell are shown after each move; the e-stop stops and disables it from any thread, and the
steps so far are kept (saved marked interrupted).

:class:`ArmRecording` is mixed into :class:`~npst_robot.app.tui.record_screen.RecordScreen`, whose state
(``recorder``, ``env``, ``busy``, ``estopped``, ``queue``, ``arm_info``) it uses.
"""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import Any

from textual import work
from textual.widgets import Static

from npst_robot.app.recorder import EpisodeRecorder
from npst_robot.app.tui.widgets import ModeScreen

NO_ARM = "none"
QUEUE_MAX = 16


def joints_line(names, q_rad) -> str:
    """One joint a line: name and position in degrees."""
    return "\n".join(f"  {n:<22}{math.degrees(float(q)):8.2f}" for n, q in zip(names, q_rad))


class RecordParts(ModeScreen):
    """What the Record screen's parts (this module's and ``record_saved.py``'s) share: its state, set in
    :meth:`RecordScreen.__init__ <npst_robot.app.tui.record_screen.RecordScreen>`, and the methods it
    defines for them."""

    recorder: EpisodeRecorder | None
    env: Any  # the embodied env while an arm is open, else None
    busy: bool
    estopped: bool
    queue: deque[int]
    arm_info: dict
    last_saved: Path | None
    replay_control: Any
    replay_report: Any

    @property
    def backend(self) -> str:
        raise NotImplementedError

    @property
    def set_dir(self) -> Path:
        raise NotImplementedError

    def status(self, text: str) -> None:
        self.query_one("#record-status", Static).update(text)

    def refresh_count(self) -> None:
        raise NotImplementedError

    def _unsaved(self) -> bool:
        raise NotImplementedError

    def _new_episode(self, seed: int | None = None) -> None:
        raise NotImplementedError

    def _show(self, text: str) -> None:
        raise NotImplementedError


class ArmRecording(RecordParts):
    """The arm side of the Record screen (see the module's docstring)."""

    def _arm_opened(self, env) -> None:
        self.env = env
        self.estopped = False
        self.app.arm_enabled("Record", lambda: self._halt(env), self._halt_report)

    def _show_arm(self) -> None:
        panel = self.query_one("#record-arm", Static)
        rec = self.recorder
        if self.env is None or rec is None:
            panel.update("")
            return
        q = self.arm_info.get("joint_position_rad")
        cell = self.arm_info.get("reached_cell")
        state = "E-STOPPED" if self.estopped else ("moving" if self.busy else "holding")
        lines = [f"arm ({rec.extra.get('backend')}): {state}"
                 + (f", {len(self.queue)} keys queued" if self.queue else "")]
        if cell is not None:
            lines.append(f"reached cell {tuple(int(v) for v in cell)}")
        if q is not None:
            lines.append("joints (deg):\n" + joints_line(self.env.arm.joint_names, q))
        panel.update("\n".join(lines))

    @work(thread=True, exclusive=False, group="record-arm")
    def _arm_step(self, action: int) -> None:
        try:
            info = self.recorder.step(action)[-1]
            self.arm_info = dict(info)
            text, ok = f"step {self.recorder.length}", True
        except Exception as exc:  # noqa: BLE001 - a backend failure ends the episode, steps kept
            if self.estopped:
                text = f"E-STOP: arm stopped and disabled; s keeps the {self.recorder.length} steps (interrupted)"
            else:
                text = f"arm stopped: {exc}; s keeps the {self.recorder.length} steps (interrupted)"
            ok = False
        self.app.call_from_thread(self._step_done, text, ok)

    def _step_done(self, text: str, ok: bool) -> None:
        self.busy = False
        if not ok:
            self.queue.clear()
            self.estopped = True
        self._show(text)
        rec = self.recorder
        if ok and self.queue and rec is not None and not rec.done and not self.estopped:
            self.busy = True
            self._arm_step(self.queue.popleft())
            self._show_arm()
        elif rec is not None and rec.done:
            self.queue.clear()

    def _halt(self, env) -> None:
        """The e-stop, from any thread: stop and disable the arm now (a move in progress fails at its next tick)."""
        from npst_robot.control.rig import halt

        self.estopped = True
        halt(env.arm)

    def _halt_report(self) -> None:
        self.queue.clear()
        if not self.busy:
            self.status("E-STOP: arm stopped and disabled; s keeps the steps (interrupted), d discards")
        self._show_arm()

    def _close_env(self) -> None:
        if self.env is not None:
            self.env.stop_arm()
            self.env.close()
            self.app.arm_released("Record")
        self.env = None
