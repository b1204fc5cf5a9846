"""Pause, resume and e-stop a run from another thread (the TUI's Run screen and its replays):
:class:`RunControl`, checked by the run between steps."""

from __future__ import annotations

import threading

from npst_robot.control.rig import halt

#: The cause a run stopped by :meth:`RunControl.estop` reports.
ESTOP_CAUSE = "e-stop: the arm was stopped and disabled on request"


class RunStopped(RuntimeError):
    """Raised inside the episode when the run was e-stopped."""


class RunControl:
    """Pause, resume and e-stop a run from another thread (the TUI)."""

    def __init__(self):
        self._running = threading.Event()
        self._running.set()
        self.estopped = False
        self.arm = None
        self._lock = threading.Lock()

    @property
    def paused(self) -> bool:
        return not self._running.is_set()

    def pause(self) -> None:
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    def attach(self, arm) -> None:
        with self._lock:
            self.arm = arm
            if self.estopped:
                halt(arm)

    def estop(self) -> None:
        """Stop the arm now and disable it; the episode ends at the current move."""
        with self._lock:
            self.estopped = True
            if self.arm is not None:
                halt(self.arm)
        self._running.set()

    def checkpoint(self) -> None:
        """Between steps: wait while paused; raise :class:`RunStopped` after an e-stop."""
        while not self._running.wait(0.1):
            pass
        if self.estopped:
            raise RunStopped("e-stop")


__all__ = ["ESTOP_CAUSE", "RunControl", "RunStopped"]
