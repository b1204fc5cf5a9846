"""Results screen: the evaluation tables and the runs made so far.

The table shows the rows of an evaluation report (docs/architecture.md, "Machine-readable output":
``{scenario, style, arch, row, l_content, l_style, nervous_moves,
average_steps, wins_pct, partial_wins_pct}``, plus the learned ``style_score``
(docs/styles.md) and the model used where the report has them), with short headers (``HEADERS``); the newest report under
``runs/`` (JSON list of rows, as ``npst-robot evaluate --json`` prints, or
CSV) is loaded on entry and by l; v evaluates the vanilla grid nets the other
commands would use (``artifacts.resolve_model``: never a cancelled training;
greedy, 10 seeds, in a worker) and saves the table as
``runs/evaluate/tui/<timestamp>/rows.json``. Below, the summaries of the runs
in ``runs/run/`` (a run stopped by quitting is listed too); r replays the
selected run's trace on its arm with the Record screen's live view (``app/pipeline/replay.py``).
"""

from __future__ import annotations

import csv
import json
from datetime import datetime
from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.widgets import DataTable, Footer, Header, Static

from npst_robot.paths import runs_dir
from npst_robot.app.tui.widgets import ModeScreen, behaviour_choices
from npst_robot.vocab import ARCHS

COLUMNS = ("scenario", "style", "arch", "row", "l_content", "l_style", "nervous_moves", "average_steps",
           "wins_pct", "partial_wins_pct", "style_score", "model")
#: The table's short headers, one per column of COLUMNS (score: the learned style score, docs/styles.md).
HEADERS = ("scen", "style", "arch", "row", "L_c", "L_s", "nerv", "steps", "win%", "part%", "score", "model")
RUN_HEADERS = ("run", "style", "arch", "arm", "status", "steps", "win", "part", "nerv", "score", "L_c", "L_s")
RUN_COLUMNS = ("run", "style", "arch", "backend", "status", "steps", "win", "partial_win", "nervous_moves",
               "style_score", "l_content_mean", "l_style_mean")


def _cell(v) -> str:
    if v is None or v == "":
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def load_report(path: Path) -> list[dict]:
    """Rows of a saved evaluation report (JSON list or CSV)."""
    path = Path(path)
    if path.suffix == ".csv":
        with path.open(newline="") as f:
            return list(csv.DictReader(f))
    doc = json.loads(path.read_text())
    return doc["rows"] if isinstance(doc, dict) and "rows" in doc else list(doc)


def newest_report(root: Path) -> Path | None:
    """The newest ``rows.json`` that ``npst-robot evaluate`` wrote under ``root`` (else the newest table CSV)."""
    for patterns in (("evaluate/**/rows.json", "reproduce/**/rows.json"), ("evaluate/**/table_*.csv",)):
        found = [p for pat in patterns for p in root.glob(pat)]
        if found:
            return max(found, key=lambda p: p.stat().st_mtime)
    return None


def run_summaries(root: Path, limit: int = 20) -> list[dict]:
    out = []
    for p in sorted(root.glob("run/*/summary.json"), key=lambda p: p.stat().st_mtime, reverse=True)[:limit]:
        try:
            out.append({"run": p.parent.name, **json.loads(p.read_text())})
        except (OSError, ValueError):
            continue
    return out


class ResultsScreen(ModeScreen):
    CSS_PATH = "results_screen.tcss"
    BINDINGS = [Binding("l", "load", "Load"), Binding("v", "vanilla", "Evaluate"),
                Binding("r", "replay", "Replay"), Binding("f", "refresh_runs", "Refresh runs", show=False)]

    def __init__(self):
        super().__init__()
        self.saved_report: Path | None = None
        self._runs: list[dict] = []  # the runs table's rows (run_summaries)

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static("Evaluation (l load the newest report, v evaluate the vanilla nets and save)",
                     classes="panel-title")
        yield DataTable(id="eval-table", show_cursor=False)
        yield Static("Runs (r replay the selected run on its arm, f refresh)", classes="panel-title")
        yield DataTable(id="runs-table", cursor_type="row")
        yield Static(id="results-status")
        yield Footer()

    @property
    def runs_root(self) -> Path:
        return Path(self.app.runs_root) if self.app.runs_root else runs_dir()

    def on_mount(self) -> None:
        self.app.live_screens["results"] = self
        self.query_one("#eval-table", DataTable).add_columns(*HEADERS)
        self.query_one("#runs-table", DataTable).add_columns(*RUN_HEADERS)
        self.action_refresh_runs()
        self.action_load(quiet=True)

    def status(self, text: str) -> None:
        self.query_one("#results-status", Static).update(text)

    def show_rows(self, rows: list[dict], source: str) -> None:
        table = self.query_one("#eval-table", DataTable)
        table.clear()
        for r in rows:
            table.add_row(*(_cell(r.get(c)) for c in COLUMNS))
        self.status(f"{len(rows)} rows from {source}")

    def action_load(self, quiet: bool = False) -> None:
        path = newest_report(self.runs_root)
        if path is None:
            if not quiet:
                self.status(f"no evaluation report under {self.runs_root} (v evaluates the vanilla nets)")
            else:
                self.status(f"no evaluation report under {self.runs_root} yet: v evaluates the vanilla nets")
            return
        try:
            self.show_rows(load_report(path), str(path))
        except (OSError, ValueError, KeyError) as exc:
            self.status(f"cannot read {path}: {exc}")

    def action_refresh_runs(self) -> None:
        table = self.query_one("#runs-table", DataTable)
        table.clear()
        self._runs = run_summaries(self.runs_root)
        for s in self._runs:
            table.add_row(*(_cell(s.get(c)) for c in RUN_COLUMNS))

    def action_vanilla(self):
        self.status("evaluating the vanilla nets ...")
        return self._vanilla()

    @work(thread=True, exclusive=True, group="results")
    def _vanilla(self) -> None:
        import torch

        from npst_robot.policies.artifacts import resolve_model
        from npst_robot.policies.checkpoints import load_checkpoint
        from npst_robot.policies.eval.evaluate import evaluate_net
        from npst_robot.policies.style_score import scorer_if_learned

        torch.set_num_threads(1)
        rows = []
        for behaviour in behaviour_choices("grid"):
            scorer = None if behaviour == "content" else scorer_if_learned("grid", behaviour)
            for arch in ARCHS:
                art = resolve_model("grid", behaviour, arch)
                if art is None:
                    continue
                try:
                    ckpt = load_checkpoint(art.path, arch=arch, scenario="grid", behaviour=behaviour)
                except ValueError:
                    continue
                res = evaluate_net(ckpt.net, arch, "grid", range(10), scorer=scorer)
                rows.append({"scenario": "grid", "style": behaviour, "arch": arch, "row": f"vanilla_{behaviour}",
                             "nervous_moves": res["nervous_moves_total"], "average_steps": res["average_steps"],
                             "wins_pct": res["wins_pct"], "partial_wins_pct": res.get("partial_wins_pct"),
                             "style_score": res.get("style_score"),
                             "model": f"{art.origin} ({art.status})", "model_path": str(art.path)})
        self.app.call_from_thread(self._vanilla_done, rows)

    def _vanilla_done(self, rows: list[dict]) -> None:
        from npst_robot.io import atomic_write_bytes

        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        out = self.runs_root / "evaluate" / "tui" / stamp / "rows.json"
        n = 1
        while out.exists():
            n += 1
            out = self.runs_root / "evaluate" / "tui" / f"{stamp}-{n}" / "rows.json"
        try:
            atomic_write_bytes(out, (json.dumps(rows, indent=2) + "\n").encode())
            self.saved_report = out
            self.show_rows(rows, f"the vanilla nets (10 seeds), saved to {out}")
        except OSError as exc:
            self.show_rows(rows, f"the vanilla nets (10 seeds), not saved: {exc}")

    # ---------------------------------------------------------------- replay

    async def action_replay(self) -> None:
        """Replay the selected run's trace on its arm, with the Record screen's live view."""
        table = self.query_one("#runs-table", DataTable)
        runs = self._runs
        if not runs:
            self.status("no run to replay")
            return
        s = runs[min(max(table.cursor_row, 0), len(runs) - 1)]
        run_dir = self.runs_root / "run" / s["run"]
        if not (run_dir / "trace.csv").exists():
            self.status(f"cannot replay {run_dir}: it has no trace.csv")
            return
        await self.app.switch_mode("record")
        refused = self.app.live_screens["record"].start_replay(run_dir, s.get("backend") or "sim")
        if refused:
            self.app.live_screens["record"].status(refused)
