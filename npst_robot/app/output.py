"""Output helpers shared by CLI commands: exit codes, JSON documents, errors, progress bars, tables.

Every command ends with one of four exit statuses (:data:`EXIT_OK`, :data:`EXIT_FAILED`,
:data:`EXIT_USAGE`, :data:`EXIT_INTERRUPTED`) and reports an error through :func:`fail`
(or :func:`usage`): one ``error: ...`` line on stderr and, under ``--json``, the document
``{"error": {"kind": ..., "message": ...}}`` on stdout, so stdout is never empty.
"""

from __future__ import annotations

import json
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


def progress(iterable=None, total=None, desc: str = "", disable: bool | None = None, **kwargs):
    """A tqdm progress bar on stderr (hidden when stderr is not a terminal unless forced)."""
    from tqdm import tqdm

    if disable is None:
        disable = not sys.stderr.isatty()
    return tqdm(iterable, total=total, desc=desc, disable=disable, file=sys.stderr,
                dynamic_ncols=True, **kwargs)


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
