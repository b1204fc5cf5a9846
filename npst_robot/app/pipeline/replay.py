"""``npst-robot replay`` as a plain function: play a recorded grid episode on the arm again.

    report = replay_file("data/demos/grid/content/episode_000.json", RigConfig(backend="sim"))
    report.matches       # how many steps reached the recorded cell
    report.to_dict()     # the --json document

The source is a demonstration file (``episode_NNN.json`` of the grid scenario;
its recorded cells are ``infos.reached_cell`` when it was recorded on an arm,
else the states' cells) or a finished run (its folder or its ``trace.csv``:
the actions and the ``reached_row``/``reached_col`` columns). The actions go
through the same rig as ``run`` and ``record``: the embodied grid env over
the guarded Cartesian streamer (:func:`npst_robot.control.rig.open_rig`), so
every command passes the SafetyGuard. The arm is always stopped, disabled and
disconnected at the end; a :class:`~npst_robot.app.pipeline.run.RunControl`
pauses or e-stops it between steps (the TUI).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from npst_robot.app.pipeline.embodied import BackendFailure, EmbodiedGridEnv
from npst_robot.app.pipeline.run import RunControl, RunStopped
from npst_robot.control.rig import RigConfig, open_rig


class ReplayError(ValueError):
    """The file cannot be replayed (missing, unreadable, not a grid episode or run trace)."""


@dataclass
class ReplaySource:
    """What to play: the actions and the cells they reached when recorded."""

    path: Path
    kind: str
    """"demo" (a demonstration file) or "run" (a run's trace.csv)."""
    actions: list[int]
    recorded_cells: list[tuple[int, int]]
    """The cell each step reached when it was recorded (same length as ``actions``)."""


def load_source(path: Path) -> ReplaySource:
    """The actions and recorded cells of a demo file or a run folder / trace.csv; ReplayError naming the problem."""
    path = Path(path)
    if path.is_dir():
        path = path / "trace.csv"
    if not path.exists():
        raise ReplayError(f"{path}: no such file")
    if path.suffix == ".csv":
        return _trace_source(path)
    return _demo_source(path)


def _trace_source(path: Path) -> ReplaySource:
    try:
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ReplayError(f"{path}: {exc}") from None
    actions, cells = [], []
    for i, r in enumerate(rows, start=1):
        if None in r.values() or None in r:  # fewer (or more) fields than the header: a row cut off
            raise ReplayError(f"{path}: row {i} has {len([v for v in r.values() if v is not None])} of the "
                              f"header's {len(r) - (None in r)} fields: the trace is cut off or corrupt")
        try:
            actions.append(int(r["action"]))
            cells.append((int(r["reached_row"]), int(r["reached_col"])))
        except (KeyError, TypeError, ValueError):
            raise ReplayError(f"{path}: row {i}: needs integer 'action', 'reached_row' and 'reached_col' "
                              "columns (a run's trace.csv)") from None
    if not actions:
        raise ReplayError(f"{path}: no steps to replay")
    _check_against_summary(path, len(actions))
    return ReplaySource(path, "run", actions, cells)


def _check_against_summary(path: Path, n_rows: int) -> None:
    """A run's trace.csv holds as many steps as its summary.json says (where the run folder has one)."""
    import json

    summary = path.parent / "summary.json"
    if not summary.exists():
        return
    try:
        steps = json.loads(summary.read_text()).get("steps")
    except (OSError, ValueError, AttributeError):
        raise ReplayError(f"{summary}: unreadable; cannot tell whether {path.name} is complete") from None
    if isinstance(steps, int) and steps != n_rows:
        raise ReplayError(f"{path}: {n_rows} rows, but {summary.name} says the run took {steps} steps: the trace "
                          "is cut off (or from another run)")


def _demo_source(path: Path) -> ReplaySource:
    from npst_robot.envs.demos import load_episode

    try:
        ep = load_episode(path)
    except ValueError as exc:
        raise ReplayError(str(exc)) from None
    if ep.scenario != "grid":
        raise ReplayError(f"{path}: field 'scenario': {ep.scenario!r}; only grid episodes play on the arm")
    if ep.length == 0:
        raise ReplayError(f"{path}: no steps to replay")
    reached = ep.infos.get("reached_cell")
    if reached is not None and len(reached) == ep.length + 1:
        cells = [tuple(int(v) for v in c) for c in np.asarray(reached)[1:]]
    else:
        cells = [(int(s[0]), int(s[1])) for s in np.asarray(ep.states)[1:]]
    return ReplaySource(path, "demo", [int(a) for a in ep.actions], cells)


@dataclass
class ReplayReport:
    source: ReplaySource
    backend: str
    reached_cells: list[tuple[int, int]] = field(default_factory=list)
    status: str = "complete"
    """complete, stopped (e-stop), failed (backend failure) or interrupted (Ctrl-C)."""
    cause: str | None = None

    @property
    def steps(self) -> int:
        return len(self.reached_cells)

    @property
    def matches(self) -> int:
        return sum(a == b for a, b in zip(self.reached_cells, self.source.recorded_cells))

    def mismatches(self) -> list[dict]:
        return [{"step": i + 1, "reached": list(a), "recorded": list(b)}
                for i, (a, b) in enumerate(zip(self.reached_cells, self.source.recorded_cells)) if a != b]

    def to_dict(self) -> dict:
        return {"source": str(self.source.path), "kind": self.source.kind, "backend": self.backend,
                "steps": self.steps, "recorded_steps": len(self.source.actions), "matches": self.matches,
                "all_match": self.steps == len(self.source.actions) and self.matches == self.steps,
                "reached_cells": [list(c) for c in self.reached_cells],
                "recorded_cells": [list(c) for c in self.source.recorded_cells],
                "mismatches": self.mismatches(), "status": self.status, "cause": self.cause}


def replay(source: ReplaySource, rig_cfg: RigConfig | None = None, control: RunControl | None = None,
           on_step: Callable[[dict], None] | None = None) -> ReplayReport:
    """Play ``source``'s actions on the rig of ``rig_cfg``; the arm is released whatever happens.

    ``on_step`` gets ``{step, row, col, painted, target, start, reached_cell, recorded_cell,
    joint_names, joint_position_rad}`` after every step (plain data, safe for another thread).
    Connect / enable errors propagate (nothing has moved yet).
    """
    rig_cfg = rig_cfg or RigConfig()
    report = ReplayReport(source, rig_cfg.backend)
    rig = open_rig(rig_cfg)
    env = None
    try:
        if control is not None:
            control.attach(rig.arm)
        env = EmbodiedGridEnv(rig.streamer)
        env.reset()
        for i, action in enumerate(source.actions):
            if control is not None:
                control.checkpoint()
            base = env.unwrapped
            if (base.state.row, base.state.col) == base.config.target or base.state.step >= base.config.max_steps:
                report.status, report.cause = "failed", f"the episode ended after {i} of {len(source.actions)} steps"
                break
            env.step(int(action))
            rec = env.steps[-1]
            report.reached_cells.append(tuple(int(v) for v in rec.reached_cell))
            if on_step is not None:
                state = base.state
                on_step({"step": i + 1, "row": state.row, "col": state.col, "painted": state.painted.copy(),
                         "target": base.config.target, "start": base.config.start,
                         "reached_cell": rec.reached_cell, "recorded_cell": source.recorded_cells[i],
                         "joint_names": tuple(rig.arm.joint_names),
                         "joint_position_rad": rec.joint_position_rad.copy()})
    except RunStopped:
        report.status, report.cause = "stopped", "e-stop"
    except BackendFailure as err:
        if control is not None and control.estopped:
            report.status, report.cause = "stopped", "e-stop"
        else:
            report.status, report.cause = "failed", str(err)
    except KeyboardInterrupt:
        report.status, report.cause = "interrupted", "interrupted (Ctrl-C)"
    finally:
        if env is not None:
            env.stop_arm()
        rig.close()
    return report


def replay_file(path: Path, rig_cfg: RigConfig | None = None, control: RunControl | None = None,
                on_step: Callable[[dict], None] | None = None) -> ReplayReport:
    """:func:`load_source` then :func:`replay`."""
    return replay(load_source(path), rig_cfg, control, on_step)
