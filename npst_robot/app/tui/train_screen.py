"""Train screen: MaxEnt Deep IRL and Q-learning with progress and a live curve.

i runs IRL for the chosen scenario and behaviour (its demo set), t trains the
chosen architecture on that behaviour's reward, c cancels. Both run in a
worker thread (``npst_robot.app.pipeline.train_jobs``); the progress bar and the
curve (feature gap for IRL, episode return for Q-learning) update at most
every ``UPDATE_S``.
"""

from __future__ import annotations

import time

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.screen import Screen
from textual.widgets import Footer, Header, Input, Label, ProgressBar, Select, Sparkline, Static, Switch

from npst_robot.app.pipeline.train_jobs import Cancelled, irl_job, train_job
from npst_robot.vocab import ARCHS, BEHAVIOURS, SCENARIOS

UPDATE_S = 0.2


class TrainScreen(Screen):
    CSS_PATH = "train_screen.tcss"
    BINDINGS = [Binding("i", "irl", "Run IRL"), Binding("t", "train", "Train Q-net"), Binding("c", "cancel", "Cancel")]

    def __init__(self):
        super().__init__()
        self.cancel_requested = False
        self.busy = False
        self.curve: list[float] = []
        self.result_path = None
        self._last = 0.0

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="train-options"):
            yield Select([(s, s) for s in SCENARIOS], value="grid", allow_blank=False, id="t-scenario")
            yield Select([(b, b) for b in BEHAVIOURS], value="content", allow_blank=False,
                         id="t-behaviour")
            yield Select([(a, a) for a in ARCHS], value="dqn", allow_blank=False, id="t-arch")
            yield Select([(p, p) for p in ("fast", "paper")], value="fast", allow_blank=False, id="t-preset")
            yield Input(placeholder="episodes (preset)", id="t-episodes", type="integer")
            yield Label("overwrite", id="t-overwrite-label")
            yield Switch(value=False, id="t-overwrite")
        yield Static("i: IRL   t: train   c: cancel", id="train-help")
        yield ProgressBar(id="train-progress", show_eta=True)
        yield Static(id="train-figures")
        yield Sparkline([], id="train-curve")
        yield Static(id="train-status")
        yield Footer()

    def _value(self, wid: str):
        return self.query_one(f"#{wid}", Select).value

    def status(self, text: str) -> None:
        self.query_one("#train-status", Static).update(text)

    def action_cancel(self) -> None:
        if self.busy:
            self.cancel_requested = True
            self.status("cancelling ...")

    def _begin(self) -> bool:
        if self.busy:
            return False
        self.busy, self.cancel_requested, self.curve, self.result_path = True, False, [], None
        self.query_one("#train-progress", ProgressBar).update(total=None, progress=0)
        return True

    def action_irl(self):
        if not self._begin():
            return None
        return self._irl(str(self._value("t-scenario")), str(self._value("t-behaviour")),
                         str(self._value("t-preset")), self.query_one("#t-overwrite", Switch).value)

    def action_train(self):
        if not self._begin():
            return None
        text = self.query_one("#t-episodes", Input).value.strip()
        return self._train(str(self._value("t-scenario")), str(self._value("t-behaviour")), str(self._value("t-arch")),
                           str(self._value("t-preset")), int(text) if text else None,
                           self.query_one("#t-overwrite", Switch).value)

    # --------------------------------------------------------------- workers

    def _tick(self, done: int, total: int, value: float, text: str) -> None:
        self.curve.append(value)
        now = time.monotonic()
        if now - self._last >= UPDATE_S or done == total:
            self._last = now
            self.app.call_from_thread(self._show, done, total, list(self.curve), text)

    def _show(self, done: int, total: int, curve: list, text: str) -> None:
        self.query_one("#train-progress", ProgressBar).update(total=total, progress=done)
        self.query_one("#train-curve", Sparkline).data = curve
        self.query_one("#train-figures", Static).update(text)

    @work(thread=True, exclusive=True, group="train")
    def _irl(self, scenario, behaviour, preset, overwrite) -> None:
        def on_iter(k, total, rec):
            gap = float(rec.get("feature_gap_l2", float("nan")))
            self._tick(k, total, gap, f"IRL {scenario}/{behaviour}: evaluation {k}/{total}, feature gap {gap:.4g}")

        out = self.app.runs_root / "irl" / f"{scenario}-{behaviour}" if self.app.runs_root else None
        self._finish(lambda: irl_job(scenario, behaviour, preset, demos_root=self.app.demo_root, out=out,
                                     overwrite=overwrite, on_iteration=on_iter,
                                     should_stop=lambda: self.cancel_requested), "IRL")

    @work(thread=True, exclusive=True, group="train")
    def _train(self, scenario, behaviour, arch, preset, episodes, overwrite) -> None:
        def on_episode(k, total, row):
            self._tick(k, total, float(row["return"]),
                       f"{scenario}/{behaviour}/{arch}: episode {k}/{total} ({row['phase']}), return "
                       f"{row['return']:.3g}, loss {row['loss']:.3g}, win {row['win']}")

        root = self.app.runs_root
        out = root / "train" / f"{scenario}-{behaviour}-{arch}" if root else None
        reward = root / "irl" / f"{scenario}-{behaviour}" if root and (root / "irl" / f"{scenario}-{behaviour}").exists() \
            else None
        self._finish(lambda: train_job(scenario, behaviour, arch, preset, episodes, out=out, reward_dir=reward,
                                       overwrite=overwrite,
                                       on_episode=on_episode, should_stop=lambda: self.cancel_requested),
                     "training")

    def _finish(self, job, what: str) -> None:
        try:
            self.result_path = job()
            text = f"{what} {'cancelled, partial result' if self.cancel_requested else 'done'}: {self.result_path}"
        except Cancelled:
            text = f"{what} cancelled"
        except Exception as exc:  # noqa: BLE001 - shown on screen
            text = f"{what} failed: {type(exc).__name__}: {exc}"
        self.busy = False
        self.app.call_from_thread(self.status, text)
