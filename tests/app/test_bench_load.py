"""The load benchmark's short version: runs complete beside a CPU burner (no timing assertions)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_load.py"


def _bench():
    spec = importlib.util.spec_from_file_location("npst_bench_load", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("backend", ["sim", "can"])
def test_a_short_run_completes_beside_a_cpu_burner(backend):
    bench = _bench()
    (result,) = bench.measure([backend], runs=1, burners=1, steps=1, in_process=True)
    assert result["backend"] == backend and result["runs"] == 1
    assert result["completed"] == 1, result["causes"]
    run = result["per_run"][0]
    assert run["steps"] == 1 and run["ticks"] > 0
    assert run["missed_deadlines"] >= 0 and run["worst_tick_s"] > 0
    assert run["clock"] == "wall"
