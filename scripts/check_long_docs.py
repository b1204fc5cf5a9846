"""Run the docs' long tutorials (``<!-- long output: ... -->`` markers) and compare what they print.

    python scripts/check_long_docs.py [--only styles.md] [--list]

The suite's tests/test_doc_outputs.py checks every short example output and only parses these
(each learns a style on the fast preset: minutes, not seconds). This runs each one from a fresh
project home of its own (the shipped config, demos and models linked in, an empty runs/), step
by step, with the same line rules (``...`` any text, ``~X`` within 5 % relative), and prints one
line per tutorial with its wall time. Exit status 1 when one did not print its block.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _doc_outputs():
    """tests/test_doc_outputs.py as a module: its parser and runner are the ones the suite uses."""
    spec = importlib.util.spec_from_file_location("doc_outputs", ROOT / "tests" / "test_doc_outputs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", help="only the tutorials of this doc file (e.g. styles.md)")
    p.add_argument("--list", action="store_true", help="list the long tutorials and exit")
    args = p.parse_args(argv)
    docs = _doc_outputs()
    found = [t for t in docs.documented_outputs(long=True) if args.only in (None, t[0])]
    if not found:
        print(f"no long tutorials{' in ' + args.only if args.only else ''}", file=sys.stderr)
        return 1
    failed = 0
    for doc, line, command, expected in found:
        steps = len(docs.steps_of(command))
        if args.list:
            print(f"{doc}:{line}: {steps} steps, {len(expected)} documented lines")
            continue
        with tempfile.TemporaryDirectory(prefix="npst-long-docs-") as tmp:
            t0 = time.perf_counter()
            problem = docs.run_documented(Path(tmp), Path(tmp), doc, line, command, expected)
            wall = time.perf_counter() - t0
        print(f"{doc}:{line}: {'ok' if problem is None else 'FAILED'} ({steps} steps, {wall:.0f} s)", flush=True)
        if problem is not None:
            failed += 1
            print(problem)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
