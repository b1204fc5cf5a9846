"""A resumable graph of independent jobs, run in dependency order by any executor.

The graph is data: ``{job_id: {"fn": <job function name>, "kwargs": {...JSON-able...},
"deps": [job ids], "cost": <number, optional>, "run_if_deps_fail": <bool, optional>}}``.
Nothing here knows what the jobs do: :func:`run_graph` hands ``(fn, kwargs)`` to a
``runner`` (a picklable function that runs a job by name and returns
``{"result": {..., "outputs": [files]}, "wall_s": s}``) through an executor
(app/reproduce/executors.py: local processes by default, or Ray tasks); each job
starts as soon as the jobs it depends on have finished. The driver alone writes the
markers, so every executor resumes the same folder the same way.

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
import re
import time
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


class GraphInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C or SIGTERM, after recording every finished job; ``summary`` as run_graph's."""

    def __init__(self, summary: dict):
        super().__init__(summary.get("interrupted", "interrupted"))
        self.summary = summary


def priority(graph: dict, waves: list[list[str]]) -> dict:
    """{job id: sort key}: earlier waves first, costlier first within a wave, then by id."""
    return {j: (i, -graph[j].get("cost", 0), j) for i, wave in enumerate(waves) for j in wave}


class _Run:
    """The state of one :func:`run_graph` call: what ran, failed or was blocked, and the markers."""

    def __init__(self, graph: dict, jobs_dir: Path, n_todo: int, log: Callable[[str], None]):
        self.graph, self.jobs_dir, self.n_todo, self.log = graph, jobs_dir, n_todo, log
        self.failed, self.blocked, self.ran, self.done = {}, [], 0, []

    def fail(self, j: str, error) -> None:
        """Write the failure record of a failed job (``error``: an executors.JobError)."""
        self.ran += 1
        self.failed[j] = error.cause
        atomic_write_bytes(job_failed(self.graph, j, self.jobs_dir), json.dumps(
            {"job": self.graph[j].get("name", j), "cause": error.cause, "traceback": error.traceback},
            indent=1).encode(), overwrite=True)
        self.log(f"FAILED {j} ({self.ran}/{self.n_todo}): {error.cause}")

    def finish(self, j: str, out: dict) -> None:
        """Write the marker of a finished job (after checking that its outputs are there)."""
        from npst_robot.app.reproduce.executors import JobError

        missing = [o for o in out.get("result", {}).get("outputs", []) if not Path(o).exists()]
        if missing:
            self.fail(j, JobError("MissingOutputs", f"the job finished but {len(missing)} of its outputs are not "
                                  f"visible here (e.g. {missing[0]}): the output folder must be on a filesystem "
                                  "shared by the driver and every worker"))
            return
        self.ran += 1
        doc = {"job": self.graph[j].get("name", j), "fn": self.graph[j]["fn"], "kwargs": self.graph[j]["kwargs"],
               **out}
        atomic_write_bytes(job_marker(self.graph, j, self.jobs_dir), (json.dumps(doc, indent=1) + "\n").encode(),
                           overwrite=True)
        job_failed(self.graph, j, self.jobs_dir).unlink(missing_ok=True)
        self.done.append(j)
        self.log(f"done {j} ({self.ran}/{self.n_todo}, {out['wall_s']:.1f} s)")


def _ready(graph: dict, todo: set, resolved: set, running: dict, state: _Run, order: dict) -> list[str]:
    """Jobs whose dependencies are all resolved, by priority; blocks those behind a failed one."""
    while True:
        ready, changed = [], False
        for j in sorted((j for j in todo if j not in resolved and j not in running), key=order.get):
            deps = graph[j]["deps"]
            if not all(d in resolved for d in deps):
                continue
            bad = [d for d in deps if d in state.failed or d in state.blocked]
            if bad and not graph[j].get("run_if_deps_fail"):
                state.blocked.append(j)
                resolved.add(j)
                state.log(f"blocked {j}: depends on failed {', '.join(bad)}")
                changed = True
                continue
            ready.append(j)
        if not changed:
            return ready


def run_graph(graph: dict, out_dir, runner: Callable[[str, dict], dict], workers: int = 1, log=print,
              executor=None, retries: int = 0) -> dict:
    """Run the graph's unfinished jobs, each as soon as its dependencies have finished.

    ``runner(fn, kwargs)`` runs one job; ``executor`` (app/reproduce/executors.py; default
    a ProcessExecutor of ``workers``) runs it, at most ``executor.slots`` at once, by
    priority (:func:`priority`). A job that raises is run again up to ``retries`` times,
    then recorded (``jobs/<id>.failed.json``) and its dependents are not run, except those
    marked ``run_if_deps_fail``. Returns {jobs_total, jobs_run, jobs_skipped, failed: {id:
    cause}, blocked: [ids], wall_s}.

    Ctrl-C or SIGTERM (executors.StopSignals): no new job starts, the finished ones are
    recorded, the running ones are cancelled and their workers joined, then
    :class:`GraphInterrupted` (a KeyboardInterrupt) is raised; a second signal forces.
    """
    from npst_robot.app.reproduce.executors import ProcessExecutor, StopSignals, job_resources

    t0 = time.perf_counter()
    jobs_dir = Path(out_dir) / "jobs"
    made = [d for d in dict.fromkeys([jobs_dir, *(Path(j["jobs_dir"]) for j in graph.values() if "jobs_dir" in j)])
            if not d.exists()]
    for d in made:
        d.mkdir(parents=True, exist_ok=True)
    order = priority(graph, topological_waves(graph))
    todo, skipped = plan(graph, jobs_dir)
    if skipped:
        log(f"skipped {len(skipped)} finished jobs")
    state = _Run(graph, jobs_dir, len(todo), log)

    def summary(**extra) -> dict:
        return {"jobs_total": len(graph), "jobs_run": state.ran, "jobs_skipped": len(skipped),
                "failed": state.failed, "blocked": state.blocked, "wall_s": round(time.perf_counter() - t0, 3),
                **extra}

    if not todo:
        return summary()
    ex = executor if executor is not None else ProcessExecutor(workers, log=log)
    resolved, running, attempts = set(skipped), {}, {}

    def handle(key, result, error) -> None:
        running.pop(key, None)
        if error is None:
            state.finish(key, result)
        elif attempts[key] <= retries and not stop.requested:
            log(f"retry {key} (attempt {attempts[key] + 1} of {retries + 1}): {error.cause}")
            submit(key)
            return
        else:
            state.fail(key, error)
        resolved.add(key)

    def submit(key) -> None:
        attempts[key] = attempts.get(key, 0) + 1
        running[key] = True
        ex.submit(key, runner, graph[key]["fn"], graph[key]["kwargs"], job_resources(graph[key]))

    try:
        ex.start()
    except BaseException:
        ex.stop(force=lambda: True)
        for d in reversed(made):  # nothing ran: the job folders this call made go again (empty ones only)
            try:
                d.rmdir()
            except OSError:
                pass
        raise
    with StopSignals() as stop:
        try:
            ex.check([graph[j] for j in todo], Path(out_dir))
            log(f"executor: {ex.describe()}")
            while len(resolved) < len(graph) and not stop.requested:
                for j in _ready(graph, todo, resolved, running, state, order):
                    if len(running) >= ex.slots:
                        break
                    job_marker(graph, j, jobs_dir).unlink(missing_ok=True)
                    log(f"start {j}")
                    submit(j)
                if not running:
                    if len(resolved) < len(graph):
                        raise RuntimeError("job graph stalled: " + ", ".join(sorted(set(graph) - resolved)))
                    break
                for key, result, error in ex.wait(0.5):
                    handle(key, result, error)
        except BaseException:
            ex.stop(force=lambda: True)
            raise
        if not stop.requested:
            ex.close()
            return summary()
        for outcome in ex.drain():
            handle(*outcome)
        cancelled = sorted(running)
        log(f"interrupted ({stop.first}): {len(state.done)} jobs finished this run and are recorded; "
            f"cancelling {len(cancelled)} running ({', '.join(cancelled) or 'none'}); again to force")
        for key, result, error in ex.stop(force=lambda: stop.forced):
            handle(key, result, error)
        cancelled = sorted(running)
        log(f"stopped: {len(cancelled)} jobs cancelled (they run again next time); the finished ones are kept")
        raise GraphInterrupted(summary(interrupted=stop.first, cancelled=cancelled))
