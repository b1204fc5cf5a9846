"""A resumable graph of independent jobs, run in dependency order by any executor.

The graph is data: ``{job_id: {"fn": <job function name>, "kwargs": {...JSON-able...},
"deps": [job ids], "cost": <number, optional>, "run_if_deps_fail": <bool, optional>}}``.
Nothing here knows what the jobs do: :func:`run_graph` hands ``(fn, kwargs)`` to a
``runner`` (a picklable function that runs a job by name and returns
``{"result": {..., "outputs": [files]}, "wall_s": s}``) through an executor with
the ``concurrent.futures`` interface (a process pool by default), so another
executor can take the same graph.

Resumable: when a job finishes, ``jobs/<id>.json`` (its kwargs, result and wall time)
is written atomically, after every output. A job counts as finished when that marker
exists, was written for the same fn and kwargs and all the outputs it lists still
exist; a job that is not finished runs again, and so does every job downstream of it.
A failed job leaves ``jobs/<id>.failed.json`` (cause and traceback).

A job may name where its marker lives: ``"jobs_dir"`` (default ``<out_dir>/jobs``)
and ``"name"`` (the id the marker is filed under, default the job id). The
multi-seed graph uses them so that job ``seed-3/grid/train/fall-dqn`` keeps its
marker as ``seed-3/jobs/grid_train_fall-dqn.json``: each seed's folder is then a
single-seed run of its own.
"""

from __future__ import annotations

import json
import os
import re
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Callable

from npst_robot.io import atomic_write_bytes


def topological_waves(graph: dict) -> list[list[str]]:
    """Jobs in waves: every job's dependencies lie in earlier waves (ids sorted within a wave)."""
    for jid, job in graph.items():
        for d in job["deps"]:
            if d not in graph:
                raise ValueError(f"job {jid} depends on unknown job {d}")
    done, waves = set(), []
    while len(done) < len(graph):
        wave = sorted(j for j, job in graph.items() if j not in done and all(d in done for d in job["deps"]))
        if not wave:
            raise ValueError("the job graph has a cycle: " + ", ".join(sorted(set(graph) - done)))
        waves.append(wave)
        done.update(wave)
    return waves


def dependents(graph: dict, roots) -> set[str]:
    """Every job downstream of ``roots`` (not including them)."""
    children = {j: [] for j in graph}
    for j, job in graph.items():
        for d in job["deps"]:
            children[d].append(j)
    out, stack = set(), list(roots)
    while stack:
        for c in children[stack.pop()]:
            if c not in out:
                out.add(c)
                stack.append(c)
    return out


def _safe_name(job_id: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", job_id)


def marker_path(jobs_dir: Path, job_id: str) -> Path:
    """``jobs/<id>.json``: written when the job finished."""
    return Path(jobs_dir) / (_safe_name(job_id) + ".json")


def failed_path(jobs_dir: Path, job_id: str) -> Path:
    """``jobs/<id>.failed.json``: written when the job failed."""
    return Path(jobs_dir) / (_safe_name(job_id) + ".failed.json")


def job_marker(graph: dict, job_id: str, jobs_dir: Path) -> Path:
    """The marker of a graph's job: its own ``jobs_dir`` and ``name`` where it has them."""
    job = graph[job_id]
    return marker_path(Path(job.get("jobs_dir", jobs_dir)), job.get("name", job_id))


def job_failed(graph: dict, job_id: str, jobs_dir: Path) -> Path:
    """The failure record of a graph's job (see :func:`job_marker`)."""
    job = graph[job_id]
    return failed_path(Path(job.get("jobs_dir", jobs_dir)), job.get("name", job_id))


def is_finished(graph: dict, job_id: str, jobs_dir: Path) -> bool:
    p = job_marker(graph, job_id, jobs_dir)
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError):
        return False
    if doc.get("kwargs") != graph[job_id]["kwargs"] or doc.get("fn") != graph[job_id]["fn"]:
        return False
    return all(Path(o).exists() for o in doc.get("result", {}).get("outputs", []))


def plan(graph: dict, jobs_dir: Path) -> tuple[set[str], set[str]]:
    """(jobs to run, jobs to skip): unfinished jobs and everything downstream of them run."""
    todo = {j for j in graph if not is_finished(graph, j, jobs_dir)}
    todo |= dependents(graph, todo)
    return todo, set(graph) - todo


def failures(jobs_dir: Path) -> dict:
    """{job id: cause} of the jobs whose last run failed."""
    out = {}
    for p in sorted(Path(jobs_dir).glob("*.failed.json")):
        try:
            doc = json.loads(p.read_text())
            out[doc["job"]] = doc["cause"]
        except (OSError, ValueError, KeyError):
            continue
    return out


def job_times(jobs_dir: Path) -> list[tuple[str, float]]:
    """(job id, wall seconds) of every finished job, by marker file name."""
    out = []
    for p in sorted(Path(jobs_dir).glob("*.json")):
        if p.name.endswith(".failed.json"):
            continue
        try:
            doc = json.loads(p.read_text())
            out.append((doc["job"], float(doc["wall_s"])))
        except (OSError, ValueError, KeyError):
            continue
    return out


JOB_THREADS_ENV = "NPST_ROBOT_JOB_THREADS"
"""Torch threads of one job in a worker process (the machine's cores / workers), read by jobs.run_job."""


def _worker_init(threads: int = 1) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    os.environ[JOB_THREADS_ENV] = str(threads)
    import torch

    torch.set_num_threads(threads)


def process_pool(workers: int) -> ProcessPoolExecutor:
    """The default executor: ``workers`` spawned processes, each with its share of the cores as torch threads."""
    import multiprocessing

    from npst_robot.policies.compute import job_threads

    return ProcessPoolExecutor(max_workers=max(1, workers), mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(job_threads(workers),))


class _Run:
    """The state of one :func:`run_graph` call: what ran, failed or was blocked, and the markers."""

    def __init__(self, graph: dict, jobs_dir: Path, n_todo: int, log: Callable[[str], None]):
        self.graph, self.jobs_dir, self.n_todo, self.log = graph, jobs_dir, n_todo, log
        self.failed, self.blocked, self.ran = {}, [], 0

    def runnable(self, wave: list[str], todo: set[str]) -> list[str]:
        """The wave's jobs to run now (costlier first); those behind a failed dependency are blocked."""
        out = []
        for j in wave:
            if j not in todo:
                continue
            bad = [d for d in self.graph[j]["deps"] if d in self.failed or d in self.blocked]
            if bad and not self.graph[j].get("run_if_deps_fail"):
                self.blocked.append(j)
                self.log(f"blocked {j}: depends on failed {', '.join(bad)}")
                continue
            out.append(j)
        out.sort(key=lambda j: -self.graph[j].get("cost", 0))
        return out

    def record(self, j: str, fut) -> None:
        """Write the marker of a finished job, or the failure record of a failed one."""
        self.ran += 1
        try:
            out = fut.result()
        except Exception as exc:  # noqa: BLE001 - any job failure is reported, others go on
            cause = f"{type(exc).__name__}: {exc}"
            self.failed[j] = cause
            tb = "".join(traceback.format_exception(exc))
            atomic_write_bytes(job_failed(self.graph, j, self.jobs_dir), json.dumps(
                {"job": self.graph[j].get("name", j), "cause": cause, "traceback": tb}, indent=1).encode(),
                overwrite=True)
            self.log(f"FAILED {j} ({self.ran}/{self.n_todo}): {cause}")
            return
        doc = {"job": self.graph[j].get("name", j), "fn": self.graph[j]["fn"], "kwargs": self.graph[j]["kwargs"],
               **out}
        atomic_write_bytes(job_marker(self.graph, j, self.jobs_dir), (json.dumps(doc, indent=1) + "\n").encode(),
                           overwrite=True)
        job_failed(self.graph, j, self.jobs_dir).unlink(missing_ok=True)
        self.log(f"done {j} ({self.ran}/{self.n_todo}, {out['wall_s']:.1f} s)")


def run_graph(graph: dict, out_dir, runner: Callable[[str, dict], dict], workers: int = 1, log=print,
              executor=None) -> dict:
    """Run the graph's unfinished jobs in topological waves.

    ``runner(fn, kwargs)`` runs one job; it is submitted to ``executor`` (anything with
    ``concurrent.futures.Executor``'s ``submit`` and a context manager; default
    :func:`process_pool` of ``workers``). A failed job is recorded
    (``jobs/<id>.failed.json``) and its dependents are not run, except those marked
    ``run_if_deps_fail``. Returns {jobs_total, jobs_run, jobs_skipped, failed: {id: cause},
    blocked: [ids], wall_s}.
    """
    t0 = time.perf_counter()
    jobs_dir = Path(out_dir) / "jobs"
    jobs_dir.mkdir(parents=True, exist_ok=True)
    for job in graph.values():
        if "jobs_dir" in job:
            Path(job["jobs_dir"]).mkdir(parents=True, exist_ok=True)
    waves = topological_waves(graph)
    todo, skipped = plan(graph, jobs_dir)
    if skipped:
        log(f"skipped {len(skipped)} finished jobs")
    state = _Run(graph, jobs_dir, len(todo), log)
    with executor if executor is not None else process_pool(workers) as pool:
        for i, wave in enumerate(waves):
            runnable = state.runnable(wave, todo)
            if not runnable:
                continue
            log(f"wave {i + 1}/{len(waves)}: {len(runnable)} jobs")
            futures = {}
            for j in runnable:
                job_marker(graph, j, jobs_dir).unlink(missing_ok=True)
                log(f"start {j}")
                futures[pool.submit(runner, graph[j]["fn"], graph[j]["kwargs"])] = j
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    state.record(futures[fut], fut)
    return {"jobs_total": len(graph), "jobs_run": state.ran, "jobs_skipped": len(skipped), "failed": state.failed,
            "blocked": state.blocked, "wall_s": round(time.perf_counter() - t0, 3)}
