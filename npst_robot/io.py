"""File and value helpers shared by every layer: atomic writes, JSON-ready values."""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np


def to_jsonable(value):
    """dicts, lists, tuples, numpy arrays and scalars -> plain JSON values.

    Non-finite floats become None, so the result always serialises as valid JSON.
    """
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()  # read once at import, before any worker thread exists


def atomic_write_bytes(path: Path, data: bytes, overwrite: bool = False) -> Path:
    """Write ``data`` to ``path`` through a temp file and a rename.

    Refuses to replace an existing file unless ``overwrite``; a crash leaves
    either the old file or the new one, never a partial file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp creates 0600; published files get the usual mode
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if overwrite:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)  # fails if path exists: no silent overwrite, even racing
            except FileExistsError:
                raise FileExistsError(
                    f"{path} already exists; pass overwrite=True (CLI: --overwrite) to replace it"
                ) from None
            os.unlink(tmp)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


# --------------------------------------------------------------------------- output locations


class OutputError(OSError):
    """An output location cannot be used (not creatable, not writable, or a file in the way)."""


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def check_output_dir(path, files=(), overwrite: bool = False, what: str = "--out") -> Path:
    """Check before any work that results can be written to the folder ``path``.

    The folder exists or can be created (its nearest existing ancestor is a folder),
    a file can be created in it (probed with a temp file, removed again; nothing else
    is created), and none of ``files`` (names inside it) exists unless ``overwrite``.
    Raises :class:`OutputError` or FileExistsError naming the path; returns ``Path(path)``.
    """
    path = Path(path)
    probe_dir = path
    while not probe_dir.exists():
        if probe_dir.parent == probe_dir:
            break
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        where = "is" if probe_dir == path else f"lies under {probe_dir}, which is"
        raise OutputError(f"{what} {path} {where} not a folder; choose another {what}")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".npst-write-check.", dir=probe_dir)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise OutputError(f"{what} {path} is not writable ({_reason(exc)} in {probe_dir}); "
                          f"choose another {what}") from None
    if not overwrite:
        for name in files:
            if (path / name).exists():
                raise FileExistsError(f"{path / name} already exists; pass --overwrite to replace it "
                                      f"or choose another {what}")
    return path


def rescue_root() -> Path:
    """Where results go when their own folder cannot be written: ``runs/rescued/``, else the temp folder."""
    from npst_robot.paths import runs_dir

    for root in (runs_dir("rescued"), Path(tempfile.gettempdir()) / "npst-robot-rescued"):
        try:
            root.mkdir(parents=True, exist_ok=True)
            check_output_dir(root)
            return root
        except OSError:
            continue
    return Path(tempfile.gettempdir())


def write_or_rescue(write, out, what: str):
    """``write(out)``; if that fails with an OSError (not FileExistsError), ``write(<rescue folder>)``.

    The finished work is never lost to an unwritable folder: the rescue folder is a
    fresh ``runs/rescued/<what>-XXXX/`` (else under the temp folder), and the
    :class:`OutputError` raised afterwards names both folders. Returns ``write``'s value.
    """
    try:
        return write(Path(out))
    except FileExistsError:
        raise
    except OSError as exc:
        first = exc
    rescue = Path(tempfile.mkdtemp(prefix=f"{what}-", dir=rescue_root()))
    try:
        write(rescue)
    except OSError as exc:
        raise OutputError(f"cannot write the {what} result to {out} ({_reason(first)}), nor to the rescue "
                          f"folder {rescue} ({_reason(exc)}); the result is lost") from None
    raise OutputError(f"cannot write the {what} result to {out} ({_reason(first)}); "
                      f"it is saved in {rescue} instead") from None


# --------------------------------------------------------------------------- interrupts


class defer_interrupts:
    """Hold Ctrl-C (SIGINT) while a block writes files that must be complete; re-raise it afterwards.

    Outside the main thread (the TUI's workers) it does nothing: signals only reach
    the main thread. ``interrupted`` says whether a Ctrl-C arrived inside the block.
    """

    def __init__(self, reraise: bool = True):
        self.reraise = reraise
        self.interrupted = False
        self._old = None
        self._installed = False

    def _handler(self, signum, frame):
        self.interrupted = True

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            try:
                self._old = signal.signal(signal.SIGINT, self._handler)
                self._installed = True
            except (ValueError, OSError):
                pass
        return self

    def __exit__(self, exc_type, exc, tb):
        import signal

        if self._installed:
            signal.signal(signal.SIGINT, self._old if self._old is not None else signal.default_int_handler)
        if self.interrupted and self.reraise and exc_type is None:
            raise KeyboardInterrupt
        return False
