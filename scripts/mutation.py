#!/usr/bin/env python3
"""Mutation testing of the safety-critical modules with mutmut 3 (not part of CI).

    pip install -e ".[mutation]" && python scripts/mutation.py
    python scripts/mutation.py --module npst_robot/drivers/guard.py

Mutates ``npst_robot/drivers/guard.py`` and ``npst_robot/drivers/can/cia402.py``
(or the ``--module`` given) against a narrow test selection, in a scratch copy
of the project (the working tree is left alone), one worker process, and
prints per module the mutants killed, the survivors and the score. The
survivors judged equivalent are listed in docs/drivers.md; any other
survivor is a missing test.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODULES = ("npst_robot/drivers/guard.py", "npst_robot/drivers/can/cia402.py")
TESTS = ("tests/drivers/test_guard.py", "tests/drivers/test_cia402.py")
COPY = ("npst_robot", "config", "pyproject.toml", "tests/conftest.py", "tests/drivers/conftest.py",
        "tests/drivers/yarp_env.py", *TESTS)


def scratch_copy(dest: Path, modules, tests) -> None:
    for rel in COPY:
        src = ROOT / rel
        if src.is_dir():
            shutil.copytree(src, dest / rel, ignore=shutil.ignore_patterns("__pycache__"))
        elif src.exists():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    cfg = ["[mutmut]", "source_paths = npst_robot", "only_mutate ="]
    cfg += [f"    {m}" for m in modules]
    cfg += ["pytest_add_cli_args_test_selection ="] + [f"    {t}" for t in tests]
    cfg += ["also_copy =", "    config"]
    (dest / "setup.cfg").write_text("\n".join(cfg) + "\n")


def run(module_list, tests, keep: bool) -> dict:
    work = Path(tempfile.mkdtemp(prefix="npst-mutation-"))
    try:
        scratch_copy(work, module_list, tests)
        mutmut = [sys.executable, "-m", "mutmut"]
        subprocess.run(mutmut + ["run", "--max-children", "1"], cwd=work, check=False)
        subprocess.run(mutmut + ["export-cicd-stats"], cwd=work, check=True, capture_output=True)
        stats = json.loads((work / "mutants" / "mutmut-cicd-stats.json").read_text())
        listing = subprocess.run(mutmut + ["results"], cwd=work, capture_output=True, text=True).stdout
        survivors = [line.strip().split(":")[0] for line in listing.splitlines() if "survived" in line]
        return {"stats": stats, "survivors": survivors, "work": str(work) if keep else None}
    finally:
        if not keep:
            shutil.rmtree(work, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--module", action="append", help="a module to mutate (default: guard.py and cia402.py)")
    ap.add_argument("--keep", action="store_true", help="keep the scratch copy (to inspect mutants with mutmut show)")
    args = ap.parse_args(argv)
    result = run(args.module or MODULES, TESTS, args.keep)
    s = result["stats"]
    killed, survived = s.get("killed", 0), s.get("survived", 0)
    total = killed + survived + s.get("timeout", 0) + s.get("suspicious", 0) + s.get("no_tests", 0)
    score = killed / total if total else float("nan")
    print(json.dumps(s))
    for name in result["survivors"]:
        print(f"survived: {name}")
    print(f"mutation score: {killed}/{total} killed ({score:.1%}), {survived} survived")
    if result["work"]:
        print(f"scratch copy kept in {result['work']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
