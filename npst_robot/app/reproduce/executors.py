"""Executors of a job graph: where :func:`~npst_robot.app.reproduce.graph.run_graph` runs its jobs.

An executor runs one job at a time per slot and reports what finished:

    ex.start()                                   # workers up (a Ray connection, processes)
    ex.submit(key, runner, fn, kwargs, resources)  # runner(fn, kwargs) somewhere
    for key, result, error in ex.wait(0.5): ...  # finished jobs; error is a JobError or None
    ex.stop(force=lambda: False)                 # cancel what runs, join every worker;
                                                 # returns the (key, result, error) that still came in
    ex.close()                                   # normal end

Two implementations: :class:`ProcessExecutor` (the default, spawned local processes)
and :class:`~npst_robot.app.reproduce.ray_executor.RayExecutor` (tasks on a Ray
cluster; Ray is imported there, lazily). ``--executor`` and ``--ray-address`` pick one
(app/cli/options.executor_from_args).

Interrupts (:class:`StopSignals`): while a graph runs, the first Ctrl-C or SIGTERM
asks it to stop: no job is started any more, every job that finished is recorded,
the running jobs are cancelled and their workers joined (within
:data:`STOP_GRACE_S`); a second signal forces (kills the workers at once).

The process executor's workers ignore Ctrl-C (the parent decides), live in a process
group of their own (so the terminal's signals reach only the parent, and the parent
can end the whole group, grandchildren included) and exit by themselves when the
parent is gone (even after a SIGKILL of the parent).
"""

from __future__ import annotations

import os
import signal
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Callable

EXECUTORS = ("process", "ray")
"""The names ``--executor`` accepts."""

STOP_GRACE_S = 4.0
"""Seconds a cancelled job's worker gets to end before it is killed (a stop ends within 5 s)."""


class ExecutorError(RuntimeError):
    """The executor cannot run the graph (unreachable cluster, missing resources, ...): a one-line message."""


@dataclass
class JobError(Exception):
    """A job that raised: the exception's type name, its message and the worker's traceback."""

    type_name: str
    message: str
    traceback: str = ""

    def __str__(self) -> str:
        return self.message

    @property
    def cause(self) -> str:
        return f"{self.type_name}: {self.message}"

    @classmethod
    def from_exception(cls, exc: BaseException) -> "JobError":
        return cls(type(exc).__name__, str(exc), "".join(traceback.format_exception(exc)))


JOB_THREADS_ENV = "NPST_ROBOT_JOB_THREADS"
"""Torch threads of one job in a worker process (the machine's cores / workers), read by jobs.run_job."""


def job_resources(job: dict) -> dict:
    """What one job asks of a worker: ``{"num_cpus": 1, "num_gpus": 0 or 1}``.

    One CPU per job (every job runs one torch thread); a GPU when its kwargs name a
    CUDA device (``"device": "cuda"`` or ``"cuda:N"``); a graph entry's own
    ``"resources"`` overrides both.
    """
    kwargs = job.get("kwargs", {})
    device = str(kwargs.get("device") or (kwargs.get("compute") or {}).get("device") or "cpu")
    out = {"num_cpus": 1, "num_gpus": 1 if device.startswith("cuda") else 0}
    out.update(job.get("resources", {}))
    return out


# ------------------------------------------------------------------ signals


class StopSignals:
    """Ctrl-C and SIGTERM while a graph runs: the first asks to stop, a second forces.

    A context manager; it installs its handlers only in the main thread (elsewhere it
    never fires) and puts the previous ones back on exit.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.count, self.first = 0, None
        self._old = {}

    def _handler(self, signum, frame):
        self.count += 1
        if self.first is None:
            self.first = signal.Signals(signum).name

    @property
    def requested(self) -> bool:
        return self.count > 0

    @property
    def forced(self) -> bool:
        return self.count > 1

    def __enter__(self) -> "StopSignals":
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        self._old = {}


# ------------------------------------------------------------------ the process executor


def _watch_parent(parent: int) -> None:
    """End this worker when its parent is gone (the parent was killed and could not join it)."""
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


def _worker_main(conn, parent: int, pgid: int, threads: int = 1) -> None:
    """A worker: its own process group, Ctrl-C ignored, ``threads`` torch threads; runs jobs from ``conn``."""
    try:
        os.setpgid(0, pgid)
    except OSError:  # the group's first worker is gone: a group of its own
        os.setpgid(0, 0)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))
    os.environ[JOB_THREADS_ENV] = str(threads)
    import torch

    torch.set_num_threads(threads)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        key, runner, fn, kwargs = msg
        try:
            out = ("ok", key, runner(fn, kwargs))
        except Exception as exc:  # noqa: BLE001 - reported to the parent, which records it
            out = ("error", key, JobError.from_exception(exc))
        try:
            conn.send(out)
        except Exception as exc:  # noqa: BLE001 - an unpicklable result
            conn.send(("error", key, JobError.from_exception(exc)))


class _Worker:
    def __init__(self, ctx, parent: int, pgid: int, threads: int = 1):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, parent, pgid, threads), daemon=True)
        self.proc.start()
        child.close()
        self.key = None  # the job it runs


class ProcessExecutor:
    """``workers`` spawned local processes, one job at a time each, each with its share of the cores
    as torch threads (policies/compute.claimed_job_threads: 2 idle cores, 1 worker -> 2 threads; 2 workers -> 1
    each; fewer where other commands hold claims on cores).

    A worker that dies while it runs a job (killed, out of memory) fails that job
    (``worker process died``) and is replaced.
    """

    name = "process"

    def __init__(self, workers: int = 1, log: Callable[[str], None] = print):
        from npst_robot.policies.compute import claimed_job_threads

        self.slots = max(1, int(workers))
        self.threads = claimed_job_threads(self.slots)  # claims its cores for this run (policies/compute.py)
        self.log = log
        self.workers: list[_Worker] = []
        self.pgid = 0

    def describe(self) -> str:
        return f"{self.slots} local worker processes (process group {self.pgid})"

    def check(self, jobs: list[dict], out_dir) -> None:
        """Nothing to check: the workers share this machine's filesystem and resources."""

    def start(self) -> None:
        import multiprocessing

        self._ctx = multiprocessing.get_context("spawn")
        first = self._spawn()
        deadline = time.monotonic() + 30  # the others join the group the first one makes
        while time.monotonic() < deadline and first.proc.is_alive():
            try:
                if os.getpgid(first.proc.pid) == first.proc.pid:
                    break
            except ProcessLookupError:
                break
            time.sleep(0.02)
        for _ in range(self.slots - 1):
            self._spawn()

    def _spawn(self) -> _Worker:
        w = _Worker(self._ctx, os.getpid(), self.pgid, self.threads)
        if not self.pgid:
            self.pgid = w.proc.pid
        self.workers.append(w)
        return w

    def submit(self, key: str, runner, fn: str, kwargs: dict, resources: dict | None = None) -> None:
        idle = next((w for w in self.workers if w.key is None), None)
        if idle is None:
            raise RuntimeError("no idle worker: submit at most `slots` jobs at once")
        idle.key = key
        idle.conn.send((key, runner, fn, kwargs))

    def wait(self, timeout: float | None = None) -> list[tuple]:
        """(key, result, error) of jobs that finished within ``timeout`` seconds."""
        from multiprocessing.connection import wait as mp_wait

        busy = [w for w in self.workers if w.key is not None]
        if not busy:
            return []
        by = {}
        for w in busy:
            by[w.conn] = w
            by[w.proc.sentinel] = w
        out = []
        for ready in mp_wait(list(by), timeout):
            w = by[ready]
            # a dead worker's pipe and sentinel are both ready: _collect clears its key, so it is collected once
            if w.key is None:
                continue
            out.append(self._collect(w))
        return out

    def _collect(self, w: _Worker) -> tuple:
        key = w.key
        try:
            if w.conn.poll():
                status, k, payload = w.conn.recv()
                w.key = None
                return (k, payload, None) if status == "ok" else (k, None, payload)
        except (EOFError, OSError):
            pass
        w.proc.join(1)
        code = w.proc.exitcode
        w.key = None
        self.workers.remove(w)
        w.conn.close()
        self._spawn()
        return key, None, JobError("WorkerDied", f"worker process died (exit code {code}) while it ran {key}")

    def drain(self) -> list[tuple]:
        """Results already sent by the workers (no waiting)."""
        out = []
        for w in list(self.workers):
            try:
                if w.key is not None and w.conn.poll():
                    status, k, payload = w.conn.recv()
                    w.key = None
                    out.append((k, payload, None) if status == "ok" else (k, None, payload))
            except (EOFError, OSError):
                continue
        return out

    def running(self) -> list[str]:
        return [w.key for w in self.workers if w.key is not None]

    def stop(self, force: Callable[[], bool] = lambda: False, grace_s: float = STOP_GRACE_S) -> list[tuple]:
        """End every worker: SIGTERM (a busy one's job is lost), then SIGKILL after ``grace_s`` or on ``force()``.

        Returns the outcomes the workers had sent before they ended.
        """
        out = self.drain()
        for w in self.workers:
            if w.proc.is_alive():
                try:
                    w.proc.terminate()
                except OSError:
                    pass
        deadline = time.monotonic() + grace_s
        while any(w.proc.is_alive() for w in self.workers) and time.monotonic() < deadline and not force():
            time.sleep(0.05)
        self._kill_group()
        out += self.drain()
        self._join()
        return out

    def close(self) -> None:
        """Normal end: ask every worker to exit, join them (killing any that hangs)."""
        for w in self.workers:
            try:
                w.conn.send(None)
            except OSError:
                pass
        deadline = time.monotonic() + 10
        for w in self.workers:
            w.proc.join(max(0.0, deadline - time.monotonic()))
        self._kill_group()
        self._join()

    def _kill_group(self) -> None:
        for w in self.workers:
            if w.proc.is_alive():
                w.proc.kill()
        if self.pgid and self.pgid != os.getpgrp():
            try:
                os.killpg(self.pgid, signal.SIGKILL)  # anything a job started in the group
            except (ProcessLookupError, PermissionError):
                pass

    def _join(self) -> None:
        for w in self.workers:
            w.proc.join(2)
            w.conn.close()
        self.workers = []
