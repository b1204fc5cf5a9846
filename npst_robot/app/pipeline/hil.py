"""Hardware-in-loop checks, as plain functions of a :class:`~npst_robot.control.rig.RigConfig`.

Each check opens the arm on the chosen backend (``sim``, ``yarp``, ``can``),
does one thing, closes the arm and returns a :class:`CheckReport`:

* :func:`check_connection` (``check``): connect read-only, joint names, the
  measured position inside the soft limits, the driver's effective limits no
  wider than the configured ones. Never enables motion.
* :func:`check_tracking` (``track``): one small out-and-back joint move per
  joint (default 3 deg); tracking error, final error and the lag between
  command and measurement.
* :func:`check_canvas` (``canvas``): onto the canvas (joint move to the ready
  posture), then every cell (or corners + centre) in raster order with
  Cartesian moves; reached cell (FK of the measured joints) vs commanded.
* :func:`check_latency` (``latency``): control-loop timing in real time, at
  least ``ticks`` ticks of cell-to-cell moves: per-tick compute (ruckig + IK
  + guard + driver) median / p99 / max and missed deadlines.

Figures are SI, with units in the key names. On ``sim`` the checks run on the
stepped (accelerated) clock unless ``realtime=True``; ``latency`` always runs
in real time.
"""

from __future__ import annotations

import math
import traceback
from dataclasses import dataclass, field

import numpy as np

from npst_robot.control.rig import RigConfig, build_arm, make_streamer
from npst_robot.control.streamer import CartesianStreamer, IKFailure, MoveAborted, TimingStats
from npst_robot.drivers import Arm, DriverError, load_arm_config
from npst_robot.io import to_jsonable as _jsonable
from npst_robot.kinematics.moves import MovePlanningError

CHECKS = ("check", "track", "canvas", "latency")


@dataclass
class CheckReport:
    """``{check, backend, passed, results: [...]}`` (docs/architecture.md, "Machine-readable output")."""

    check: str
    backend: str
    passed: bool
    results: list[dict] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"check": self.check, "backend": self.backend, "passed": bool(self.passed),
                "results": [_jsonable(r) for r in self.results]}

    def lines(self) -> list[str]:
        """One PASS/FAIL line per result, then the overall line."""
        out = [f"{'PASS' if r.get('passed') else 'FAIL'}  {r.get('name', '?')}: {r.get('summary', '')}"
               for r in self.results]
        out.append(f"{'PASS' if self.passed else 'FAIL'}  hil {self.check} on {self.backend}")
        return out


# ------------------------------------------------------------------ set-up


def _failure(name: str, err: BaseException) -> dict:
    result = {"name": name, "passed": False, "error": f"{type(err).__name__}: {err}", "summary": str(err)}
    if isinstance(err, MoveAborted):
        result["ticks_before_abort"] = err.partial.ticks
        result["cause"] = f"{type(err.cause).__name__}: {err.cause}"
    return result


def _run(check: str, cfg: RigConfig, body, realtime: bool | None = None) -> CheckReport:
    """Build the arm, run ``body(arm, results)``, always close; errors become FAIL results."""
    report = CheckReport(check, cfg.backend, passed=False)
    try:
        arm = build_arm(cfg, realtime)
    except Exception as err:  # noqa: BLE001 - missing backend software, bad options, ...
        report.results.append(_failure("open", err))
        return report
    try:
        try:
            arm.connect()
        except (DriverError, OSError) as err:
            report.results.append(_failure("connect", err))
            return report
        body(arm, report.results)
    except (DriverError, MoveAborted, IKFailure, MovePlanningError, OSError) as err:
        report.results.append(_failure(check, err))
    except Exception as err:  # noqa: BLE001 - a check reports, it does not crash the caller
        report.results.append(_failure(check, err))
        report.results[-1]["traceback"] = traceback.format_exc(limit=5)
    finally:
        try:
            arm.disconnect()
        except Exception:  # noqa: BLE001
            pass
    report.passed = bool(report.results) and all(r.get("passed") for r in report.results)
    return report


# ----------------------------------------------------------------- checks


def check_connection(cfg: RigConfig) -> CheckReport:
    """Connect read-only; names, measured position and limits against the config."""
    conf = load_arm_config(cfg.robot_config)

    def body(arm: Arm, results: list) -> None:
        results.append({"name": "connect", "passed": True, "summary": f"{arm.backend_name} arm connected"})
        names_ok = tuple(arm.joint_names) == tuple(conf.joint_names)
        results.append({"name": "joint_names", "passed": names_ok, "joint_names": list(arm.joint_names),
                        "summary": f"{arm.n_joints} joints" + ("" if names_ok else " (differ from the config)")})
        state = arm.read()
        q = np.asarray(state.position_rad, dtype=float)
        lo, hi = conf.limits.lower_rad, conf.limits.upper_rad
        finite = bool(np.all(np.isfinite(q)) and q.shape == lo.shape)
        inside = finite and bool(np.all((q >= lo - 1e-3) & (q <= hi + 1e-3)))
        joints = [
            {"joint": n, "position_rad": float(q[i]), "lower_rad": float(lo[i]), "upper_rad": float(hi[i]),
             "inside": bool(lo[i] - 1e-3 <= q[i] <= hi[i] + 1e-3)}
            for i, n in enumerate(conf.joint_names)
        ] if finite else []
        outside = [j["joint"] for j in joints if not j["inside"]]
        results.append({"name": "position_inside_limits", "passed": inside, "joints": joints,
                        "timestamp_s": float(state.timestamp_s),
                        "summary": "all joints inside the soft limits" if inside
                        else f"outside the soft limits: {', '.join(outside) or 'unreadable'}"})
        eff = arm.limits
        narrower = bool(np.all(eff.lower_rad >= lo - 1e-9) and np.all(eff.upper_rad <= hi + 1e-9)
                        and np.all(eff.max_velocity_rad_s <= conf.limits.max_velocity_rad_s + 1e-9))
        results.append({"name": "driver_limits", "passed": narrower,
                        "lower_rad": eff.lower_rad, "upper_rad": eff.upper_rad,
                        "max_velocity_rad_s": eff.max_velocity_rad_s,
                        "summary": "driver limits within the configured soft limits" if narrower
                        else "driver limits wider than the configured ones"})
        period_ok = arm.control_period_s > 0
        results.append({"name": "control_period", "passed": period_ok, "period_s": arm.control_period_s,
                        "summary": f"{arm.control_period_s * 1e3:.1f} ms"})

    return _run("check", cfg, body)


def _lag_ticks(sent: np.ndarray, measured: np.ndarray, max_lag: int = 10) -> int:
    """The lag (ticks) that best aligns the measurement with the command."""
    best, best_err = 0, math.inf
    for d in range(0, min(max_lag, len(sent) - 1) + 1):
        err = float(np.mean((measured[d:] - sent[: len(sent) - d]) ** 2))
        if err < best_err - 1e-15:
            best, best_err = d, err
    return best


def check_tracking(
    cfg: RigConfig,
    step_rad: float = math.radians(3.0),
    max_error_rad: float = math.radians(3.0),
    final_error_rad: float = math.radians(0.3),
    max_latency_s: float = 0.1,
) -> CheckReport:
    """Per joint: out by ``step_rad`` and back; tracking error, final error, lag."""

    def body(arm: Arm, results: list) -> None:
        streamer = make_streamer(cfg, arm)
        arm.enable()
        model = streamer.model
        q0 = np.asarray(arm.read().position_rad, dtype=float)
        if not model.within_limits(q0, model.config.limit_margin_rad):
            raise ValueError("the arm is not inside the soft limits minus the margin; "
                             "move it there before the tracking check")
        period = streamer.period_s
        for j, name in enumerate(model.joint_names):
            direction = 1.0 if q0[j] + step_rad <= model.ik_upper_rad[j] else -1.0
            goal = q0.copy()
            goal[j] += direction * step_rad
            out = streamer.move_joints(goal)
            back = streamer.move_joints(q0)
            sent = np.concatenate([out.arrays()["q_sent_rad"][:, j], back.arrays()["q_sent_rad"][:, j]])
            meas = np.concatenate([out.arrays()["q_measured_rad"][:, j], back.arrays()["q_measured_rad"][:, j]])
            lag = _lag_ticks(sent, meas)
            err_max = float(np.max(np.abs(meas - sent)))
            err_final = float(max(abs(out.q_final_rad[j] - goal[j]), abs(back.q_final_rad[j] - q0[j])))
            latency = lag * period
            ok = err_max <= max_error_rad and err_final <= final_error_rad and latency <= max_latency_s
            results.append({
                "name": f"track_{name}", "passed": ok, "joint": name, "step_rad": direction * step_rad,
                "max_tracking_error_rad": err_max, "final_error_rad": err_final,
                "latency_s": latency, "ticks": out.ticks + back.ticks,
                "settle_ticks": out.settle_ticks + back.settle_ticks,
                "summary": f"step {math.degrees(direction * step_rad):+.1f} deg, max error "
                           f"{math.degrees(err_max):.3f} deg, final {math.degrees(err_final):.4f} deg, "
                           f"lag {latency * 1e3:.0f} ms",
            })

    return _run("track", cfg, body)


def check_canvas(cfg: RigConfig, corners: bool = False, max_distance_m: float = 0.005) -> CheckReport:
    """Walk the canvas; every reached cell must equal the commanded one."""

    def body(arm: Arm, results: list) -> None:
        streamer = make_streamer(cfg, arm)
        arm.enable()
        ready = streamer.go_ready()
        results.append({"name": "ready", "passed": ready.success, "ticks": ready.ticks,
                        "reached_point_m": ready.reached_point_m,
                        "summary": f"on the canvas in {ready.ticks} ticks"})
        cells = streamer.canvas.corners_and_centre() if corners else list(streamer.canvas.raster())
        timing = []
        missed = 0
        for cell in cells:
            res = streamer.move_to_cell(cell)
            timing.extend(res.compute_s)
            missed += res.missed_deadlines
            ok = res.reached_cell == cell and res.reached.distance_m <= max_distance_m
            results.append({
                "name": f"cell_{cell[0]}_{cell[1]}", "passed": ok,
                "commanded_cell": list(cell), "reached_cell": list(res.reached_cell),
                "reached_point_m": res.reached_point_m, "distance_m": res.reached.distance_m,
                "off_plane_m": res.reached.off_plane_m, "ticks": res.ticks,
                "summary": f"commanded {cell}, reached {res.reached_cell}, "
                           f"{res.reached.distance_m * 1e3:.2f} mm from the centre",
            })
        t = TimingStats.from_samples(timing, missed)
        results.append({"name": "walk_timing", "passed": True, "ticks": t.ticks,
                        "tick_compute_s_p50": t.compute_s_p50, "tick_compute_s_p99": t.compute_s_p99,
                        "missed_deadlines": t.missed_deadlines,
                        "summary": f"{len(cells)} cells, {t.ticks} ticks"})

    return _run("canvas", cfg, body)


def check_latency(
    cfg: RigConfig,
    ticks: int = 500,
    max_p99_fraction: float = 0.5,
    max_missed_deadlines: int = 0,
) -> CheckReport:
    """Real-time control loop timing over at least ``ticks`` ticks of moves."""
    if ticks < 1:
        raise ValueError("ticks must be at least 1")

    def body(arm: Arm, results: list) -> None:
        streamer = make_streamer(cfg, arm, realtime=True)
        arm.enable()
        streamer.go_ready()
        t, k = run_timed_moves(streamer, ticks)
        period = streamer.period_s
        ok = t.compute_s_p99 <= max_p99_fraction * period and t.missed_deadlines <= max_missed_deadlines
        results.append({
            "name": "latency", "passed": ok, "ticks": t.ticks, "ticks_requested": ticks,
            "period_s": period, "tick_compute_s_p50": t.compute_s_p50,
            "tick_compute_s_p99": t.compute_s_p99, "tick_compute_s_max": t.compute_s_max,
            "missed_deadlines": t.missed_deadlines, "moves": k,
            "summary": f"{t.ticks} ticks at {period * 1e3:.0f} ms: compute p50 {t.compute_s_p50 * 1e3:.3f} ms, "
                       f"p99 {t.compute_s_p99 * 1e3:.3f} ms, max {t.compute_s_max * 1e3:.3f} ms, "
                       f"{t.missed_deadlines} missed deadlines",
        })

    return _run("latency", cfg, body, realtime=True)


def run_timed_moves(streamer: CartesianStreamer, ticks: int) -> tuple[TimingStats, int]:
    """Cell-to-cell moves (one to five cells across the middle row) until at
    least ``ticks`` ticks ran; returns their timing and the number of moves.
    Every move runs to its end, so the count may pass ``ticks`` by one move."""
    canvas = streamer.canvas
    row, mid = canvas.rows // 2, canvas.cols // 2
    pattern = [(row, mid + d) for d in (-2, 1, -1, 2, 0, -3, 1)]
    compute: list[float] = []
    missed = 0
    k = 0
    while len(compute) < ticks:
        res = streamer.move_to_cell(pattern[k % len(pattern)])
        compute.extend(res.compute_s)
        missed += res.missed_deadlines
        k += 1
    return TimingStats.from_samples(compute, missed), k


def latency_figures(report: CheckReport) -> dict:
    """The latency check's headline keys, at the top level of its JSON."""
    for r in report.results:
        if r.get("name") == "latency":
            return {k: r[k] for k in ("tick_compute_s_p50", "tick_compute_s_p99", "missed_deadlines", "ticks")}
    return {}


def run_check(name: str, cfg: RigConfig, **kwargs) -> CheckReport:
    """Dispatch by CLI name: ``check``, ``track``, ``canvas``, ``latency``."""
    fn = {"check": check_connection, "track": check_tracking, "canvas": check_canvas,
          "latency": check_latency}.get(name)
    if fn is None:
        raise ValueError(f"unknown check {name!r}; valid: {', '.join(CHECKS)}")
    return fn(cfg, **kwargs)
