"""Run mypy on the package and hold it to a baseline that only shrinks.

    python scripts/typecheck.py            # exit 1 if any file has more errors than its baseline
    python scripts/typecheck.py --update   # write the current counts as the new baseline (only after fixing)
    python scripts/typecheck.py --json

The settings are ``[tool.mypy]`` of pyproject.toml; mypy's version is pinned by the ``typecheck``
extra (``pip install -e ".[typecheck]"``), since another release counts differently. The baseline,
``scripts/typecheck_baseline.json``, holds the error count per file: a file over its count (or a
new file with errors) fails, naming the file and its new errors; a file under it is reported so the
baseline can be lowered with ``--update``, which refuses to raise the total (errors may move between
files when a module is split, never grow).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "scripts" / "typecheck_baseline.json"
ERROR = re.compile(r"^(?P<file>[^:\s]+\.py):(?P<line>\d+): error: (?P<text>.*)$")


def run_mypy() -> tuple[Counter, dict[str, list[str]], str]:
    proc = subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary", "--no-color-output"],
                          cwd=ROOT, capture_output=True, text=True)
    if proc.returncode not in (0, 1):  # 2: mypy itself failed (a bad config, a crash)
        sys.exit(f"typecheck: mypy failed (exit {proc.returncode}):\n{proc.stderr or proc.stdout}")
    counts: Counter = Counter()
    lines: dict[str, list[str]] = {}
    for line in proc.stdout.splitlines():
        m = ERROR.match(line)
        if m:
            counts[m["file"]] += 1
            lines.setdefault(m["file"], []).append(line)
    return counts, lines, proc.stdout


def compare(counts: Counter, baseline: dict[str, int]) -> tuple[dict, dict]:
    """({file: (now, baseline)} over the baseline, {file: (now, baseline)} under it)."""
    worse = {f: (n, baseline.get(f, 0)) for f, n in counts.items() if n > baseline.get(f, 0)}
    better = {f: (counts.get(f, 0), b) for f, b in baseline.items() if counts.get(f, 0) < b}
    return worse, better


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--update", action="store_true", help="lower the baseline to the current counts")
    ap.add_argument("--json", action="store_true", help="print {errors, baseline, worse, better} as JSON")
    args = ap.parse_args(argv)
    baseline = json.loads(BASELINE.read_text()) if BASELINE.exists() else {}
    counts, lines, _ = run_mypy()
    worse, better = compare(counts, baseline)
    total, base_total = sum(counts.values()), sum(baseline.values())
    if args.update:
        if BASELINE.exists() and total > base_total:
            print(f"typecheck: not updating: {total} errors, more than the baseline's {base_total}", file=sys.stderr)
            for f in sorted(worse):
                print(f"  {f}: {worse[f][0]} (baseline {worse[f][1]})", file=sys.stderr)
            return 1
        BASELINE.write_text(json.dumps(dict(sorted(counts.items())), indent=1) + "\n")
        print(f"typecheck: baseline written: {total} errors in {len(counts)} files (was {base_total})")
        return 0
    if args.json:
        print(json.dumps({"errors": total, "baseline": base_total, "worse": worse, "better": better}))
    else:
        print(f"typecheck: mypy finds {total} errors; the baseline allows {base_total}")
        for f in sorted(worse):
            print(f"  MORE in {f}: {worse[f][0]} (baseline {worse[f][1]})")
            for line in lines.get(f, []):
                print(f"    {line}")
        if better:
            print(f"  {len(better)} files have fewer errors than the baseline: lower it with "
                  "python scripts/typecheck.py --update")
    return 1 if worse else 0


if __name__ == "__main__":
    sys.exit(main())
