#!/usr/bin/env python3
"""Where one Q-learning update's time goes on this CPU, and how close its kernels run to the CPU's GEMM ceiling.

    python benchmarks/bench_update_breakdown.py [--scenario catch] [--archs dqn,sqn] [--reps 20] [--json]

One torch thread, the same update as ``bench_qlearning.py``'s ``update_ms``
(online + target forward, backward, Adam step; batch 32, DRQN 32 windows of 8),
in one run:

1. The CPU: its model name, clock and the instruction-set flags that decide the
   compute path (avx2, fma, avx512f, avx512_bf16, amx_bf16), and the precision the
   fast preset's ``precision = "auto"`` resolves to here.
2. The ceiling: the GFLOP/s of one large fp32 matrix product (and bf16, where the
   CPU has native bf16) on one thread, the best this core does on dense arithmetic.
3. The alternatives, side by side: the update's ms for each conv layout
   (channels_last or NCHW), Adam kernel (fused or foreach) and convolution backend
   (oneDNN or PyTorch's native kernels), at the preset's precision.
4. The breakdown of the preset's path: per operator family (convolution forward,
   convolution backward, matrix products forward and backward) its ms per update
   from ``torch.profiler``, its GFLOP per update from ``FlopCounterMode``, the
   achieved GFLOP/s and its share of the ceiling (measured again right before the
   breakdown, as the host's speed drifts); then what is left (casts, Adam,
   activations, the loss), with its largest operators.
5. The Adam step alone, fused against foreach (and the per-parameter loop), on the
   net's own parameters and gradients: the kernels take turns, one step each, for
   ``--reps`` rounds, so that a drift of the host's speed falls on all of them alike;
   the median ms per step. It bounds what the Adam choice can change in (3).
6. DRQN: the preset's path with the padding of windows shorter than 8 transitions
   skipped (as training does) against computed, taking turns, and the share of the
   frames that is padding.

``--json`` prints one document ``{"cpu": ..., "ceiling": ..., "rows": [...]}``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

torch.set_num_threads(1)
sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_qlearning, beside this file

from bench_qlearning import _ms_per_update, _update_setup  # noqa: E402
from npst_robot.envs import make_env  # noqa: E402
from npst_robot.policies.compute import ComputeConfig, cpu_fields  # noqa: E402
from npst_robot.policies.qnets import build_qnet, default_frames  # noqa: E402

FLAGS = ("avx2", "fma", "avx512f", "avx512_bf16", "amx_bf16")
# profiler event name -> (family label, FlopCounterMode op name)
FAMILIES = {
    "aten::convolution": ("conv forward", "convolution"),
    "aten::convolution_backward": ("conv backward", "convolution_backward"),
    "aten::addmm": ("matmul forward (addmm)", "addmm"),
    "aten::mm": ("matmul (mm: backward, LSTM)", "mm"),
    "aten::bmm": ("batched matmul", "bmm"),
}


def cpu_info() -> dict:
    """Model name, MHz and the compute-path flags from /proc/cpuinfo (Linux); the machine string elsewhere."""
    info = {"model": platform.processor() or platform.machine(), "mhz": None, "flags": {}}
    fields = cpu_fields()
    if fields:
        info["model"] = fields.get("model name", info["model"])
        info["family"] = fields.get("cpu family")
        info["mhz"] = float(fields["cpu MHz"]) if "cpu MHz" in fields else None
        flags = set(fields.get("flags", "").split())
        info["flags"] = {f: f in flags for f in FLAGS}
    return info


def gemm_gflops(dtype: torch.dtype, n: int = 1536, reps: int = 10) -> float:
    """GFLOP/s of an n x n x n matrix product on one thread (best of ``reps``)."""
    a, b = torch.randn(n, n).to(dtype), torch.randn(n, n).to(dtype)
    for _ in range(2):
        torch.mm(a, b)
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - t0)
    return 2 * n ** 3 / best / 1e9


def ceilings(precision: str) -> dict[str, float]:
    """The fp32 GEMM ceiling, and the bf16 one where the preset computes in bf16."""
    ceiling = {"fp32": round(gemm_gflops(torch.float32), 1)}
    if precision == "bf16":
        ceiling["bf16"] = round(gemm_gflops(torch.bfloat16), 1)
    return ceiling


def variants(scenario: str, arch: str, precision: str, reps: int) -> list[dict]:
    """The update's ms (best of two rounds) for each layout x Adam kernel x conv backend."""
    rows = []
    for layout in (True, False):
        for optimizer in ("fused", "foreach"):
            for onednn in (True, False):
                torch.backends.mkldnn.enabled = onednn
                try:
                    compute = ComputeConfig(precision=precision, channels_last=layout, optimizer=optimizer)
                    ms = min(_ms_per_update(*_update_setup(scenario, arch, compute, reps)) for _ in range(2))
                finally:
                    torch.backends.mkldnn.enabled = True
                rows.append({"channels_last": layout, "optimizer": optimizer,
                             "conv_backend": "onednn" if onednn else "native", "update_ms": round(ms, 2)})
    return rows


def padding_rows(scenario: str, compute: ComputeConfig, reps: int) -> dict:
    """DRQN on ``compute``'s path: the windows' padding skipped (as trained) and computed, taking turns."""
    step, batches = _update_setup(scenario, "drqn", compute, reps)
    computed = [dataclasses.replace(b, lengths=None) for b in batches]
    times = {"skipped": [], "computed": []}
    for _ in range(3):
        times["skipped"].append(_ms_per_update(step, batches))
        times["computed"].append(_ms_per_update(step, computed))
    # per window of n transitions (L at most): the online net sees frames 0..L-1, the target 0..L
    window = batches[0].frames.shape[1] - 1
    n = np.concatenate([b.lengths for b in batches])
    kept = (np.minimum(n + 1, window) + n + 1).sum() / ((2 * window + 1) * len(n))
    return {"skipped_ms": round(min(times["skipped"]), 2), "computed_ms": round(min(times["computed"]), 2),
            "padded_share": round(float(1 - kept), 3)}


def adam_steps(scenario: str, arch: str, reps: int) -> dict:
    """Median ms of one Adam step per kernel, taking turns step by step on the same parameters and gradients."""
    torch.manual_seed(0)
    env = make_env(scenario)
    size = env.observation_space.shape[-1]
    net = build_qnet(arch, (default_frames(arch), size, size), env.action_space.n)
    for p in net.parameters():
        p.grad = torch.randn_like(p) * 1e-3
    kernels = {"fused": {"fused": True}, "foreach": {"foreach": True}, "loop": {"foreach": False}}
    opts = {name: torch.optim.Adam(net.parameters(), lr=1e-4, **kw) for name, kw in kernels.items()}
    times: dict[str, list[float]] = {name: [] for name in opts}
    for r in range(reps + 3):
        for name, opt in opts.items():
            t0 = time.perf_counter()
            opt.step()
            if r >= 3:  # the first rounds allocate the moment buffers
                times[name].append(1e3 * (time.perf_counter() - t0))
    return {"n_parameters": sum(p.numel() for p in net.parameters()),
            **{name: round(statistics.median(t), 2) for name, t in times.items()}}


def breakdown(scenario: str, arch: str, compute: ComputeConfig, reps: int) -> dict:
    """Per operator family: ms per update (profiler), GFLOP per update (flop counter), GFLOP/s; and the rest."""
    from torch.profiler import ProfilerActivity, profile
    from torch.utils.flop_counter import FlopCounterMode

    step, batches = _update_setup(scenario, arch, compute, reps)
    clean_ms = _ms_per_update(step, batches)
    with FlopCounterMode(display=False) as counter:
        step(batches[0])
    flops = {str(op).split(".")[1] if "." in str(op) else str(op): n
             for op, n in counter.get_flop_counts().get("Global", {}).items()}
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for b in batches:
            step(b)
    events = {e.key: e for e in prof.key_averages()}
    total_ms = sum(e.self_cpu_time_total for e in events.values()) / 1e3 / len(batches)
    families, counted_ms = [], 0.0
    for name, (label, op) in FAMILIES.items():
        if name not in events:
            continue
        ms = events[name].cpu_time_total / 1e3 / len(batches)
        gflop = flops.get(op, 0) / 1e9
        counted_ms += ms
        families.append({"family": label, "ms": round(ms, 2), "gflop": round(gflop, 3),
                         "gflop_per_s": round(gflop / ms * 1e3, 1) if ms else None})
    # the families and the operators that call them or run inside them
    inside = set(FAMILIES) | {"aten::" + n for n in ("conv2d", "_convolution", "mkldnn_convolution",
                                                     "_mkldnn_convolution_backward", "linear")}
    rest = sorted((e for e in events.values() if e.key not in inside and e.self_cpu_time_total > 0),
                  key=lambda e: -e.self_cpu_time_total)
    return {"update_ms": round(clean_ms, 2), "profiled_ms": round(total_ms, 2), "families": families,
            "rest_ms": round(total_ms - counted_ms, 2),
            "rest_top": [{"op": e.key, "ms": round(e.self_cpu_time_total / 1e3 / len(batches), 2)} for e in rest[:6]],
            "gflop": round(sum(flops.values()) / 1e9, 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="catch", choices=("catch", "grid"))
    parser.add_argument("--archs", default="dqn,sqn", help="comma-separated: dqn, sqn, drqn")
    parser.add_argument("--reps", type=int, default=20, help="updates per timing (default 20)")
    parser.add_argument("--json", action="store_true", help="print one JSON document instead of the tables")
    args = parser.parse_args()
    cpu = cpu_info()
    fast = ComputeConfig.from_preset("fast", args.scenario)
    precision = "bf16" if fast.use_bf16() else "fp32"
    ceiling = ceilings(precision)
    if not args.json:
        flags = " ".join(f"{f}={'yes' if v else 'no'}" for f, v in cpu["flags"].items())
        print(f"CPU: {cpu['model']} (family {cpu.get('family')}, {cpu['mhz']} MHz reported); {flags}")
        print(f"fast preset precision here: {precision}; one-thread GEMM ceiling: "
              + ", ".join(f"{k} {v} GFLOP/s" for k, v in ceiling.items()), flush=True)
    rows = []
    for arch in args.archs.split(","):
        row = {"scenario": args.scenario, "arch": arch, "precision": precision,
               "variants": variants(args.scenario, arch, precision, args.reps),
               # measured again right before the breakdown it is set against: a shared host's
               # speed drifts by more than 10 % over the minutes the variants take
               "ceiling_gflop_per_s": ceilings(precision),
               "preset_path": breakdown(args.scenario, arch, fast, args.reps),
               "adam_step_ms": adam_steps(args.scenario, arch, max(args.reps, 10))}
        if arch == "drqn":
            row["padding"] = padding_rows(args.scenario, fast, args.reps)
        rows.append(row)
        if args.json:
            continue
        print(f"\n{args.scenario} {arch}, {precision}: update ms per compute path")
        print(f"  {'layout':13s} {'Adam':8s} {'conv':7s} {'ms':>7s}")
        for v in row["variants"]:
            print(f"  {'channels_last' if v['channels_last'] else 'NCHW':13s} {v['optimizer']:8s} "
                  f"{v['conv_backend']:7s} {v['update_ms']:7.2f}")
        b = row["preset_path"]
        peak = row["ceiling_gflop_per_s"][precision]
        print(f"  one-thread GEMM ceiling right before the breakdown: {peak} GFLOP/s")
        print(f"  preset path: {b['update_ms']:.2f} ms per update ({b['profiled_ms']:.2f} under the profiler), "
              f"{b['gflop']:.3f} GFLOP, {b['gflop'] / b['update_ms'] * 1e3:.1f} GFLOP/s overall")
        print(f"  {'family':30s} {'ms':>7s} {'GFLOP':>7s} {'GFLOP/s':>8s} {'of ceiling':>10s}")
        for f in b["families"]:
            share = f"{100 * f['gflop_per_s'] / peak:.0f} %" if f["gflop_per_s"] else "-"
            print(f"  {f['family']:30s} {f['ms']:7.2f} {f['gflop']:7.3f} {f['gflop_per_s'] or 0:8.1f} {share:>10s}")
        print(f"  {'the rest':30s} {b['rest_ms']:7.2f}: "
              + ", ".join(f"{t['op']} {t['ms']:.2f}" for t in b["rest_top"]), flush=True)
        a = row["adam_step_ms"]
        print(f"  Adam step alone ({a['n_parameters']:,} parameters, kernels taking turns, median ms): "
              f"fused {a['fused']:.2f}, foreach {a['foreach']:.2f}, loop {a['loop']:.2f}", flush=True)
        if "padding" in row:
            pad = row["padding"]
            print(f"  windows' padding ({100 * pad['padded_share']:.1f} % of the frames through the nets): "
                  f"skipped {pad['skipped_ms']:.2f} ms per update, computed {pad['computed_ms']:.2f} ms "
                  "(the preset's path, taking turns, best of 3)", flush=True)
    if args.json:
        print(json.dumps({"cpu": cpu, "ceiling_gflop_per_s": ceiling, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
