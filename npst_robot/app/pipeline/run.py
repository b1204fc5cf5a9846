"""``npst-robot run`` as a plain function: NPST over one embodied grid episode.

    report = run(RunConfig(style="nervous", arch="dqn", backend="sim"))
    report.summary   # {scenario, style, arch, backend, steps, win, partial_win, nervous_moves, style_score,
                     #  l_content_mean, l_style_mean, run_dir, status, cause, wall_s}

Steps: load the content net C and the style net S (``runs/train/`` first, then
the shipped ``models/``), build the arm on the backend (an unknown backend or
missing backend software stops here, before any run folder exists), connect
and enable it (:func:`~npst_robot.control.rig.open_rig`), wrap the grid env in
the embodied env, let NPST's per-step loop drive it (so each action is a
streamed arm move and the painted cell is the measured one), then write the
run folder (``run_folder.py``). :func:`run` is three parts: the episode on the
rig (:func:`_episode`), the mapping of what ended it to a status
(:func:`_ended_by`) and the summary (:func:`_summary`).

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

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from npst_robot.app.pipeline.embodied import BackendFailure, EmbodiedGridEnv, joint_log_csv
from npst_robot.app.pipeline.run_control import ESTOP_CAUSE, RunControl, RunStopped
from npst_robot.app.pipeline.run_folder import claim_run_dir, default_run_dir, write_json, write_run_folder
from npst_robot.app.pipeline.run_report import (SCENARIO, content_reference, learned_scorer, readout_summary,
                                                run_clock, tracking_summary)
from npst_robot.control.rig import RigConfig, backend_options, build_arm, halt, open_rig
from npst_robot.drivers import NotEnabledError, UnknownBackendError
from npst_robot.envs.metrics import grid_metrics
from npst_robot.io import defer_interrupts, write_or_rescue
from npst_robot.styles import check_style
from npst_robot.vocab import check_arch

STATUSES = ("complete", "interrupted", "failed", "stopped")


class RunError(ValueError):
    """The run cannot start (bad choice, missing model, occupied run folder)."""


@dataclass
class RunConfig:
    """One ``npst-robot run`` (CLI flags map onto these fields)."""

    style: str = "nervous"
    """A registered style (npst_robot.styles): nervous, fall or your own."""
    arch: str = "dqn"
    """Q-network architecture: dqn, sqn or drqn."""
    backend: str = "sim"
    """Arm backend: a name of drivers/registry.py's BACKENDS (sim, mujoco, yarp, can)."""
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
    backend_flags: dict = field(default_factory=dict)
    """The backends' command-line settings by argparse name (``{"remote": "/teoSim/rightArm"}``,
    ``{"can_channel": "can0", "simulate_drives": True}``; drivers/settings.py declares them): those of
    ``backend`` are its options, the rest are ignored (an exclusive one is refused)."""
    robot_config: Path | None = None
    canvas_config: Path | None = None
    motion_config: Path | None = None
    max_steps: int | None = None
    """Cut the episode short (tests)."""
    device: str | None = None
    """Where the nets compute: auto (CUDA when present), cpu or cuda; None: the preset's [device]."""
    keep_task: float | None = None
    """The strength rule's task target (None: the preset's [strength] keep_task)."""
    strength: float | None = None
    """NPST's style strength set by hand (None: the strength rule chooses it, policies/strength.py)."""
    arm_factory: Callable | None = field(default=None, repr=False)
    """Tests: build the arm yourself (gets the :class:`RigConfig`)."""

    def validate(self) -> None:
        """Style and architecture; the backend is checked where the arm is built."""
        try:
            check_style(self.style)
            check_arch(self.arch)
        except ValueError as err:
            raise RunError(str(err)) from None

    def rig_config(self) -> RigConfig:
        try:
            options = backend_options(self.backend, **self.backend_flags)
        except (TypeError, ValueError) as err:
            raise RunError(str(err)) from None
        return RigConfig(backend=self.backend, robot_config=self.robot_config, canvas_config=self.canvas_config,
                         motion_config=self.motion_config, realtime=self.realtime, options=options,
                         arm_factory=self.arm_factory)

    def to_dict(self) -> dict:
        doc = asdict(self)
        doc.pop("arm_factory")
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in doc.items()}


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
    from npst_robot.policies.artifacts import find_model, missing_model_message

    out = []
    for behaviour, given in (("content", cfg.content_model), (cfg.style, cfg.style_model)):
        path = given or find_model(SCENARIO, behaviour, cfg.arch, prefer_shipped=cfg.shipped)
        if path is None:
            raise RunError(missing_model_message(SCENARIO, behaviour, cfg.arch, cfg.shipped))
        try:
            out.append(load_checkpoint(path, arch=cfg.arch, scenario=SCENARIO, behaviour=behaviour))
        except CheckpointError as exc:
            raise RunError(str(exc)) from None
    return out[0], out[1]


def model_provenance(content_path, style_path) -> dict:
    """``{content, style}``: each net's file, whether it is shipped or the user's, and how its training ended."""
    from npst_robot.policies.artifacts import describe_model

    return {"content": describe_model(content_path).to_dict(), "style": describe_model(style_path).to_dict()}


def npst_transfer_fn(cfg: RunConfig, content=None, style=None, strength_progress=None):
    """The default ``transfer``: NPST (policies/npst.py) with the preset's [npst] settings for the style and arch,
    its style strength chosen for the pair ``content``, ``style`` (checkpoints) by the strength rule
    (policies/strength.py; ``cfg.strength`` sets it by hand). Without the checkpoints the preset's strength
    is used as it stands. ``strength_progress(done, total, value)`` while the rule searches."""
    from npst_robot.policies.compute import ComputeConfig
    from npst_robot.policies.npst import NPSTConfig, npst_transfer
    from npst_robot.policies.strength import preset_choice, resolve_strength

    npst_cfg = NPSTConfig.from_preset(cfg.preset, scenario=SCENARIO, style=cfg.style, arch=cfg.arch)
    device = ComputeConfig.from_preset(cfg.preset, SCENARIO, device=cfg.device).torch_device()
    if content is not None and style is not None:
        choice = resolve_strength(content, style, cfg.arch, SCENARIO, cfg.style, npst_cfg, cfg.preset,
                                  keep_task=cfg.keep_task, strength=cfg.strength, device=device,
                                  progress=strength_progress)
    else:
        choice = preset_choice(npst_cfg, "no nets given to choose for")
    npst_cfg = choice.apply(npst_cfg)

    def transfer(content_net, style_net, env, progress):
        return npst_transfer(content_net, style_net, cfg.arch, SCENARIO, npst_cfg, seed=cfg.seed, env=env,
                             device=device,
                             max_steps=cfg.max_steps, progress=progress)

    def warm_up(content_net, style_net):
        # Two NPST steps on the bare grid env: imports (torch's optimizer
        # machinery, scipy's solver), kernels and allocators are ready before
        # the arm is enabled. Neither net is modified.
        npst_transfer(content_net, style_net, cfg.arch, SCENARIO, npst_cfg, seed=cfg.seed, max_steps=2)

    transfer.settings = npst_cfg.to_dict()
    transfer.strength = choice
    transfer.warm_up = warm_up
    return transfer


def run(cfg: RunConfig, transfer=None, control: RunControl | None = None,
        on_step: Callable[[dict], None] | None = None, on_start: Callable[[EmbodiedGridEnv], None] | None = None,
        on_strength: Callable[[int, int, float], None] | None = None) -> RunReport:
    """Run NPST over one embodied episode and write the run folder.

    ``on_strength(done, total, value)``: progress of the strength rule's search, where the
    pair's strength is not stored yet (policies/strength.py)."""
    cfg.validate()
    content, style = load_nets(cfg)
    try:
        transfer = transfer or npst_transfer_fn(cfg, content, style, on_strength)
    except ValueError as err:  # --strength on an objective without one
        raise RunError(str(err)) from None
    strength = getattr(transfer, "strength", None)
    rig_cfg = cfg.rig_config()
    try:
        arm = build_arm(rig_cfg)  # built, not connected: nothing to release if the folder is refused
    except UnknownBackendError as err:
        raise RunError(str(err)) from None
    run_dir = claim_run_dir(cfg.out or default_run_dir(cfg.style, cfg.arch, cfg.backend))
    config_doc = {"scenario": SCENARIO, **cfg.to_dict(), "content_model": str(content.path),
                  "style_model": str(style.path), "npst": getattr(transfer, "settings", None),
                  "strength": None if strength is None else strength.to_dict(),
                  "models": model_provenance(content.path, style.path)}
    write_json(run_dir / "config.json", config_doc)
    warm_up = getattr(transfer, "warm_up", None)  # optional: a test's transfer has none
    if warm_up is not None:
        warm_up(content.net, style.net)  # nothing heavy once the arm is enabled
    t0 = time.perf_counter()
    try:
        episode = _episode(rig_cfg, arm, lambda env, progress: transfer(content.net, style.net, env, progress),
                           control, on_step, on_start)
    except BaseException:  # the rig did not connect or enable: no step ran, so no run folder is left behind
        discard_unstarted(run_dir)
        raise
    status, cause = episode.status, episode.cause
    summary, rows, cells, metrics = _summary(cfg, episode, run_dir, t0)
    summary["strength"] = None if strength is None else strength.summary()
    scorer = learned_scorer(cfg.style)
    summary["style_score"] = None if scorer is None else round(scorer.score(cells), 4)
    summary["content_run"] = content_reference(content.net, cfg.arch, cfg.seed, scorer)
    grid = episode.env.unwrapped.config
    joints = joint_log_csv(episode.env.joint_log, arm.joint_names)
    picture, why = arm.render_picture()  # mujoco with an offscreen GL: the arm as the episode left it
    summary["picture"] = "arm.png" if picture is not None else None
    if picture is None and cfg.backend == "mujoco":
        summary["picture_skipped"] = why

    def write(folder: Path) -> dict:
        summary["run_dir"] = str(folder)  # the rescue folder when the run's own cannot be written
        return write_run_folder(folder, config_doc, summary, rows, episode.env.steps,
                                joints, cells, np.asarray(metrics["visited_counts"]), grid.size, grid.target,
                                picture=picture)

    # a full or read-only disk never loses the finished run: it goes whole to runs/rescued/ and the
    # OutputError names both folders (io.write_or_rescue)
    files = write_or_rescue(write, run_dir, f"run-{cfg.style}-{cfg.arch}-{cfg.backend}")
    return RunReport(summary=summary, run_dir=run_dir, files=files, rows=rows, status=status, cause=cause)


def discard_unstarted(run_dir: Path) -> None:
    """Remove the folder of a run whose arm never started (it holds only its own config.json): a backend
    that cannot connect leaves no orphan folder for the Results list and ``replay`` to trip over."""
    try:
        if {p.name for p in run_dir.iterdir()} <= {"config.json"}:
            (run_dir / "config.json").unlink(missing_ok=True)
            run_dir.rmdir()
    except OSError:
        pass  # a folder that cannot be removed stays, holding config.json only


@dataclass
class _Episode:
    """What one episode on the rig left: the env, NPST's result and log, how it ended."""

    env: EmbodiedGridEnv
    result: object | None
    log_rows: dict
    status: str = "complete"
    cause: str | None = None


def _episode(rig_cfg: RigConfig, arm, transfer, control, on_step, on_start) -> _Episode:
    """Connect and enable ``arm``, run ``transfer(env, progress)`` on it; always
    stop, disable and disconnect the arm. Connect/enable errors propagate."""
    rig = open_rig(rig_cfg, arm=arm)
    env = None
    try:
        if control is not None:
            control.attach(rig.arm)
        env = EmbodiedGridEnv(rig.streamer)
        if on_start is not None:
            on_start(env)
        log: dict = {}

        def progress(step, rows):
            log["rows"] = rows
            if on_step is not None:
                on_step(_step_event(env, rows))
            if control is not None:
                control.checkpoint()

        episode = _Episode(env, None, log)
        try:
            episode.result = transfer(env, progress)
        except KeyboardInterrupt as err:
            halt(rig.arm)  # Ctrl-C: stop and disable the arm before anything else
            episode.status, episode.cause = _ended_by(err, control)
        except (RunStopped, BackendFailure) as err:
            episode.status, episode.cause = _ended_by(err, control)
        return episode
    finally:
        with defer_interrupts(reraise=False):  # a second Ctrl-C cannot cut the stop or lose the episode
            if env is not None:
                env.stop_arm()
            rig.close()


def _ended_by(err: BaseException, control: RunControl | None) -> tuple[str, str]:
    """(status, cause) for what ended an episode early."""
    if isinstance(err, RunStopped):
        return "stopped", ESTOP_CAUSE
    if isinstance(err, BackendFailure):
        if control is not None and control.estopped:
            if isinstance(err.root_cause, NotEnabledError):
                # The e-stop disabled the arm under a running move: that refusal
                # is its consequence, not a second cause.
                return "stopped", ESTOP_CAUSE
            return "stopped", f"{ESTOP_CAUSE}; the backend also reported {err.root_cause}"
        return "failed", str(err)
    return "interrupted", "interrupted (Ctrl-C)"


def _summary(cfg: RunConfig, episode: _Episode, run_dir: Path, t0: float):
    """(summary, rows, cells, metrics) of a finished or cut-short episode."""
    result, env = episode.result, episode.env
    rows = _trim(episode.log_rows.get("rows") or (result.log if result is not None else {}))
    grid = env.unwrapped.config
    cells = np.array([grid.start] + [s.reached_cell for s in env.steps[: len(rows.get("action", []))]])
    metrics = result.metrics if result is not None else grid_metrics(cells, grid)
    n = len(rows.get("l_content", []))
    summary = {
        "scenario": SCENARIO, "style": cfg.style, "arch": cfg.arch, "backend": cfg.backend,
        "steps": int(metrics["steps"]), "win": bool(metrics["win"]), "partial_win": bool(metrics["partial_win"]),
        "nervous_moves": int(metrics["nervous_moves"]), "mean_row": float(metrics["mean_row"]),
        "l_content_mean": float(np.mean(rows["l_content"])) if n else None,
        "l_style_mean": float(np.mean(rows["l_style"])) if n else None,
        "run_dir": str(run_dir), "status": episode.status, "cause": episode.cause,
        "seed": cfg.seed, **run_clock(env.arm), "wall_s": round(time.perf_counter() - t0, 3),
        "tracking": tracking_summary(env.steps), "canvas_readout": readout_summary(env, cells),
    }
    return summary, rows, cells, metrics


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
