"""What physics tells the user: the content, nervous and fall runs on mujoco against the kinematic sim.

    python scripts/physics_study.py                 # the shipped grid DQN nets, seed 0
    python scripts/physics_study.py --arch drqn --json

For each backend and policy (the content net alone, NPST nervous, NPST fall; the strength
as `npst-robot run` chooses it) one embodied grid episode from the fixed start, then per
run: the tool tracking error over every control tick (the distance between the tool points
of the command sent and of the joints measured right after it: mean, p99, max), the cells
whose reached cell differs from the commanded one, the cells the backend's own read-out
(mujoco: the brush) disagrees on, and the time per cell (move plus settle ticks at the
control period). Nothing is trained; a study, not a test.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def tick_errors(model, joint_log: list[dict]) -> np.ndarray:
    """Per tick: |FK(sent) - FK(measured)| in metres."""
    out = []
    for row in joint_log:
        if row.get("q_measured_rad") is None:
            continue
        out.append(float(np.linalg.norm(model.tcp_position(np.asarray(row["q_sent_rad"]))
                                        - model.tcp_position(np.asarray(row["q_measured_rad"])))))
    return np.asarray(out)


def content_episode(backend: str, arch: str, seed: int):
    """The content net alone on the arm: (steps, joint_log, readout)."""
    from npst_robot.app.pipeline.embodied import EmbodiedGridEnv
    from npst_robot.control.rig import RigConfig, open_rig
    from npst_robot.policies.artifacts import shipped_model_dir
    from npst_robot.policies.checkpoints import load_checkpoint
    from npst_robot.policies.agent import QPolicy

    ckpt = load_checkpoint(shipped_model_dir("grid", "content", arch) / "model.safetensors", arch=arch,
                           scenario="grid", behaviour="content")
    policy = QPolicy(ckpt.net, arch, "grid")
    with open_rig(RigConfig(backend=backend)) as rig:
        env = EmbodiedGridEnv(rig.streamer)
        obs, _ = env.reset(seed=seed)
        policy.observe(obs)
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(int(np.argmax(policy.q_values())))
            policy.observe(obs)
            done = term or trunc
        return list(env.steps), list(env.joint_log), env.canvas_readout()


def styled_episode(backend: str, style: str, arch: str, seed: int, out: Path):
    """NPST on the arm through the run pipeline: (steps, joint_log, readout, strength value)."""
    from npst_robot.app.pipeline import run as run_mod

    captured = {}
    real = run_mod._summary

    def keep(cfg, episode, run_dir, t0):
        captured["env"] = episode.env
        return real(cfg, episode, run_dir, t0)

    run_mod._summary = keep
    try:
        report = run_mod.run(run_mod.RunConfig(style=style, arch=arch, backend=backend, seed=seed, shipped=True,
                                               out=out))
    finally:
        run_mod._summary = real
    env = captured["env"]
    if report.status != "complete":
        raise RuntimeError(f"{style} on {backend}: {report.status}: {report.cause}")
    return list(env.steps), list(env.joint_log), env.canvas_readout(), (report.summary.get("strength") or {})


def measure(model, steps, joint_log, readout, period: float) -> dict:
    err = tick_errors(model, joint_log)
    moving = [s for s in steps if s.ticks]
    from npst_robot.envs import make_env

    reached = [tuple(make_env("grid").unwrapped.config.start)] + [tuple(s.reached_cell) for s in steps]
    out = {"steps": len(steps), "ticks": int(err.size),
           "tool_error_mm_mean": 1e3 * float(err.mean()) if err.size else 0.0,
           "tool_error_mm_p99": 1e3 * float(np.percentile(err, 99)) if err.size else 0.0,
           "tool_error_mm_max": 1e3 * float(err.max()) if err.size else 0.0,
           "reached_not_commanded": sum(tuple(s.commanded_cell) != tuple(s.reached_cell) for s in steps),
           "time_per_cell_s": float(np.mean([(s.ticks + s.settle_ticks) * period for s in moving])) if moving else 0.0,
           "settle_ticks_mean": float(np.mean([s.settle_ticks for s in moving])) if moving else 0.0}
    if readout is not None:
        out["brush_disagrees"] = len(set(readout) ^ set(reached))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--arch", default="dqn", choices=("dqn", "sqn", "drqn"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    from npst_robot.drivers import load_arm_config
    from npst_robot.kinematics.model import ArmModel
    from npst_robot.vocab import STYLES

    model = ArmModel.from_config()
    period = load_arm_config().control_period_s
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for backend in ("sim", "mujoco"):
            steps, log, readout = content_episode(backend, args.arch, args.seed)
            rows.append({"backend": backend, "policy": "content", **measure(model, steps, log, readout, period)})
            for style in STYLES:
                steps, log, readout, _ = styled_episode(backend, style, args.arch, args.seed,
                                                        Path(tmp) / f"{backend}-{style}")
                rows.append({"backend": backend, "policy": style, **measure(model, steps, log, readout, period)})
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"grid, {args.arch}, seed {args.seed}: tool tracking error per tick (mm), cells, time per cell")
    print("| backend | policy | steps | ticks | tool error mean | p99 | max | reached != commanded | "
          "brush disagrees | time per cell (s) | settle ticks |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['backend']} | {r['policy']} | {r['steps']} | {r['ticks']} | {r['tool_error_mm_mean']:.3f} | "
              f"{r['tool_error_mm_p99']:.3f} | {r['tool_error_mm_max']:.3f} | {r['reached_not_commanded']} | "
              f"{r.get('brush_disagrees', '-')} | {r['time_per_cell_s']:.3f} | {r['settle_ticks_mean']:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
