"""The update-breakdown benchmark's parts on the grid SQN: every FLOP lands in a timed family (no timing assertions)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch

from npst_robot.policies.compute import CPU_ONLY, ComputeConfig

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_update_breakdown.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("npst_bench_update_breakdown", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_families_hold_every_flop_of_the_update(bench):
    result = bench.breakdown("grid", "sqn", CPU_ONLY, reps=4)
    families = {f["family"]: f for f in result["families"]}
    assert {"conv forward", "conv backward", "matmul forward (addmm)"} <= set(families)
    assert sum(f["gflop"] for f in families.values()) == pytest.approx(result["gflop"], abs=2e-3)
    assert result["gflop"] == pytest.approx(0.093, abs=0.002)  # the grid SQN update, as bench_qlearning counts it
    assert all(f["ms"] > 0 and f["gflop"] > 0 for f in families.values())
    assert result["update_ms"] > 0 and result["rest_top"]


def test_cpu_info_and_the_ceiling(bench):
    info = bench.cpu_info()
    assert isinstance(info["model"], str) and info["model"]
    if Path("/proc/cpuinfo").exists():
        assert set(info["flags"]) == set(bench.FLAGS)
        assert all(isinstance(v, bool) for v in info["flags"].values())
    assert bench.gemm_gflops(torch.float32, n=128, reps=2) > 0


def test_adam_steps_times_every_kernel_on_the_nets_own_parameters(bench):
    from npst_robot.envs import make_env
    from npst_robot.policies.qnets import build_qnet, n_parameters

    result = bench.adam_steps("grid", "sqn", reps=3)
    env = make_env("grid")
    size = env.observation_space.shape[-1]
    assert result["n_parameters"] == n_parameters(build_qnet("sqn", (4, size, size), env.action_space.n))
    assert set(result) == {"n_parameters", "fused", "foreach", "loop"}
    assert all(result[k] > 0 for k in ("fused", "foreach", "loop"))


def test_ceilings_add_bf16_only_where_the_preset_computes_in_it(bench, monkeypatch):
    monkeypatch.setattr(bench, "gemm_gflops", lambda dtype, **_: 100.0 if dtype == torch.float32 else 900.0)
    assert bench.ceilings("fp32") == {"fp32": 100.0}
    assert bench.ceilings("bf16") == {"fp32": 100.0, "bf16": 900.0}


def test_padding_rows_time_both_paths_and_count_the_padding(bench):
    result = bench.padding_rows("grid", ComputeConfig.from_preset("fast", "grid"), reps=4)
    assert result["skipped_ms"] > 0 and result["computed_ms"] > 0
    assert 0 < result["padded_share"] < 0.5     # random grid episodes: some windows are shorter than 8
