"""Results screen: the evaluation tables and the runs made so far.

The table shows the rows of an evaluation report (DESIGN section 11:
``{scenario, style, arch, row, l_content, l_style, nervous_moves,
average_steps, wins_pct, partial_wins_pct}``): l loads the newest report
(JSON list of rows, as ``npst-robot evaluate --json`` prints, or CSV) found
under ``runs/``; v evaluates the trained vanilla grid nets now (greedy, 10
seeds, in a worker). Below, the summaries of the runs in ``runs/run/``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Static

from npst_robot.paths import runs_dir
from npst_robot.vocab import ARCHS, BEHAVIOURS

COLUMNS = ("scenario", "style", "arch", "row", "l_content", "l_style", "nervous_moves", "average_steps",
           "wins_pct", "partial_wins_pct")
RUN_COLUMNS = ("run", "style", "arch", "backend", "status", "steps", "win", "partial_win", "nervous_moves",
               "l_content_mean", "l_style_mean")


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


class ResultsScreen(Screen):
    CSS_PATH = "results_screen.tcss"
    BINDINGS = [Binding("l", "load", "Load newest report"), Binding("v", "vanilla", "Evaluate vanilla nets"),
                Binding("r", "refresh_runs", "Refresh runs")]

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static("Evaluation (l: load the newest report, v: evaluate the vanilla grid nets)", classes="panel-title")
        yield DataTable(id="eval-table", show_cursor=False)
        yield Static("Runs (r: refresh)", classes="panel-title")
        yield DataTable(id="runs-table", show_cursor=False)
        yield Static(id="results-status")
        yield Footer()

    @property
    def runs_root(self) -> Path:
        return Path(self.app.runs_root) if self.app.runs_root else runs_dir()

    def on_mount(self) -> None:
        self.query_one("#eval-table", DataTable).add_columns(*COLUMNS)
        self.query_one("#runs-table", DataTable).add_columns(*RUN_COLUMNS)
        self.action_refresh_runs()

    def show_rows(self, rows: list[dict], source: str) -> None:
        table = self.query_one("#eval-table", DataTable)
        table.clear()
        for r in rows:
            table.add_row(*(_cell(r.get(c)) for c in COLUMNS))
        self.query_one("#results-status", Static).update(f"{len(rows)} rows from {source}")

    def action_load(self) -> None:
        path = newest_report(self.runs_root)
        if path is None:
            self.query_one("#results-status", Static).update(f"no evaluation report under {self.runs_root}")
            return
        try:
            self.show_rows(load_report(path), str(path))
        except (OSError, ValueError, KeyError) as exc:
            self.query_one("#results-status", Static).update(f"cannot read {path}: {exc}")

    def action_refresh_runs(self) -> None:
        table = self.query_one("#runs-table", DataTable)
        table.clear()
        for s in run_summaries(self.runs_root):
            table.add_row(*(_cell(s.get(c)) for c in RUN_COLUMNS))

    def action_vanilla(self):
        self.query_one("#results-status", Static).update("evaluating the vanilla nets ...")
        return self._vanilla()

    @work(thread=True, exclusive=True, group="results")
    def _vanilla(self) -> None:
        import torch

        from npst_robot.policies.checkpoints import load_checkpoint
        from npst_robot.policies.eval.evaluate import evaluate_net
        from npst_robot.policies.artifacts import find_model

        torch.set_num_threads(1)
        rows = []
        for behaviour in BEHAVIOURS:
            for arch in ARCHS:
                path = find_model("grid", behaviour, arch)
                if path is None:
                    continue
                try:
                    ckpt = load_checkpoint(path, arch=arch, scenario="grid", behaviour=behaviour)
                except ValueError:
                    continue
                res = evaluate_net(ckpt.net, arch, "grid", range(10))
                rows.append({"scenario": "grid", "style": behaviour, "arch": arch, "row": f"vanilla_{behaviour}",
                             "nervous_moves": res["nervous_moves_total"], "average_steps": res["average_steps"],
                             "wins_pct": res["wins_pct"], "partial_wins_pct": res.get("partial_wins_pct")})
        self.app.call_from_thread(self.show_rows, rows, "trained vanilla nets (10 seeds)")
