"""Output helpers shared by CLI commands: exit codes, JSON documents, errors, progress bars, tables.

Every command ends with one of four exit statuses (:data:`EXIT_OK`, :data:`EXIT_FAILED`,
:data:`EXIT_USAGE`, :data:`EXIT_INTERRUPTED`) and reports an error through :func:`fail`
(or :func:`usage`): one ``error: ...`` line on stderr and, under ``--json``, the document
``{"error": {"kind": ..., "message": ...}}`` on stdout, so stdout is never empty.
"""

from __future__ import annotations

import json
import os
import sys

from npst_robot.io import to_jsonable

#: Exit statuses of every command: success, a failed check or invalid data, bad usage, interrupted (Ctrl-C).
EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

_state = {"json": False, "emitted": False}


def set_json_mode(on: bool) -> None:
    """Whether the running command prints JSON (main() sets it from ``--json``); resets the emitted flag."""
    _state["json"] = bool(on)
    _state["emitted"] = False


def json_mode() -> bool:
    return _state["json"]


def emit_json(document) -> None:
    """Print exactly one JSON document on stdout."""
    json.dump(to_jsonable(document), sys.stdout, indent=2)
    sys.stdout.write("\n")
    sys.stdout.flush()
    _state["emitted"] = True


def error_kind(error) -> str:
    """The ``kind`` of an error document: the exception's class name, or the string given."""
    if isinstance(error, BaseException):
        return type(error).__name__
    return "error"


def fail(error, code: int = EXIT_FAILED, kind: str | None = None) -> int:
    """Report ``error`` (an exception or a message) and return ``code``.

    stderr gets ``error: <message>``; under ``--json`` stdout gets
    ``{"error": {"kind", "message", "exit_code"}}`` unless the command already printed its
    document (stdout holds exactly one document).
    """
    message = str(error) if not isinstance(error, KeyError) else str(error.args[0] if error.args else error)
    print(f"error: {message}", file=sys.stderr)
    if _state["json"] and not _state["emitted"]:
        emit_json({"error": {"kind": kind or error_kind(error), "message": message, "exit_code": code}})
    return code


def usage(error, kind: str | None = None) -> int:
    """:func:`fail` with the bad-usage status (a wrong flag, an unknown or invalid preset or config file)."""
    return fail(error, EXIT_USAGE, kind=kind or ("usage" if isinstance(error, str) else None))


def info(message: str) -> None:
    """Human-readable text: stderr, so --json output stays clean."""
    print(message, file=sys.stderr)


QUIET_ENV = "NPST_ROBOT_QUIET"


def set_quiet(on: bool) -> None:
    """``npst-robot --quiet`` (or ``NPST_ROBOT_QUIET=1``): no progress bars or progress lines, here and in
    the worker processes this one starts. The environment variable is the one record of it, so the
    workers inherit it."""
    if on:
        os.environ[QUIET_ENV] = "1"
    else:
        os.environ.pop(QUIET_ENV, None)


def quiet() -> bool:
    return os.environ.get(QUIET_ENV, "") not in ("", "0")


#: Job-graph lines that are progress (silenced by ``--quiet``); the rest (FAILED, blocked, retry,
#: interrupted, stopped) are always printed.
PROGRESS_PREFIXES = ("start ", "done ", "skipped ", "executor: ")


def progress_line(message: str) -> None:
    """A line of a job graph's log on stderr; a progress line (``PROGRESS_PREFIXES``) not with ``--quiet``."""
    if not (quiet() and message.startswith(PROGRESS_PREFIXES)):
        info(message)


class LineProgress:
    """Progress where stderr is not a terminal (a CI log, ``| tee``, a file): no bar redrawn hundreds of
    times, one line when the unit of work finishes, with the figures the bar showed:
    ``irl grid/fall: 101/101 in 3.2 s (gap=0.012)``. The part of tqdm's interface the commands use."""

    def __init__(self, iterable=None, total=None, desc: str = "", **_ignored):
        import time

        if total is None and hasattr(iterable, "__len__"):
            total = len(iterable)
        self.iterable, self.total, self.desc, self.n = iterable, total, desc, 0
        self.postfix = ""
        self._t0, self._closed = time.perf_counter(), False

    def __iter__(self):
        for item in self.iterable or ():
            yield item
            self.n += 1
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix(self, ordered_dict=None, refresh: bool = True, **kwargs) -> None:
        items = {**(ordered_dict or {}), **kwargs}
        self.postfix = ", ".join(f"{k}={v}" for k, v in items.items())

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        self.postfix = str(s)

    def set_description(self, desc: str | None = None, refresh: bool = True) -> None:
        self.desc = desc or ""

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        import time

        if self._closed:
            return
        self._closed = True
        done = f"{self.n}/{self.total}" if self.total is not None else str(self.n)
        tail = f" ({self.postfix})" if self.postfix else ""
        info(f"{self.desc or 'progress'}: {done} in {time.perf_counter() - self._t0:.1f} s{tail}")


def progress(iterable=None, total=None, desc: str = "", disable: bool | None = None, **kwargs):
    """Progress on stderr: a tqdm bar on a terminal, else one :class:`LineProgress` line when the work is
    done; nothing with ``disable=True`` (a ``--json`` run without a terminal) or ``--quiet``."""
    from tqdm import tqdm

    if disable or quiet():
        return tqdm(iterable, total=total, desc=desc, disable=True, file=sys.stderr, **kwargs)
    if not sys.stderr.isatty():
        return LineProgress(iterable, total=total, desc=desc)
    return tqdm(iterable, total=total, desc=desc, disable=False, file=sys.stderr, dynamic_ncols=True, **kwargs)


def table(rows: list[dict], columns: list[str]) -> str:
    """A Markdown table of ``rows`` (dicts) with the given columns."""
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.3f}"
        return str(v)

    cells = [[fmt(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c)
              for i, c in enumerate(columns)]
    line = lambda vals: "| " + " | ".join(v.ljust(w) for v, w in zip(vals, widths)) + " |"
    out = [line(columns), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    out += [line(row) for row in cells]
    return "\n".join(out)
