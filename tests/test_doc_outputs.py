"""The example outputs in README.md and docs/*.md are what the commands print.

A documented output is a fenced block right after a marker line

    <!-- output: npst-robot run --style nervous --backend sim -->

The test runs the command (in a fresh home that shares the shipped config, demos and models,
so nothing an earlier example wrote is in the way) and checks every line of the block appears
in what the command printed (stdout and stderr), in the block's order. A tutorial's steps
are one marker: commands joined by `` && `` run in turn in one fresh home of their own, a
step ending in ``<<< 'TEXT'`` gets TEXT (and a newline) on its standard input, and the
block is checked against all they printed. A marker written ``<!-- long output: ... -->`` is a
tutorial that takes minutes (it learns a style on the fast preset): the suite only checks that
it parses; ``python scripts/check_long_docs.py`` runs it and compares, the same way. In a
documented line,
``...`` stands for any text (a path, a timestamp, a wall time) and a number written ``~X`` for
one within ``TOLERANCE`` of X relative (figures that follow the CPU's float arithmetic, such as
losses); every other character must match exactly.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MARKER = re.compile(r"^<!-- (?P<long>long )?output: (?P<cmd>npst-robot .+?) -->\s*$")
TOLERANCE = 0.05
"""Relative tolerance of a ``~X`` number (losses differ in their last digits between CPUs)."""
SHARED = ("config", "data", "models")


def documented_outputs(long: bool = False) -> list[tuple[str, int, str, list[str]]]:
    """(file, line, command, expected lines) of every marked output block in the docs (``long``: the
    long ones instead, module doc)."""
    found = []
    for doc in DOCS:
        lines = doc.read_text().splitlines()
        for i, line in enumerate(lines):
            m = MARKER.match(line)
            if not m or bool(m.group("long")) != long:
                continue
            if i + 1 >= len(lines) or not lines[i + 1].startswith("```"):
                raise AssertionError(f"{doc.name}:{i + 1}: an output marker must be followed by a fenced block")
            body = []
            for nxt in lines[i + 2:]:
                if nxt.startswith("```"):
                    break
                body.append(nxt)
            found.append((doc.name, i + 1, m.group("cmd"), [b for b in body if b.strip()]))
    return found


def line_pattern(expected: str) -> re.Pattern:
    """A documented line as a regex: ``...`` any text, ``~X`` a number (checked by :func:`numbers_close`)."""
    parts = re.split(r"(\.\.\.|~-?[0-9][0-9.e+-]*)", expected)
    rx = []
    for p in parts:
        if p == "...":
            rx.append(".*?")
        elif p.startswith("~"):
            rx.append(r"(-?[0-9][0-9.e+-]*)")
        else:
            rx.append(re.escape(p))
    return re.compile("".join(rx))


def numbers_close(expected: str, match: re.Match) -> bool:
    want = [float(x[1:]) for x in re.findall(r"~-?[0-9][0-9.e+-]*", expected)]
    got = [float(g) for g in match.groups()]
    return all(abs(g - w) <= TOLERANCE * max(abs(w), 1e-12) for g, w in zip(got, want))


def check_lines(expected: list[str], printed: str) -> str | None:
    """None when every expected line appears in ``printed``, in order; else what is missing."""
    out = printed.splitlines()
    pos = 0
    for exp in expected:
        rx = line_pattern(exp)
        for j in range(pos, len(out)):
            m = rx.search(out[j])
            if m and numbers_close(exp, m):
                pos = j + 1
                break
        else:
            return f"not printed (in this order): {exp!r}"
    return None


def test_the_line_patterns_match_what_they_should():
    assert check_lines(["a ~1.00 b ... c"], "x a 1.04 b whatever c") is None
    assert check_lines(["a ~1.00 b"], "a 1.2 b") is not None  # outside the tolerance
    assert check_lines(["first", "second"], "second\nfirst") is not None  # order
    assert check_lines(["win True"], "win False") is not None
    assert documented_outputs(), "no marked output blocks found in the docs"


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    """A fresh project home: the shipped config, demos and models, an empty runs/."""
    root = tmp_path_factory.mktemp("home")
    for name in SHARED:
        (root / name).symlink_to(ROOT / name)
    return root


def steps_of(command: str) -> list[tuple[list[str], str | None]]:
    """(argv, standard input or None) of each step of a marker's command (module doc)."""
    out = []
    for part in command.split(" && "):
        argv = shlex.split(part)
        if argv[0] != "npst-robot":
            raise AssertionError(f"{command!r}: every step must be an npst-robot command")
        stdin = None
        if "<<<" in argv:
            k = argv.index("<<<")
            argv, stdin = argv[:k], argv[k + 1] + "\n"
        out.append((argv, stdin))
    return out


def test_the_long_tutorials_parse_into_npst_robot_steps():
    long = documented_outputs(long=True)
    assert long, "no long output blocks found (docs/styles.md has the style tutorial)"
    for doc, line, command, expected in long:
        assert len(steps_of(command)) > 1 and expected, f"{doc}:{line}"


def test_a_tutorial_marker_splits_into_its_steps():
    steps = steps_of("npst-robot styles new x --scenario grid && npst-robot record --behaviour x <<< 'dd w'")
    assert steps == [(["npst-robot", "styles", "new", "x", "--scenario", "grid"], None),
                     (["npst-robot", "record", "--behaviour", "x"], "dd w\n")]


def run_documented(home: Path, tmp_path: Path, doc: str, line: int, command: str, expected: list[str]) -> str | None:
    """Run a marker's command in ``home`` (a tutorial: a fresh home of its own under ``tmp_path``);
    None when the block was printed, else what went wrong."""
    steps = steps_of(command)
    if len(steps) > 1:  # a tutorial: a home of its own, so its steps see only each other
        home = tmp_path / "home"
        home.mkdir()
        for name in SHARED:
            (home / name).symlink_to(ROOT / name)
    env = {**os.environ, "NPST_ROBOT_HOME": str(home), "COLUMNS": "200"}
    env.pop("NPST_ROBOT_DATA", None)
    printed = ""
    for argv, stdin in steps:
        proc = subprocess.run([sys.executable, "-m", "npst_robot.app.cli.main", *argv[1:]], cwd=home, env=env,
                              capture_output=True, text=True, timeout=1800, input=stdin)
        printed += proc.stdout + proc.stderr
        if proc.returncode != 0:
            return f"{doc}:{line}: `{shlex.join(argv)}` exited {proc.returncode}:\n{printed[-3000:]}"
    problem = check_lines(expected, printed)
    return None if problem is None else f"{doc}:{line}: `{command}`: {problem}\nprinted:\n{printed[-3000:]}"


@pytest.mark.slow
@pytest.mark.parametrize("doc,line,command,expected", documented_outputs(),
                         ids=[f"{d}:{n}" for d, n, _, _ in documented_outputs()])
def test_documented_output_is_printed(home, tmp_path, doc, line, command, expected):
    problem = run_documented(home, tmp_path, doc, line, command, expected)
    assert problem is None, problem
