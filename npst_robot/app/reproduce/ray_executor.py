"""The Ray executor: each job of a graph is a Ray task (``--executor ray``; docs/cluster.md).

Ray is imported here only, when the executor starts. ``address``: ``host:port`` of a
running cluster's head, ``auto`` (the cluster ``ray start`` started on this machine),
or None: a local Ray instance of ``workers`` CPUs, started and stopped by us.

Each job is a task with the resources app/reproduce/executors.job_resources gives it
(one CPU; one GPU when it runs on CUDA). The driver (this process) decides the order
and writes every marker, so resuming and skipping work as with local processes.

Storage: the jobs read and write the output folder by its absolute path, so that folder
must be on a filesystem every node mounts at the same path (NFS, a cluster filesystem;
on one machine, any folder). :meth:`RayExecutor.check` proves it before any job runs: a
probe file written here must be readable by a task on every node, and each node's
``npst_robot`` must be the driver's version; otherwise it fails naming the node.
"""

from __future__ import annotations

import secrets
import socket
import time
from pathlib import Path
from typing import Callable

from npst_robot.app.reproduce.executors import STOP_GRACE_S, ExecutorError, JobError

INSTALL_HINT = "install it with: pip install 'npst-robot[cluster]'"


def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise ExecutorError(f"--executor ray needs the ray package, which is not importable ({exc}); "
                            f"{INSTALL_HINT}") from None
    return ray


def _reachable(address: str, timeout: float = 3.0) -> None:
    """ExecutorError unless ``host:port`` accepts a TCP connection (Ray's own wait is long)."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise ExecutorError(f"--ray-address {address!r} is not host:port (e.g. 10.0.0.5:6379) or auto")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ExecutorError(f"cannot reach the Ray cluster at --ray-address {address}: "
                            f"{exc.strerror or exc} (is `ray start --head` running there?)") from None


def _probe(path: str, token: str) -> dict:
    """On one node: can it read the driver's probe file, and which npst_robot does it import?"""
    import npst_robot

    try:
        ok = Path(path).read_text() == token
    except OSError:
        ok = False
    return {"host": socket.gethostname(), "sees_out": ok, "version": getattr(npst_robot, "__version__", "?"),
            "package": str(Path(npst_robot.__file__).parent)}


def _run_task(runner, fn: str, kwargs: dict) -> dict:
    return runner(fn, kwargs)


class RayExecutor:
    """Jobs as Ray tasks on a local instance or a running cluster (see the module's docstring)."""

    name = "ray"

    def __init__(self, address: str | None = None, workers: int = 2, log: Callable[[str], None] = print):
        self.address, self.workers, self.log = address, max(1, int(workers)), log
        self.slots = self.workers
        self.refs: dict = {}  # ObjectRef -> key
        self.ray = None
        self.started_local = False

    def describe(self) -> str:
        where = f"a local Ray instance ({self.workers} CPUs)" if self.started_local else f"the Ray cluster at {self.address}"
        return f"Ray tasks on {where}, at most {self.slots} at once"

    def start(self) -> None:
        ray = self.ray = _import_ray()
        if self.address not in (None, "auto"):
            _reachable(self.address)
        kwargs = {"logging_level": "warning", "log_to_driver": True}
        try:
            if self.address is None:
                ray.init(num_cpus=self.workers, include_dashboard=False, **kwargs)
                self.started_local = True
            else:
                ray.init(address=self.address, **kwargs)
        except ConnectionError as exc:
            raise ExecutorError(f"cannot connect to the Ray cluster at --ray-address {self.address}: "
                                f"{str(exc).splitlines()[0]}") from None
        except Exception as exc:  # noqa: BLE001 - ray's own errors (auth, version): one line
            raise ExecutorError(f"cannot start Ray ({'local' if self.address is None else self.address}): "
                                f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None
        self._task = ray.remote(_run_task)
        total = ray.cluster_resources()
        self.slots = max(1, int(total.get("CPU", 1)))

    def check(self, jobs: list[dict], out_dir) -> None:
        """Refuse, before any job runs, a cluster that lacks a job's resources or does not share ``out_dir``."""
        from npst_robot.app.reproduce.executors import job_resources

        total = self.ray.cluster_resources()
        have = {"num_cpus": total.get("CPU", 0), "num_gpus": total.get("GPU", 0)}
        for job in jobs:
            need = job_resources(job)
            for k, n in need.items():
                if n and have.get(k, 0) < n:
                    what = {"num_cpus": "CPU", "num_gpus": "GPU"}.get(k, k)
                    raise ExecutorError(f"job {job.get('name', job['fn'])} asks for {n:g} {what}, and the Ray cluster "
                                        f"has {have.get(k, 0):g} (resources: CPU {have['num_cpus']:g}, "
                                        f"GPU {have['num_gpus']:g})")
        self._check_storage(Path(out_dir))

    def _check_storage(self, out_dir: Path) -> None:
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        import npst_robot

        ray = self.ray
        token = secrets.token_hex(8)
        probe = out_dir.resolve() / "jobs" / f".storage-probe-{token}"
        probe.parent.mkdir(parents=True, exist_ok=True)
        probe.write_text(self._probe_text(token))
        try:
            task = ray.remote(num_cpus=0)(_probe)
            nodes = [n for n in ray.nodes() if n.get("Alive")]
            refs = {task.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False))
                    .remote(str(probe), token): n for n in nodes}
            results = ray.get(list(refs), timeout=120)
        finally:
            probe.unlink(missing_ok=True)
        mine = getattr(npst_robot, "__version__", "?")
        for node, res in zip(refs.values(), results):
            name = f"{node.get('NodeManagerAddress')} ({res['host']})"
            if not res["sees_out"]:
                raise ExecutorError(f"Ray node {name} cannot read {probe.parent}: the Ray executor needs the output "
                                    "folder on a filesystem every node mounts at the same path (docs/cluster.md)")
            if res["version"] != mine:
                raise ExecutorError(f"Ray node {name} has npst_robot {res['version']} ({res['package']}), "
                                    f"the driver {mine}: install the same version on every node")

    def _probe_text(self, token: str) -> str:
        """What the driver writes into the probe file (the nodes must read back ``token``)."""
        return token

    def submit(self, key: str, runner, fn: str, kwargs: dict, resources: dict | None = None) -> None:
        res = dict(resources or {"num_cpus": 1})
        # max_retries 0: run_graph retries every failure itself (a raised error, a dead worker or node)
        ref = self._task.options(name=key, max_retries=0, **res).remote(runner, fn, kwargs)
        self.refs[ref] = key

    def _outcome(self, ref) -> tuple:
        key = self.refs.pop(ref)
        ray = self.ray
        try:
            return key, ray.get(ref), None
        except ray.exceptions.RayTaskError as exc:
            cause = exc.cause if getattr(exc, "cause", None) is not None else exc
            return key, None, JobError(type(cause).__name__, str(cause).splitlines()[0] if str(cause) else "",
                                       str(exc))
        except ray.exceptions.RayError as exc:  # worker or node died, task cancelled
            return key, None, JobError(type(exc).__name__, str(exc).splitlines()[0] if str(exc) else "", str(exc))

    def wait(self, timeout: float | None = None) -> list[tuple]:
        if not self.refs:
            return []
        ready, _ = self.ray.wait(list(self.refs), num_returns=len(self.refs), timeout=timeout)
        return [self._outcome(r) for r in ready]

    def drain(self) -> list[tuple]:
        return self.wait(0)

    def stop(self, force: Callable[[], bool] = lambda: False, grace_s: float = STOP_GRACE_S) -> list[tuple]:
        """Cancel every running task, then disconnect (stopping the local instance if we started it).

        The tasks are force-cancelled at once (their worker processes end): a job keeps no
        partial work, and Ray's gentle cancel (a KeyboardInterrupt in the task) was not
        delivered to a sleeping task here. Waits up to ``grace_s`` (less on ``force()``) for
        the cancellations to land; returns the outcomes of tasks that finished meanwhile.
        """
        out = []
        ray = self.ray
        if ray is None or not ray.is_initialized():
            return out
        try:
            out += [o for o in self.wait(0) if o[2] is None]
            for ref in list(self.refs):
                ray.cancel(ref, force=True)
            deadline = time.monotonic() + grace_s
            while self.refs and time.monotonic() < deadline and not force():
                out += [o for o in self.wait(0.1) if o[2] is None]
        finally:
            self.refs.clear()
            ray.shutdown()
        return out

    def close(self) -> None:
        if self.ray is not None and self.ray.is_initialized():
            self.ray.shutdown()

