"""The local process executor: scheduling, retries, failures, and what Ctrl-C and SIGTERM leave behind.

The graphs here are made of tests/app/graph_jobs.py's sleeps and flaky jobs (the
workers import that module through PYTHONPATH). The interrupt tests run a driver in a
child process, signal it, and look for every process it had started under /proc.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from npst_robot.app.cli.main import main
from npst_robot.app.reproduce.executors import ProcessExecutor, job_resources
from npst_robot.app.reproduce.graph import marker_path, plan, run_graph
from npst_robot.app.reproduce.jobs import build_graph

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _load_graph_jobs():
    """tests/app/graph_jobs.py as the module ``graph_jobs`` (the name its workers import it by)."""
    import importlib.util

    if str(HERE) not in sys.path:  # spawned workers start from this process's sys.path, not PYTHONPATH
        sys.path.insert(0, str(HERE))
    if "graph_jobs" not in sys.modules:
        spec = importlib.util.spec_from_file_location("graph_jobs", HERE / "graph_jobs.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["graph_jobs"] = module
        spec.loader.exec_module(module)
    return sys.modules["graph_jobs"]


gj = _load_graph_jobs()
descendants, alive, wait_for, interrupt = gj.descendants, gj.alive, gj.wait_for, gj.interrupt


@pytest.fixture
def graph_jobs(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", _env()["PYTHONPATH"])
    return gj


def test_retries_failures_and_dependency_order(graph_jobs, tmp_path):
    out = tmp_path / "out"
    g = {
        # slow runs until after_a's marker is written (at most 60 s): with a wave barrier
        # after_a could not start before slow ended, so slow would finish first
        "slow": {"fn": "sleep", "deps": [], "cost": 5,
                 "kwargs": {"s": 60.0, "until": str(marker_path(out / "jobs", "after_a")),
                            "out": str(out / "slow.json")}},
        "a": {"fn": "sleep", "deps": [], "kwargs": {"s": 0.0, "out": str(out / "a.json")}},
        "after_a": {"fn": "sleep", "deps": ["a"], "kwargs": {"s": 0.0, "out": str(out / "after_a.json")}},
        "flaky": {"fn": "flaky", "deps": [], "kwargs": {"fails": 1, "counter": str(tmp_path / "c1"),
                                                        "out": str(out / "flaky.json")}},
        "bad": {"fn": "flaky", "deps": [], "kwargs": {"fails": 9, "counter": str(tmp_path / "c2"),
                                                      "out": str(out / "bad.json")}},
        "needs_bad": {"fn": "sleep", "deps": ["bad"], "kwargs": {"s": 0.0, "out": str(out / "nb.json")}},
        "report": {"fn": "sleep", "deps": ["needs_bad", "slow"], "run_if_deps_fail": True,
                   "kwargs": {"s": 0.0, "out": str(out / "report.json")}},
    }
    lines = []
    summary = run_graph(g, out, graph_jobs.run, log=lines.append, executor=ProcessExecutor(2), retries=1)
    assert summary["failed"] == {"bad": "RuntimeError: flaky failure 2"}
    assert summary["blocked"] == ["needs_bad"] and summary["jobs_run"] == 6
    # retried once: the flaky job succeeded on its second attempt, the bad one failed twice
    assert len((tmp_path / "c1").read_text().splitlines()) == 2
    assert len((tmp_path / "c2").read_text().splitlines()) == 2
    assert "retry flaky (attempt 2 of 2): RuntimeError: flaky failure 1" in lines
    for j in ("slow", "a", "after_a", "flaky", "report"):
        assert marker_path(out / "jobs", j).exists(), j
    assert not marker_path(out / "jobs", "bad").exists() and (out / "jobs" / "bad.failed.json").exists()
    # no wave barrier: after_a (second wave) finished while the slow first-wave job still ran
    done = [m.split()[1] for m in lines if m.startswith("done ")]
    assert done.index("after_a") < done.index("slow")
    # the next run retries only the failed job and what depends on it
    todo, _ = plan(g, out / "jobs")
    assert todo == {"bad", "needs_bad", "report"}


def test_job_resources():
    assert job_resources({"kwargs": {}}) == {"num_cpus": 1, "num_gpus": 0}
    assert job_resources({"kwargs": {"device": "cuda:1"}}) == {"num_cpus": 1, "num_gpus": 1}
    assert job_resources({"kwargs": {"device": "cpu"}, "resources": {"num_cpus": 4}}) == {"num_cpus": 4,
                                                                                           "num_gpus": 0}


def test_executor_flags_are_checked_before_any_work(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["reproduce", "--scenario", "grid", "--out", str(out), "--ray-address", "127.0.0.1:1"]) == 2
    assert "--ray-address 127.0.0.1:1 needs --executor ray" in capsys.readouterr().err
    assert main(["reproduce", "--scenario", "grid", "--out", str(out), "--retries", "-1"]) == 2
    assert "--retries -1 is negative" in capsys.readouterr().err
    assert not out.exists()


# ------------------------------------------------------------------ interrupts


pytestmark_linux = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


@pytestmark_linux
@pytest.mark.parametrize("signals, ignore_term, limit", [
    ([signal.SIGINT], False, 5.0),
    ([signal.SIGTERM], False, 5.0),
    # jobs that ignore SIGTERM: a second Ctrl-C kills them without the grace period
    ([signal.SIGINT, signal.SIGINT], True, 3.0),
])
def test_interrupted_graph_records_finished_jobs_and_leaves_no_process(tmp_path, signals, ignore_term, limit):
    out = tmp_path / "out"
    cmd = [sys.executable, str(HERE / "graph_jobs.py"), str(out)] + (["--ignore-term"] if ignore_term else [])
    proc = subprocess.Popen(cmd, env=_env(), stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        lines = wait_for(proc, "start slow/1")
        started = descendants(proc.pid)
        assert len(started) >= 3  # two workers and the resource tracker
        took, rest = interrupt(proc, signals)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, rest
    assert took < limit, (took, rest)
    done = {m.split()[1] for m in lines + rest if m.startswith("done ")}
    assert done == {"quick/0", "quick/1"}
    for j in done:
        assert marker_path(out / "jobs", j).exists()
    assert not marker_path(out / "jobs", "slow/0").exists() and not (out / "s0.json").exists()
    summary = json.loads(proc.stdout.read())
    assert summary["interrupted"] == signals[0].name and summary["cancelled"] == ["slow/0", "slow/1"]
    time.sleep(1.0)  # the resource tracker ends once its last client is gone
    assert alive(started) == set()


@pytestmark_linux
def test_ctrl_c_on_reproduce_stops_the_workers_and_keeps_finished_jobs(tiny_preset, tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "npst_robot.app.cli.main", "reproduce", "--scenario", "grid", "--preset",
           str(tiny_preset), "--jobs", "2", "--repetitions", "2", "--arch", "sqn", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=_env(), stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        lines = wait_for(proc, "done grid/irl/", timeout=180)
        started = descendants(proc.pid)
        took, rest = interrupt(proc, [signal.SIGINT])
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, rest
    assert took < 5.0, (took, rest)
    assert any("interrupted (SIGINT)" in m for m in rest)
    done = {m.split()[1] for m in lines + rest if m.startswith("done ")}
    assert done  # at least the IRL job seen above
    graph = build_graph(["grid"], str(tiny_preset), out, repetitions=2, archs=["sqn"])
    todo, finished = plan(graph, out / "jobs")
    assert finished == done  # every finished job has its marker; a re-run skips exactly those
    assert "report" in todo
    time.sleep(1.0)
    assert alive(started) == set()


def test_critical_path_and_simulated_wall_time():
    from npst_robot.app.reproduce.estimate import critical_path, simulate

    g = {"a": {"deps": []}, "b": {"deps": ["a"]}, "c": {"deps": []}, "d": {"deps": ["b", "c"]}}
    t = {"a": 2.0, "b": 3.0, "c": 4.0, "d": 1.0}
    assert critical_path(g, t) == (6.0, ["a", "b", "d"])
    assert simulate(g, t, 1) == 10.0  # one worker: the sum
    assert simulate(g, t, 2) == 6.0  # a+b beside c, then d: the critical path
    assert simulate(g, t, 128) == 6.0
    # the grid graph: more workers never slow it down, and enough of them reach the critical path
    g = build_graph(["grid"], "fast", "/nonexistent/out")
    t = {j: 100.0 if "/train/" in j else 1.0 for j in g}
    walls = [simulate(g, t, w) for w in (1, 2, 8, 32)]
    assert walls == sorted(walls, reverse=True) and walls[0] == sum(t.values())
    assert walls[-1] == critical_path(g, t)[0] == 1.0 + 100.0 + 1.0 + 1.0


def test_ray_is_imported_only_by_the_ray_executor():
    import ast

    pkg = ROOT / "npst_robot"
    users = []
    for path in pkg.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            if any(n == "ray" or n.startswith("ray.") for n in names):
                users.append(str(path.relative_to(pkg)))
    assert set(users) == {"app/reproduce/ray_executor.py"}
    # and lazily: the CLI with every command loaded has not imported it
    code = "import sys; from npst_robot.app.cli.main import build_parser; build_parser(); print('ray' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True,
                          check=True).stdout.strip() == "False"


def test_ray_not_installed_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    out = tmp_path / "o"
    rc = main(["reproduce", "--scenario", "grid", "--out", str(out), "--executor", "ray"])
    err = capsys.readouterr().err
    assert rc == 2 and "--executor ray needs the ray package" in err and "npst-robot[cluster]" in err  # environment
    assert not out.exists()
    assert "Traceback" not in err


def test_workers_killed_from_outside_fail_their_jobs_and_the_graph_goes_on(graph_jobs, tmp_path):
    """Both workers killed at once (SIGTERM to their process group, as the OOM killer or a user
    might): each running job fails once as "worker process died", new workers take over, and
    the rest of the graph runs (each dead worker's pipe and sentinel are both ready: one outcome)."""
    import threading

    started = [tmp_path / f"s{i}.started" for i in range(2)]
    g = {f"slow/{i}": {"fn": "sleep", "deps": [], "cost": 2,
                       "kwargs": {"s": 60.0, "started": str(started[i]), "out": str(tmp_path / f"s{i}.json")}}
         for i in range(2)}
    g["after"] = {"fn": "sleep", "deps": [], "cost": 1, "kwargs": {"s": 0.0, "out": str(tmp_path / "after.json")}}
    ex = ProcessExecutor(workers=2, log=lambda m: None)

    def kill_group_when_busy():
        # both jobs have started, so both workers are in the group (a job handed to a worker
        # that is still starting up is not enough: that worker may not have joined it yet)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (ex.pgid and all(p.exists() for p in started)):
            time.sleep(0.05)
        if ex.pgid:  # never pgid 0: that would signal this test's own process group
            os.killpg(ex.pgid, signal.SIGTERM)

    killer = threading.Thread(target=kill_group_when_busy, daemon=True)
    killer.start()
    summary = run_graph(g, tmp_path / "out", graph_jobs.run, workers=2, log=lambda m: None, executor=ex)
    killer.join(5)
    assert sorted(summary["failed"]) == ["slow/0", "slow/1"]
    assert all("worker process died" in str(summary["failed"][k]) for k in summary["failed"])
    assert (tmp_path / "after.json").exists()
    assert marker_path(tmp_path / "out" / "jobs", "after").exists()


def test_an_executor_that_cannot_start_leaves_no_empty_jobs_folder(tmp_path):
    """`reproduce` whose executor fails to start (no cluster): the error propagates and the job folders
    this run would have used are not left behind empty; a folder that was there before stays."""
    from npst_robot.app.reproduce.executors import ExecutorError
    from npst_robot.app.reproduce.graph import run_graph

    class Unstartable:
        slots = 1

        def start(self):
            raise ExecutorError("cannot connect to the Ray cluster at --ray-address 127.0.0.1:1")

        def stop(self, force=None):
            return []

    graph = {"a": {"fn": "f", "deps": [], "kwargs": {}}}
    with pytest.raises(ExecutorError, match="cannot connect"):
        run_graph(graph, tmp_path / "out", runner=lambda fn, kw: {}, executor=Unstartable())
    assert not (tmp_path / "out" / "jobs").exists()
    (tmp_path / "kept" / "jobs").mkdir(parents=True)
    with pytest.raises(ExecutorError):
        run_graph(graph, tmp_path / "kept", runner=lambda fn, kw: {}, executor=Unstartable())
    assert (tmp_path / "kept" / "jobs").is_dir()


def test_executor_ray_without_ray_is_bad_usage_even_in_a_dry_run(tmp_path, monkeypatch, capsys):
    import importlib.util

    from npst_robot.app.cli.main import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    rc = main(["reproduce", "--scenario", "grid", "--executor", "ray", "--dry-run", "--out", str(tmp_path / "o")])
    assert rc == 2 and "pip install 'npst-robot[cluster]'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
