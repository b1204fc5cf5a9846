"""The Ray executor against a real Ray cluster started here (``ray start --head`` on loopback).

One cluster for the module (2 CPUs, an 80 MB object store), started as a separate
process group and ended with it. The tests: a tiny reproduce graph gives the same
results through Ray as through local processes; a failing task is retried and
recorded; Ctrl-C cancels the tasks and frees the cluster; bad addresses fail clearly.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the Ray executor tests need ray (pip install -e '.[cluster]')")

from npst_robot.app.cli.main import main  # noqa: E402
from npst_robot.app.reproduce import jobs  # noqa: E402
from npst_robot.app.reproduce.executors import ExecutorError, ProcessExecutor  # noqa: E402
from npst_robot.app.reproduce.graph import marker_path, plan, run_graph  # noqa: E402
from npst_robot.app.reproduce.ray_executor import RayExecutor  # noqa: E402

# One Ray cluster at a time on this machine: in a parallel run (pytest-xdist, --dist
# loadgroup) these tests go to one worker, which starts the module's cluster once.
pytestmark = pytest.mark.xdist_group("ray")

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
if str(HERE) not in sys.path:  # graph_jobs, by the name the cluster's workers import it under
    sys.path.insert(0, str(HERE))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    """The address of a 2-CPU Ray head on 127.0.0.1; its workers import this checkout and graph_jobs."""
    ray_bin = shutil.which("ray", path=os.path.dirname(sys.executable)) or shutil.which("ray")
    if ray_bin is None:
        pytest.skip("the ray command is not on PATH")
    port = _free_port()
    # a short folder: Ray's unix sockets live under it (their paths are limited to ~107 characters)
    temp = Path(tempfile.mkdtemp(prefix="npst-ray-", dir="/tmp" if Path("/tmp").is_dir() else None))
    saved = {k: os.environ.get(k) for k in ("RAY_AUTH_TOKEN", "PYTHONPATH")}
    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(16)  # Ray >= 2.61 asks every cluster for a token
    os.environ["PYTHONPATH"] = os.pathsep.join([str(HERE), str(ROOT), saved["PYTHONPATH"] or ""]).rstrip(os.pathsep)
    cmd = [ray_bin, "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(port),
           "--num-cpus", "2", "--include-dashboard=false", "--object-store-memory", str(80 * 2**20),
           "--temp-dir", str(temp), "--disable-usage-stats"]
    log = (temp / "ray-start.log").open("w")
    # its own process group: the fixture ends exactly the processes this cluster started (`ray stop`
    # would end every Ray instance on the machine)
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"ray start exited {proc.returncode}: {(temp / 'ray-start.log').read_text()[-2000:]}")
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.3)
        time.sleep(2)  # the raylet registers after the GCS port opens
        yield address
    finally:
        if ray.is_initialized():
            ray.shutdown()
        for sig, wait in ((signal.SIGTERM, 1), (signal.SIGKILL, 5)):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(wait)
            except subprocess.TimeoutExpired:
                pass
        log.close()
        shutil.rmtree(temp, ignore_errors=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _free_cpus(address: str, timeout: float = 15.0) -> float:
    """The cluster's available CPUs once they are all back (or after ``timeout``)."""
    ray.init(address=address, logging_level="warning")
    try:
        deadline = time.monotonic() + timeout
        while True:
            free = ray.available_resources().get("CPU", 0.0)
            if free >= ray.cluster_resources().get("CPU", 0.0) or time.monotonic() > deadline:
                return free
            time.sleep(0.2)
    finally:
        ray.shutdown()


def _same(doc, out: str):
    """A job result without its wall times, its paths relative to ``out``."""
    if isinstance(doc, dict):
        return {k: _same(v, out) for k, v in doc.items() if not k.endswith("wall_s")}
    if isinstance(doc, list):
        return [_same(v, out) for v in doc]
    return doc.replace(out, "<out>") if isinstance(doc, str) else doc


def test_a_tiny_reproduce_graph_gives_the_same_results_on_ray(cluster, tiny_preset, tmp_path):
    import torch
    from safetensors.torch import load_file

    torch.set_num_threads(1)
    keep = {"grid/irl/content", "grid/train/content-sqn"}
    results = {}
    for name, executor in (("process", ProcessExecutor(1)), ("ray", RayExecutor(address=cluster))):
        out = tmp_path / name
        full = jobs.build_graph(["grid"], str(tiny_preset), out, repetitions=2, archs=["sqn"])
        graph = {j: {**full[j], "deps": [d for d in full[j]["deps"] if d in keep]} for j in keep}
        summary = jobs.run_graph(graph, out, executor=executor, log=lambda m: None)
        assert summary["failed"] == {} and summary["jobs_run"] == 2, summary
        markers = {j: json.loads(marker_path(out / "jobs", j).read_text())["result"] for j in keep}
        tensors = load_file(out / "train" / "grid-content-sqn" / "model.safetensors")
        results[name] = (markers, tensors, out)
    (m_p, t_p, out_p), (m_r, t_r, out_r) = results["process"], results["ray"]
    assert _same(m_r, str(out_r)) == _same(m_p, str(out_p))  # the IRL gaps and the training summary
    assert t_r.keys() == t_p.keys() and all(torch.equal(t_r[k], t_p[k]) for k in t_p)
    # the same markers and skip rules: a re-run of the Ray folder has nothing to do
    full = jobs.build_graph(["grid"], str(tiny_preset), out_r, repetitions=2, archs=["sqn"])
    graph = {j: {**full[j], "deps": [d for d in full[j]["deps"] if d in keep]} for j in keep}
    assert plan(graph, out_r / "jobs") == (set(), keep)


def test_a_failing_task_is_retried_and_recorded(cluster, tmp_path):
    import graph_jobs

    out = tmp_path / "out"
    g = {"flaky": {"fn": "flaky", "deps": [], "kwargs": {"fails": 1, "counter": str(tmp_path / "c1"),
                                                         "out": str(out / "flaky.json")}},
         "bad": {"fn": "fail", "deps": [], "kwargs": {"out": str(out / "bad.json")}},
         "after": {"fn": "sleep", "deps": ["bad", "flaky"], "kwargs": {"s": 0, "out": str(out / "after.json")}}}
    lines = []
    summary = run_graph(g, out, graph_jobs.run, log=lines.append, executor=RayExecutor(address=cluster), retries=1)
    assert summary["failed"] == {"bad": "ValueError: job bad.json fails on purpose"}
    assert summary["blocked"] == ["after"]
    assert len((tmp_path / "c1").read_text().splitlines()) == 2 and marker_path(out / "jobs", "flaky").exists()
    assert any(m.startswith("retry bad (attempt 2 of 2): ValueError") for m in lines)
    failed = json.loads((out / "jobs" / "bad.failed.json").read_text())
    assert "fails on purpose" in failed["traceback"]


def test_ctrl_c_cancels_the_ray_tasks_and_frees_the_cluster(cluster, tmp_path):
    import graph_jobs

    out = tmp_path / "out"
    cmd = [sys.executable, str(HERE / "graph_jobs.py"), str(out), "--executor", "ray", "--address", cluster]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        lines = graph_jobs.wait_for(proc, "start slow/1", timeout=60)
        time.sleep(1.0)  # the slow tasks are running on the cluster's two CPUs
        took, rest = graph_jobs.interrupt(proc, [signal.SIGINT])
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, rest
    assert took < 5.0, (took, rest)
    summary = json.loads(proc.stdout.read())
    assert summary["cancelled"] == ["slow/0", "slow/1"]
    done = {m.split()[1] for m in lines + rest if m.startswith("done ")}
    assert done == {"quick/0", "quick/1"} and all(marker_path(out / "jobs", j).exists() for j in done)
    assert not (out / "s0.json").exists()
    # no stray task: both CPUs are free again
    assert _free_cpus(cluster) == 2.0


def test_sweep_on_ray_resumes_on_processes_with_the_same_rows(cluster, tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--style", "nervous", "--arch", "sqn", "--grid", "eta=0.07", "--out", str(out), "--json"]
    assert main([*args, "--executor", "ray", "--ray-address", cluster]) == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    assert doc["jobs_run"] == 2 and doc["rates"][0]["runs"] == 1
    on_ray = (out / "sweep.csv").read_text()
    # the same folder on the process executor: every job counts as finished
    assert main([*args, "--jobs", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["jobs_run"] == 0
    # run again on processes (markers removed): the same table
    for m in (out / "jobs").glob("*.json"):
        m.unlink()
    assert main([*args, "--jobs", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["jobs_run"] == 2
    assert (out / "sweep.csv").read_text() == on_ray


class _Blind(RayExecutor):
    """A driver whose probe file says something else than the nodes expect: as if they saw another folder."""

    def _probe_text(self, token: str) -> str:
        return "not " + token


def test_an_output_folder_the_nodes_cannot_see_is_refused(cluster, tmp_path):
    ex = _Blind(address=cluster)
    ex.start()
    try:
        with pytest.raises(ExecutorError, match="cannot read .*jobs: the Ray executor needs the output folder on a "
                                                "filesystem every node mounts"):
            ex.check([{"fn": "job_irl", "kwargs": {}}], tmp_path)
        with pytest.raises(ExecutorError, match="asks for 1 GPU, and the Ray cluster has 0"):
            ex.check([{"fn": "job_train", "name": "grid/train/content-dqn", "kwargs": {"device": "cuda"}}], tmp_path)
    finally:
        ex.close()
    assert list((tmp_path / "jobs").iterdir()) == []  # the probe is removed


def test_bad_addresses_fail_clearly(tmp_path, capsys):
    out = tmp_path / "o"
    port = _free_port()  # nothing listens there
    rc = main(["reproduce", "--scenario", "grid", "--out", str(out), "--executor", "ray",
               "--ray-address", f"127.0.0.1:{port}"])
    err = capsys.readouterr().err
    assert rc == 1 and f"cannot reach the Ray cluster at --ray-address 127.0.0.1:{port}" in err
    assert "Traceback" not in err
    with pytest.raises(ExecutorError, match="is not host:port"):
        RayExecutor(address="nowhere").start()
