"""Output helpers shared by CLI commands: exit codes, JSON documents, progress bars, tables."""

from __future__ import annotations

import json
import sys

from npst_robot.io import to_jsonable

#: Exit statuses of every command: success, a failed check or invalid data, bad usage.
EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2


def emit_json(document) -> None:
    """Print exactly one JSON document on stdout."""
    json.dump(to_jsonable(document), sys.stdout, indent=2)
    sys.stdout.write("\n")
    sys.stdout.flush()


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
