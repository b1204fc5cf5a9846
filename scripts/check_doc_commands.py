"""Run every ``npst-robot`` command of the docs' bash blocks, in the docs' order, from a fresh home.

    python scripts/check_doc_commands.py [--timeout 30] [--only usage.md] [--list] [--json]

The order is README.md, then docs/*.md by name, each top to bottom; all commands share one
fresh project home (the shipped config, demos and models linked in, an empty runs/), so an
example that only works on a clean folder, or one that an earlier example's output blocks,
shows up as it would for a user going through the docs. Each command gets ``--timeout``
seconds: longer ones (training, reproduce) are stopped and reported as "long" (the suite
and the study commands of docs/npst.md check those); commands with placeholders (DIR,
<...>, $VAR) are listed as not runnable, and those that wait for a person's keys (record,
tui) as interactive. The example *outputs* are checked by
tests/test_doc_outputs.py; this checks that the example *commands* run.
Exit status 1 if a command exited non-zero within its time.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PLACEHOLDER = re.compile(r"\$|<|>|\b[A-Z][A-Z0-9_]{1,}\b(?!\.)|\.\.\.|\|")


def doc_commands(only: str | None = None) -> list[tuple[str, int, str]]:
    """(doc, line, command) of every npst-robot line in a bash block, comments stripped."""
    out = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        if only and doc.name != only:
            continue
        in_block = False
        for i, line in enumerate(doc.read_text().splitlines(), 1):
            if line.startswith("```"):
                in_block = not in_block and line.strip() in ("```bash", "```sh")
                continue
            text = line.split(" # ")[0].strip()
            if in_block and text.startswith("npst-robot "):
                out.append((doc.name, i, text))
    return out


INTERACTIVE = ("npst-robot record", "npst-robot tui")
"""Commands that wait for a person's keys (the tests drive them with piped keys and the Pilot)."""


def run_one(command: str, home: Path, timeout: float) -> dict:
    import glob

    argv = []
    for arg in shlex.split(command):  # the shell's globbing, as a user's shell would expand it
        matches = sorted(glob.glob(arg, root_dir=home)) if any(c in arg for c in "*?[") else []
        argv += matches or [arg]
    env = {**os.environ, "NPST_ROBOT_HOME": str(home)}
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "npst_robot.app.cli.main", *argv[1:]], cwd=home, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)  # the commands' own Ctrl-C path: partial work kept, then exit 130
        try:
            out, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
        return {"status": "long", "exit": proc.returncode, "wall_s": round(time.perf_counter() - t0, 1)}
    last = (err.strip().splitlines() or out.strip().splitlines() or [""])[-1]
    return {"status": "ok" if proc.returncode == 0 else "FAILED", "exit": proc.returncode,
            "wall_s": round(time.perf_counter() - t0, 1), "last_line": last[:300]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds per command (default 30)")
    ap.add_argument("--only", help="one doc file, e.g. usage.md")
    ap.add_argument("--list", action="store_true", help="list the commands; run nothing")
    ap.add_argument("--json", action="store_true", help="print one JSON document at the end")
    args = ap.parse_args(argv)
    commands = doc_commands(args.only)
    if args.list:
        for doc, line, cmd in commands:
            print(f"{doc}:{line}: {cmd}")
        return 0
    results = []
    with tempfile.TemporaryDirectory(prefix="npst-docs-") as tmp:
        home = Path(tmp)
        for name in ("config", "data", "models"):
            (home / name).symlink_to(ROOT / name)
        for doc, line, cmd in commands:
            if PLACEHOLDER.search(cmd.split(" ", 1)[1]):
                res = {"status": "placeholder"}
            elif cmd.startswith(INTERACTIVE):
                res = {"status": "interactive"}
            else:
                res = run_one(cmd, home, args.timeout)
            results.append({"doc": doc, "line": line, "command": cmd, **res})
            tail = f" ({res['wall_s']} s)" if "wall_s" in res else ""
            extra = f": {res['last_line']}" if res["status"] == "FAILED" else ""
            print(f"{res['status']:>11}  {doc}:{line}  {cmd}{tail}{extra}", flush=True)
    counts = {s: sum(r["status"] == s for r in results)
              for s in ("ok", "FAILED", "long", "placeholder", "interactive")}
    print(" ".join(f"{k} {v}" for k, v in counts.items()))
    if args.json:
        print(json.dumps({"counts": counts, "results": results}, indent=1))
    return 1 if counts["FAILED"] else 0


if __name__ == "__main__":
    sys.exit(main())
