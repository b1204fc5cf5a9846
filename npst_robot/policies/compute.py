"""Where and how the networks compute: device, precision, memory layout, optimizer kernel, threads.

``[device]`` (and ``[device.<scenario>]``) in a preset, ``--device`` / ``--precision``
on the commands. Every field has a safe default and ``auto`` values that resolve
on the machine at hand:

- ``device``: ``auto`` picks CUDA when PyTorch sees a GPU, else the CPU.
- ``precision``: ``bf16`` runs the Q-learning update's forward and backward passes
  under bfloat16 autocast, keeping fp32 master weights and optimizer state (the
  checkpoint stays fp32). ``auto`` means bf16 on a GPU that supports it and on a CPU
  with native bf16 instructions (AVX512-BF16 or AMX), fp32 elsewhere; on a CPU
  without them bf16 is emulated and slower, so ``bf16`` is refused there.
- ``channels_last``: NHWC layout of the conv nets' weights and inputs (oneDNN's
  fast path on CPU).
- ``optimizer``: which Adam kernel (``fused``, ``foreach`` or ``loop``; the same
  algorithm, different rounding in the last bit).

Checkpoints never depend on any of this: weights are saved as fp32 CPU tensors.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import torch

from npst_robot.policies.presets import Preset, check, load_scenario_section

DEVICES = ("auto", "cpu", "cuda")
PRECISIONS = ("auto", "fp32", "bf16")
OPTIMIZERS = ("fused", "foreach", "loop")


class DeviceError(ValueError):
    """A device or precision was asked for that this machine does not have."""


@lru_cache(maxsize=1)
def cpu_fields() -> dict[str, str]:
    """The first processor's fields of /proc/cpuinfo ("model name", "cpu MHz", "flags", ...); {} where it is absent."""
    fields = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if not line.strip():
                    break  # the end of the first processor's block
                key, _, value = line.partition(":")
                fields[key.strip()] = value.strip()
    except OSError:
        return {}
    return fields


@lru_cache(maxsize=1)
def cpu_bf16_native() -> bool:
    """Whether this CPU has native bf16 arithmetic (AVX512-BF16 or AMX-BF16) that oneDNN uses."""
    if not ({"avx512_bf16", "amx_bf16"} & set(cpu_fields().get("flags", "").split())):
        return False
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def cuda_available() -> bool:
    return torch.cuda.is_available()


@dataclass(frozen=True)
class ComputeConfig:
    """How networks compute (``[device]``, ``[device.<scenario>]`` in a preset; both optional)."""

    device: str = "auto"
    """auto | cpu | cuda. auto: CUDA when a GPU is visible, else CPU."""
    precision: str = "auto"
    """auto | fp32 | bf16: the Q-learning update's autocast dtype (master weights stay fp32)."""
    channels_last: bool = True
    """NHWC layout for the conv nets during training."""
    optimizer: str = "fused"
    """fused | foreach | loop: the Adam kernel of Q-learning."""
    threads: int = 0
    """torch threads of one job; 0 = the cores allotted to it (all cores / parallel jobs)."""

    def __post_init__(self) -> None:
        check(self.device in DEVICES, "device.device", f"must be one of {', '.join(DEVICES)}, got {self.device!r}")
        check(self.precision in PRECISIONS, "device.precision",
              f"must be one of {', '.join(PRECISIONS)}, got {self.precision!r}")
        check(isinstance(self.channels_last, bool), "device.channels_last",
              f"must be true or false, got {self.channels_last!r}")
        check(self.optimizer in OPTIMIZERS, "device.optimizer",
              f"must be one of {', '.join(OPTIMIZERS)}, got {self.optimizer!r}")
        check(isinstance(self.threads, int) and not isinstance(self.threads, bool) and self.threads >= 0,
              "device.threads", f"must be an integer >= 0, got {self.threads!r}")

    @classmethod
    def from_preset(cls, preset: Preset | dict | str = "fast", scenario: str | None = None,
                    **overrides) -> "ComputeConfig":
        """[device], then [device.<scenario>], then ``overrides`` (None ignored); absent tables: defaults."""
        return load_scenario_section(cls, preset, "device", scenario, **overrides)

    def to_dict(self) -> dict:
        return asdict(self)

    # ------------------------------------------------------------------ resolved on this machine

    def torch_device(self) -> torch.device:
        """The device to compute on; DeviceError when ``cuda`` is asked for and there is none."""
        if self.device == "cuda":
            if not cuda_available():
                raise DeviceError("device 'cuda' was asked for, but PyTorch sees no CUDA GPU "
                                  "(use --device cpu or auto)")
            return torch.device("cuda")
        if self.device == "auto" and cuda_available():
            return torch.device("cuda")
        return torch.device("cpu")

    def use_bf16(self) -> bool:
        """Whether the update runs under bf16 autocast; DeviceError when ``bf16`` cannot be native here."""
        dev = self.torch_device()
        native = torch.cuda.is_bf16_supported() if dev.type == "cuda" else cpu_bf16_native()
        if self.precision == "bf16" and not native:
            raise DeviceError(f"precision 'bf16' was asked for, but this {dev.type.upper()} has no native bf16 "
                              f"arithmetic (it would be emulated and slower); use --precision fp32 or auto")
        return self.precision == "bf16" or (self.precision == "auto" and native)

    def resolved(self) -> dict:
        """What this config means on this machine (for summaries and model.json)."""
        dev = self.torch_device()
        return {"device": dev.type, "precision": "bf16" if self.use_bf16() else "fp32",
                "channels_last": self.channels_last, "optimizer": self.optimizer,
                "threads": torch.get_num_threads()}

    def autocast(self):
        """The context of a forward/backward pass: bf16 autocast, or nothing."""
        if not self.use_bf16():
            return contextlib.nullcontext()
        return torch.autocast(self.torch_device().type, dtype=torch.bfloat16)

    def adam(self, params, lr: float) -> torch.optim.Adam:
        """Adam with the configured kernel (fused falls back to foreach where the device lacks it)."""
        params = list(params)
        if self.optimizer == "fused":
            try:
                return torch.optim.Adam(params, lr=lr, fused=True)
            except RuntimeError:
                return torch.optim.Adam(params, lr=lr, foreach=True)
        return torch.optim.Adam(params, lr=lr, foreach=self.optimizer == "foreach")


CPU_ONLY = ComputeConfig(device="cpu", precision="fp32", channels_last=False, optimizer="loop")
"""The reference path: what every computation did before these options existed."""


BUSY_SAMPLE_S = 0.3
"""How long :func:`busy_cores` watches the CPUs' times before a job picks its threads."""


def _cpu_ticks(stat_path: str | Path = "/proc/stat") -> dict[int, tuple[int, int]] | None:
    """Per-CPU (busy, total) clock ticks since boot from the kernel's ``/proc/stat``; None where it has none.

    Busy is every field but idle and iowait (user, nice, system, irq, softirq, steal; guest
    time is already inside user).
    """
    try:
        text = Path(stat_path).read_text()
    except OSError:
        return None
    ticks = {}
    for line in text.splitlines():
        name, _, rest = line.partition(" ")
        if not (name.startswith("cpu") and name[3:].isdigit()):
            continue
        try:
            v = [int(x) for x in rest.split()[:8]]
        except ValueError:
            continue
        if len(v) < 4:
            continue
        idle = v[3] + (v[4] if len(v) > 4 else 0)
        ticks[int(name[3:])] = (sum(v) - idle, sum(v))
    return ticks or None


def busy_cores(cores: int, sample_s: float = BUSY_SAMPLE_S, stat_path: str | Path = "/proc/stat") -> int:
    """Cores that other work keeps busy now, rounded, at most ``cores``.

    Measured over ``sample_s`` seconds from the per-CPU times in ``/proc/stat`` (the CPUs
    this process may run on), while this process sleeps. The 1-minute load average is
    the fallback where there is no ``/proc/stat``: it still counts work that ended a
    minute ago, so a command started just after a build saw a busy machine and kept one
    thread of two for the whole of its run (docs/benchmarks.md).
    """
    busy = _busy_from_stat(sample_s, stat_path)
    if busy is None:
        try:
            busy = os.getloadavg()[0]
        except (AttributeError, OSError):  # not every platform has one
            busy = 0.0
    return min(int(cores), max(0, int(busy + 0.5)))


def _busy_from_stat(sample_s: float, stat_path: str | Path) -> float | None:
    """Busy cores (a fraction per CPU, summed over this process's CPUs) between two reads of
    ``stat_path`` ``sample_s`` apart; None where there is no ``/proc/stat``."""
    before = _cpu_ticks(stat_path)
    if before is None:
        return None
    time.sleep(max(0.0, float(sample_s)))
    after = _cpu_ticks(stat_path) or {}
    common = [k for k in before if k in after]
    allowed = _allowed_cpus()
    cpus = [k for k in common if k in allowed] or common
    if not cpus:
        return None
    return sum((after[k][0] - before[k][0]) / max(1, after[k][1] - before[k][1]) for k in cpus)


def job_threads(parallel_jobs: int = 1, cores: int | None = None, busy: int | None = None) -> int:
    """Torch threads for one of ``parallel_jobs`` jobs: its share of the cores other work leaves free.

    ``busy`` (default :func:`busy_cores`) cores are taken away first, so a job started beside
    another training does not put two threads on one core. Oversubscribed, every small
    parallel region waits for a descheduled thread: a catch DQN training with 2 threads beside
    a 2-thread job ran 5.5x slower per episode than with 1 (docs/benchmarks.md). At least 1.
    """
    cores = _cores() if cores is None else int(cores)
    share = cores // max(1, int(parallel_jobs))
    if share <= 1:  # one thread whatever the other work: no need to measure it
        return 1
    free = cores - (busy_cores(cores) if busy is None else max(0, int(busy)))
    return max(1, min(share, free))


CORE_LOCKS_ENV = "NPST_ROBOT_CORE_LOCKS"
"""A directory for the core claims instead of ``<tmp>/npst-robot-cores-<uid>`` (tests use their own)."""

_held: list = []  # this process's claimed cores: open, locked files; the claim ends when they close


def core_lock_dir() -> Path:
    """Where the claims live: one lock file per core, shared by this user's commands."""
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return Path(os.environ.get(CORE_LOCKS_ENV) or Path(tempfile.gettempdir()) / f"npst-robot-cores-{uid}")


def claim_cores(n: int, cores: int | None = None, directory: str | Path | None = None) -> int | None:
    """Claim up to ``n`` of the ``cores`` for this process; returns how many it got (None: cannot claim here).

    A claim is an exclusive non-blocking ``flock`` on ``core-<k>.lock``, tried in order
    k = 0, 1, ...: two commands started at the same moment split the cores between them
    (each gets the locks the other has not taken), where the busy-core measure would show
    both an idle machine. The kernel drops a claim when its process ends, however it
    ends, so no claim outlives its job. Claims this process held before are released
    first (one process runs one job at a time).
    """
    try:
        import fcntl
    except ImportError:  # no flock on this platform: nothing to claim with
        return None
    release_cores()
    if cores is None:
        cores = _cores()
    folder = Path(directory) if directory is not None else core_lock_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    for k in range(int(cores)):
        if len(_held) >= n:
            break
        try:
            f = open(folder / f"core-{k}.lock", "a+")
        except OSError:
            return None if not _held else len(_held)
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # another job holds this core
            f.close()
            continue
        _held.append(f)
    return len(_held)


def release_cores() -> None:
    """End this process's claim (its lock files closed)."""
    while _held:
        _held.pop().close()


def _allowed_cpus() -> set[int]:
    """The CPUs this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return set(os.sched_getaffinity(0))
    return set(range(os.cpu_count() or 1))


def _cores() -> int:
    return len(_allowed_cpus())


def claimed_job_threads(parallel_jobs: int = 1, cores: int | None = None) -> int:
    """Torch threads per job for ``parallel_jobs`` jobs of this process: :func:`job_threads`'s share,
    as far as the core claims of other commands leave it (:func:`claim_cores`); at least 1."""
    cores = _cores() if cores is None else int(cores)
    per_job = job_threads(parallel_jobs, cores)
    got = claim_cores(per_job * max(1, int(parallel_jobs)), cores)
    return per_job if got is None else max(1, min(per_job, got // max(1, int(parallel_jobs))))


def set_job_threads(config: ComputeConfig, parallel_jobs: int = 1) -> int:
    """Set torch's thread count for a job: ``config.threads``, else its share of the cores that the
    work running now and other commands' claims leave free (:func:`claimed_job_threads`); returns it."""
    if config.threads:
        claim_cores(config.threads)  # so that commands started after this one see these cores taken
        n = config.threads
    else:
        n = claimed_job_threads(parallel_jobs)
    torch.set_num_threads(n)
    return n


__all__ = ["CPU_ONLY", "ComputeConfig", "DEVICES", "DeviceError", "OPTIMIZERS", "PRECISIONS", "cpu_bf16_native",
           "BUSY_SAMPLE_S", "CORE_LOCKS_ENV", "busy_cores", "claim_cores", "claimed_job_threads", "core_lock_dir",
           "job_threads", "release_cores", "set_job_threads"]
