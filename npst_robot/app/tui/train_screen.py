"""Train screen: MaxEnt Deep IRL and Q-learning with progress and a live curve.

i runs IRL for the chosen scenario and behaviour (its demo set), t trains the
chosen architecture on that behaviour's reward, l learns the chosen style as
``npst-robot styles learn`` does (its reward, then its net of the chosen
architecture, each step kept when current, so a cancelled learn resumes), c
cancels (these four keys work even while the episodes box has the focus). Both run in a worker thread
(``npst_robot.app.pipeline.train_tasks``); the progress bar and the curve
(feature gap for IRL, episode return for Q-learning) update at most every
``UPDATE_S``. The input is checked before a job starts (episodes >= 1, the
output must not exist unless overwrite is on, a reward must exist to train
on); a second job while one runs is refused with a message; a failed job
stops the bar. The model line says which net Run and Results use for the
choice (shipped or the user's, and how its training ended); a cancelled or
failed-bar training is listed but never used by default. Quitting
mid-training asks, then cancels the job.
"""

from __future__ import annotations

import time
from pathlib import Path

from textual import events, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.widgets import Checkbox, Footer, Header, Input, Label, ProgressBar, Select, Sparkline, Static

from npst_robot.app.pipeline.train_tasks import Cancelled, irl_task, train_task
from npst_robot.app.tui.widgets import ModeScreen, behaviour_choices, refresh_select
from npst_robot.vocab import ARCHS, SCENARIOS

UPDATE_S = 0.2


class EpisodesInput(Input):
    """The episodes box: takes digits and minus only, so letter keys (i, t, c, e, q) stay the screen's."""

    @staticmethod
    def _takes(character: str | None) -> bool:
        return character is not None and (character.isdigit() or character == "-")

    def check_consume_key(self, key: str, character: str | None) -> bool:
        return self._takes(character)

    async def _on_key(self, event: events.Key) -> None:
        if event.is_printable and not self._takes(event.character):
            event.prevent_default()  # not typed into the box: it bubbles up to the bindings


def model_lines(scenario: str, behaviour: str, arch: str, runs_root: Path | None = None) -> list[str]:
    """Which model file is used for the choice, and the ones passed over (cancelled, failed bar)."""
    from npst_robot.policies.artifacts import describe_model, model_candidates, shipped_model_dir

    if runs_root is None:
        candidates = model_candidates(scenario, behaviour, arch)
    else:
        paths = [Path(runs_root) / "train" / f"{scenario}-{behaviour}-{arch}" / "model.safetensors",
                 shipped_model_dir(scenario, behaviour, arch) / "model.safetensors"]
        candidates = [describe_model(p) for p in paths if p.exists()]
    used = next((c for c in candidates if c.usable), None)
    lines = [f"uses: {used.describe()}" if used else f"uses: no usable {scenario}/{behaviour}-{arch} model yet"]
    lines += [f"not used: {c.describe()}" for c in candidates if not c.usable]
    return lines


class TrainScreen(ModeScreen):
    CSS_PATH = "train_screen.tcss"
    BINDINGS = [Binding("i", "irl", "IRL"), Binding("t", "train", "Train net"),
                Binding("l", "learn_style", "Learn style", show=False), Binding("c", "cancel", "Cancel")]

    def __init__(self):
        super().__init__()
        self.cancel_requested = False
        self.busy = False
        self.curve: list[float] = []
        self._behaviours: tuple[str, ...] = ()
        self.result_path = None
        self._last = 0.0
        self._job = 0

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="train-options", classes="options"):
            yield Label("scenario", classes="opt-label")
            yield Select([(s, s) for s in SCENARIOS], value="grid", allow_blank=False, id="t-scenario", compact=True)
            yield Label("behaviour", classes="opt-label")
            self._behaviours = behaviour_choices()
            yield Select([(b, b) for b in self._behaviours], value="content", allow_blank=False, id="t-behaviour",
                         compact=True)
            yield Label("arch", classes="opt-label")
            yield Select([(a, a) for a in ARCHS], value="dqn", allow_blank=False, id="t-arch", compact=True)
        with Horizontal(id="train-options2", classes="options"):
            yield Label("preset", classes="opt-label")
            yield Select([(p, p) for p in ("fast", "paper")], value="fast", allow_blank=False, id="t-preset",
                         compact=True)
            yield Label("episodes", classes="opt-label")
            yield EpisodesInput(placeholder="preset's", id="t-episodes", type="integer", compact=True)
            yield Checkbox("overwrite", value=False, id="t-overwrite", compact=True)
        yield Static(id="train-models", classes="provenance")
        yield Static("i IRL, t train the net, l learn the style (reward and net), c cancel, ? all keys",
                     id="train-help")
        yield ProgressBar(id="train-progress", show_eta=True)
        yield Static(id="train-figures")
        yield Sparkline([], id="train-curve")
        yield Static(id="train-status")
        yield Footer()

    def on_mount(self) -> None:
        self.app.live_screens["train"] = self
        self.query_one("#train-progress", ProgressBar).update(total=1, progress=0)  # idle: no animation
        self.show_models()

    def on_select_changed(self, event: Select.Changed) -> None:
        self.show_models()

    def on_screen_resume(self) -> None:
        """Coming back to Train: a style registered meanwhile (Record's w, or ``styles new``) is in the list."""
        self._behaviours = refresh_select(self.query_one("#t-behaviour", Select), self._behaviours,
                                          behaviour_choices(), "content")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.set_focus(None)

    def show_models(self) -> None:
        self.query_one("#train-models", Static).update("\n".join(model_lines(
            str(self._value("t-scenario")), str(self._value("t-behaviour")), str(self._value("t-arch")),
            self.app.runs_root)))

    def _value(self, wid: str):
        return self.query_one(f"#{wid}", Select).value

    def status(self, text: str) -> None:
        self.query_one("#train-status", Static).update(text)

    def action_cancel(self) -> None:
        if self.busy:
            self.cancel_requested = True
            self.status("cancelling ...")
        else:
            self.status("no job to cancel")

    # ----------------------------------------------------------- validation

    def _episodes(self) -> int | None:
        """The episodes box: empty = the preset's; else an integer >= 1 (ValueError otherwise)."""
        text = self.query_one("#t-episodes", Input).value.strip()
        if not text:
            return None
        try:
            n = int(text)
        except ValueError:
            raise ValueError(f"episodes: {text!r} is not a whole number") from None
        if n < 1:
            raise ValueError(f"episodes: {n} is not allowed; train at least 1 episode (empty = the preset's)")
        return n

    def _out(self, kind: str, name: str) -> Path | None:
        return self.app.runs_root / kind / name if self.app.runs_root else None

    def _begin(self) -> bool:
        if self.busy:
            self.status("refused: a job is running (c cancels it)")
            return False
        self.busy, self.cancel_requested, self.curve, self.result_path = True, False, [], None
        self._job += 1
        self.query_one("#train-progress", ProgressBar).update(total=None, progress=0)
        self.query_one("#train-curve", Sparkline).data = []
        self.query_one("#train-figures", Static).update("")
        return True

    def action_irl(self):
        from npst_robot.policies.artifacts import run_reward_dir

        scenario, behaviour = str(self._value("t-scenario")), str(self._value("t-behaviour"))
        overwrite = self.query_one("#t-overwrite", Checkbox).value
        out = self._out("irl", f"{scenario}-{behaviour}") or run_reward_dir(scenario, behaviour)
        if not self.busy and (out / "reward.safetensors").exists() and not overwrite:
            self.status(f"refused: {out / 'reward.safetensors'} exists; tick overwrite to replace it")
            return None
        if not self._begin():
            return None
        self.status(f"IRL {scenario}/{behaviour} ...")
        return self._irl(scenario, behaviour, str(self._value("t-preset")), overwrite, out, self._job)

    def action_train(self):
        from npst_robot.policies.artifacts import find_reward, run_model_dir

        scenario, behaviour, arch = (str(self._value(w)) for w in ("t-scenario", "t-behaviour", "t-arch"))
        overwrite = self.query_one("#t-overwrite", Checkbox).value
        if self.busy:
            self.status("refused: a job is running (c cancels it)")
            return None
        try:
            episodes = self._episodes()
        except ValueError as exc:
            self.status(f"refused: {exc}")
            return None
        out = self._out("train", f"{scenario}-{behaviour}-{arch}") or run_model_dir(scenario, behaviour, arch)
        if (out / "model.safetensors").exists() and not overwrite:
            self.status(f"refused: {out / 'model.safetensors'} exists; tick overwrite to replace it")
            return None
        reward = self._out("irl", f"{scenario}-{behaviour}")
        reward = reward if reward is not None and (reward / "reward.safetensors").exists() else None
        if reward is None and find_reward(scenario, behaviour) is None:
            self.status(f"refused: no IRL reward for {scenario}/{behaviour}; run IRL first (i)")
            return None
        if not self._begin():
            return None
        self.status(f"training {scenario}/{behaviour}/{arch} ...")
        return self._train(scenario, behaviour, arch, str(self._value("t-preset")), episodes, overwrite, out,
                           reward, self._job)

    def action_learn_style(self):
        from npst_robot.styles import StyleError, get

        scenario, name, arch = (str(self._value(w)) for w in ("t-scenario", "t-behaviour", "t-arch"))
        if self.busy:
            self.status("refused: a job is running (c cancels it)")
            return None
        if name == "content":
            self.status("refused: content is the task, not a style: choose a style to learn (i and t work on content)")
            return None
        try:
            get(name, scenario)
        except StyleError as exc:
            self.status(f"refused: {exc}")
            return None
        if not self._begin():
            return None
        self.status(f"learning style {scenario}/{name} ({arch}) ...")
        return self._learn(scenario, name, arch, str(self._value("t-preset")), self._job)

    # ------------------------------------------------------------ app exit

    def quit_blockers(self) -> list[str]:
        return ["a training is running"] if self.busy else []

    def prepare_quit(self) -> None:
        self.cancel_requested = True

    # --------------------------------------------------------------- workers

    def _tick(self, job: int, done: int, total: int, value: float, text: str) -> None:
        self.curve.append(value)
        now = time.monotonic()
        if now - self._last >= UPDATE_S or done == total:
            self._last = now
            self.app.call_from_thread(self._show, job, done, total, list(self.curve), text)

    def _show(self, job: int, done: int, total: int, curve: list, text: str) -> None:
        if job != self._job:
            return  # a late update of an earlier job
        self.query_one("#train-progress", ProgressBar).update(total=total, progress=done)
        self.query_one("#train-curve", Sparkline).data = curve
        self.query_one("#train-figures", Static).update(text)

    @work(thread=True, exclusive=True, group="train")
    def _irl(self, scenario, behaviour, preset, overwrite, out, job) -> None:
        def on_iter(k, total, rec):
            gap = float(rec.get("feature_gap_l2", float("nan")))
            self._tick(job, k, total, gap, f"IRL {scenario}/{behaviour}: evaluation {k}/{total}, feature gap {gap:.4g}")

        self._finish(lambda: irl_task(scenario, behaviour, preset, demos_root=self.app.demo_root, out=out,
                                     overwrite=overwrite, on_iteration=on_iter,
                                     should_stop=lambda: self.cancel_requested), "IRL", job)

    @work(thread=True, exclusive=True, group="train")
    def _train(self, scenario, behaviour, arch, preset, episodes, overwrite, out, reward, job) -> None:
        def on_episode(k, total, row):
            self._tick(job, k, total, float(row["return"]),
                       f"{scenario}/{behaviour}/{arch}: episode {k}/{total} ({row['phase']}), return "
                       f"{row['return']:.3g}, loss {row['loss']:.3g}, win {row['win']}")

        self._finish(lambda: train_task(scenario, behaviour, arch, preset, episodes, out=out, reward_dir=reward,
                                       overwrite=overwrite,
                                       on_episode=on_episode, should_stop=lambda: self.cancel_requested),
                     "training", job)

    @work(thread=True, exclusive=True, group="train")
    def _learn(self, scenario, name, arch, preset, job) -> None:
        from npst_robot.app.pipeline.style_learn import learn_style

        current = [None]

        def on_progress(stage, done, total, value, text):
            if stage != current[0]:  # a new step: its own curve
                current[0], self.curve = stage, []
            self._tick(job, done, total, value, f"{stage}: {done}/{total}, {text}")
            if self.cancel_requested:
                raise Cancelled(f"{stage} cancelled")

        def log(line: str) -> None:
            self.app.call_from_thread(self._log, job, line)

        def learned(report: dict) -> str:
            net = report["nets"][arch]["style"]
            sep = report["reward"]["score_reference"]["separation"]
            return (f"learned {name} on {scenario} in {report['wall_s']} s: reward {report['reward']['directory']}, "
                    f"{arch} net {net}; demos' score separation {sep:.2f} (Run lists it now)")

        self._finish(lambda: learn_style(name, scenario, archs=[arch], preset=preset, log=log,
                                         show_progress=False, on_progress=on_progress),
                     "style learning", job, describe=learned,
                     cancelled="style learning cancelled: the steps finished so far are kept, the one running "
                               "wrote nothing (l resumes)")

    def _log(self, job: int, line: str) -> None:
        if job == self._job:
            self.status(line)

    def _finish(self, job_fn, what: str, job: int, describe=None, cancelled: str | None = None) -> None:
        ok = False
        try:
            self.result_path = job_fn()
            ok = True
            if describe is not None:  # a job whose every step is whole: it finished
                text = describe(self.result_path)
            elif self.cancel_requested:
                text = f"{what} cancelled, partial result (marked cancelled, never used by default): {self.result_path}"
            else:
                text = f"{what} done: {self.result_path}"
        except Cancelled:
            text = cancelled or f"{what} cancelled, nothing written"
        except Exception as exc:  # noqa: BLE001 - shown on screen
            text = f"{what} failed: {type(exc).__name__}: {exc}"
        self.app.call_from_thread(self._done, text, ok and not self.cancel_requested)

    def _done(self, text: str, complete: bool) -> None:
        self.busy = False
        bar = self.query_one("#train-progress", ProgressBar)
        if bar.total is None:  # never started counting: stop the indeterminate animation
            bar.update(total=1, progress=1 if complete else 0)
        self.status(text)
        self.show_models()
