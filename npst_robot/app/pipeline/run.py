"""``npst-robot run`` as a plain function: NPST over one embodied grid episode.

    report = run(RunConfig(style="nervous", arch="dqn", backend="sim"))
    report.summary   # {scenario, style, arch, backend, steps, win, partial_win, nervous_moves,
                     #  l_content_mean, l_style_mean, run_dir, status, cause, wall_s}

Steps: load the content net C and the style net S (``runs/train/`` first, then
the shipped ``models/``), open the arm on the backend, wrap the grid env in the
embodied env, let NPST's per-step loop drive it (so each action is a streamed
arm move and the painted cell is the measured one), then write the run folder
(``run_folder.py``).

What can stop an episode early, and what is kept:

* a backend failure (lost link, drive fault, IK failure, an e-stop):
  ``status="failed"``, ``cause`` says why, the run folder holds every step so far;
* Ctrl-C: the arm is stopped, ``status="interrupted"``, the same partial folder;
* :class:`RunControl` (the TUI): ``pause()`` / ``resume()`` between steps,
  ``estop()`` stops and disables the arm at once (``status="stopped"``).

The arm is always stopped, disabled and disconnected at the end.
``transfer`` replaces NPST (tests, other algorithms): it is called as
``transfer(content_net, style_net, env, progress)`` where ``progress(step, rows)``
must be called after every step with NPST's per-step log.
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from npst_robot.app.pipeline.embodied import BackendFailure, EmbodiedGridEnv, joint_log_csv
from npst_robot.app.pipeline.hil import BACKEND_NAMES, HilConfig, _streamer, open_arm
from npst_robot.app.pipeline.run_folder import claim_run_dir, default_run_dir, write_json, write_run_folder
from npst_robot.envs import STYLES
from npst_robot.envs.metrics import grid_metrics
from npst_robot.policies.qnets import ARCHITECTURES

SCENARIO = "grid"
STATUSES = ("complete", "interrupted", "failed", "stopped")


class RunError(ValueError):
    """The run cannot start (bad choice, missing model, occupied run folder)."""


class RunStopped(RuntimeError):
    """Raised inside the episode when the run was e-stopped."""


@dataclass
class RunConfig:
    """One ``npst-robot run`` (CLI flags map onto these fields)."""

    style: str = "nervous"
    """Style behaviour: nervous or fall."""
    arch: str = "dqn"
    """Q-network architecture: dqn, sqn or drqn."""
    backend: str = "sim"
    """Arm backend: sim, yarp or can."""
    realtime: bool = False
    """sim: real-time clock; default accelerated (stepped clock, no sleeping)."""
    seed: int = 0
    out: Path | None = None
    """Run folder (default runs/run/<timestamp>-<style>-<arch>-<backend>/)."""
    preset: str = "fast"
    """Preset whose [npst] section configures NPST (fast, paper, paper-literal or a .toml)."""
    content_model: Path | None = None
    """Content net checkpoint (default: runs/train/, else the shipped models/)."""
    style_model: Path | None = None
    """Style net checkpoint (same default)."""
    shipped: bool = False
    """Use the shipped models/ even where runs/train/ has a model."""
    remote: str | None = None
    can_interface: str | None = None
    can_channel: str | None = None
    robot_config: Path | None = None
    canvas_config: Path | None = None
    motion_config: Path | None = None
    max_steps: int | None = None
    """Cut the episode short (tests)."""
    arm_factory: Callable | None = field(default=None, repr=False)
    """Tests: build the arm yourself (gets the HilConfig)."""

    def validate(self) -> None:
        for name, value, valid in (("style", self.style, STYLES), ("architecture", self.arch, ARCHITECTURES),
                                   ("backend", self.backend, BACKEND_NAMES)):
            if value not in valid:
                raise RunError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")

    def hil_config(self) -> HilConfig:
        return HilConfig(backend=self.backend, robot_config=self.robot_config, canvas_config=self.canvas_config,
                         motion_config=self.motion_config, remote=self.remote, can_interface=self.can_interface,
                         can_channel=self.can_channel, sim_clock="realtime" if self.realtime else "stepped",
                         arm_factory=self.arm_factory)

    def to_dict(self) -> dict:
        doc = asdict(self)
        doc.pop("arm_factory")
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in doc.items()}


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
                _halt(arm)

    def estop(self) -> None:
        """Stop the arm now and disable it; the episode ends at the current move."""
        with self._lock:
            self.estopped = True
            if self.arm is not None:
                _halt(self.arm)
        self._running.set()

    def checkpoint(self) -> None:
        """Between steps: wait while paused; raise :class:`RunStopped` after an e-stop."""
        while not self._running.wait(0.1):
            pass
        if self.estopped:
            raise RunStopped("e-stop")


def _halt(arm) -> None:
    for action in (arm.stop, arm.disable):
        try:
            action()
        except Exception:  # noqa: BLE001 - the link may be gone already
            pass


@dataclass
class RunReport:
    summary: dict
    run_dir: Path
    files: dict
    rows: dict
    status: str
    cause: str | None = None


def load_nets(cfg: RunConfig):
    """(content checkpoint, style checkpoint) for ``cfg``; RunError naming what is missing."""
    from npst_robot.policies.checkpoints import CheckpointError, load_checkpoint
    from npst_robot.policies.artifacts import find_model

    out = []
    for behaviour, given in (("content", cfg.content_model), (cfg.style, cfg.style_model)):
        path = given or find_model(SCENARIO, behaviour, cfg.arch, prefer_shipped=cfg.shipped)
        if path is None:
            raise RunError(f"no trained {SCENARIO}/{behaviour}-{cfg.arch} model; train it with `npst-robot train "
                           f"--scenario {SCENARIO} --behaviour {behaviour} --arch {cfg.arch}`")
        try:
            out.append(load_checkpoint(path, arch=cfg.arch, scenario=SCENARIO, behaviour=behaviour))
        except CheckpointError as exc:
            raise RunError(str(exc)) from None
    return out[0], out[1]


def npst_transfer_fn(cfg: RunConfig):
    """The default ``transfer``: NPST (policies/npst.py) with the preset's [npst] settings for the style and arch."""
    from npst_robot.policies.npst import NPSTConfig, npst_transfer

    npst_cfg = NPSTConfig.from_preset(cfg.preset, scenario=SCENARIO, style=cfg.style, arch=cfg.arch)

    def transfer(content_net, style_net, env, progress):
        return npst_transfer(content_net, style_net, cfg.arch, SCENARIO, npst_cfg, seed=cfg.seed, env=env,
                             max_steps=cfg.max_steps, progress=progress)

    transfer.settings = npst_cfg.to_dict()
    return transfer


def run(cfg: RunConfig, transfer=None, control: RunControl | None = None,
        on_step: Callable[[dict], None] | None = None, on_start: Callable[[EmbodiedGridEnv], None] | None = None
        ) -> RunReport:
    """Run NPST over one embodied episode and write the run folder."""
    cfg.validate()
    content, style = load_nets(cfg)
    transfer = transfer or npst_transfer_fn(cfg)
    run_dir = claim_run_dir(cfg.out or default_run_dir(cfg.style, cfg.arch, cfg.backend))
    config_doc = {"scenario": SCENARIO, **cfg.to_dict(), "content_model": str(content.path),
                  "style_model": str(style.path), "npst": getattr(transfer, "settings", None)}
    write_json(run_dir / "config.json", config_doc)

    hil = cfg.hil_config()
    t0 = time.perf_counter()
    log: dict = {}
    status, cause, result, env = "complete", None, None, None
    arm = open_arm(hil, cfg.realtime if cfg.backend == "sim" else None)
    try:
        arm.connect()
        arm.enable()
        if control is not None:
            control.attach(arm)
        env = EmbodiedGridEnv(_streamer(hil, arm))
        if on_start is not None:
            on_start(env)

        def progress(step, rows):
            log["rows"] = rows
            if on_step is not None:
                on_step(_step_event(env, rows))
            if control is not None:
                control.checkpoint()

        try:
            result = transfer(content.net, style.net, env, progress)
        except RunStopped:
            status, cause = "stopped", "e-stop"
        except BackendFailure as err:
            if control is not None and control.estopped:
                status, cause = "stopped", f"e-stop ({err.root_cause})"
            else:
                status, cause = "failed", str(err)
        except KeyboardInterrupt:
            status, cause = "interrupted", "interrupted (Ctrl-C)"
    finally:
        if env is not None:
            env.stop_arm()
        _halt(arm)
        try:
            arm.disconnect()
        except Exception:  # noqa: BLE001
            pass

    rows = _trim(log.get("rows") or (result.log if result is not None else {}))
    base = env.unwrapped if env is not None else None
    grid = base.config if base is not None else None
    if env is None:
        raise RunError("the arm could not start")  # pragma: no cover - open/connect raise first
    cells = np.array([grid.start] + [s.reached_cell for s in env.steps[: len(rows.get("action", []))]])
    metrics = result.metrics if result is not None else grid_metrics(cells, grid)
    n = len(rows.get("l_content", []))
    summary = {
        "scenario": SCENARIO, "style": cfg.style, "arch": cfg.arch, "backend": cfg.backend,
        "steps": int(metrics["steps"]), "win": bool(metrics["win"]), "partial_win": bool(metrics["partial_win"]),
        "nervous_moves": int(metrics["nervous_moves"]),
        "l_content_mean": float(np.mean(rows["l_content"])) if n else None,
        "l_style_mean": float(np.mean(rows["l_style"])) if n else None,
        "run_dir": str(run_dir), "status": status, "cause": cause,
        "seed": cfg.seed, "realtime": cfg.realtime, "wall_s": round(time.perf_counter() - t0, 3),
    }
    files = write_run_folder(run_dir, config_doc, summary, rows, env.steps,
                             joint_log_csv(env.joint_log, arm.joint_names), cells,
                             np.asarray(metrics["visited_counts"]), grid.size, grid.target)
    return RunReport(summary=summary, run_dir=run_dir, files=files, rows=rows, status=status, cause=cause)


def _trim(rows: dict) -> dict:
    """Cut the per-step log to the steps that finished (a failure leaves a half-written step)."""
    if not rows:
        return {}
    n = len(rows.get("l_content", []))
    return {k: list(v[:n]) for k, v in rows.items() if k != "step"}


def _step_event(env: EmbodiedGridEnv, rows: dict) -> dict:
    """What a live view needs after one step (plain data, safe to hand to another thread)."""
    state = env.unwrapped.state
    rec = env.steps[-1] if env.steps else None
    return {
        "step": len(rows["l_content"]), "row": state.row, "col": state.col,
        "painted": state.painted.copy(), "target": env.unwrapped.config.target,
        "action": int(rows["action"][-1]), "q_g": np.asarray(rows["q_g"][-1]).copy(),
        "q_c": np.asarray(rows["q_c"][-1]).copy(), "l_content": float(rows["l_content"][-1]),
        "l_style": float(rows["l_style"][-1]),
        "commanded_cell": rec.commanded_cell if rec else None, "reached_cell": rec.reached_cell if rec else None,
        "joint_names": tuple(env.arm.joint_names),
        "joint_position_rad": rec.joint_position_rad.copy() if rec else None,
        "move": rec.move_info() if rec else None,
    }
