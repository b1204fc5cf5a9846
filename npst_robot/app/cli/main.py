"""The ``npst-robot`` command line.

Each command group lives in its own module exposing ``register(subparsers)``;
the handler it sets with ``set_defaults(func=...)`` returns the exit status.
Conventions for every command: ``--help`` explains; ``--json`` prints exactly
one JSON document on stdout (human text goes to stderr); exit status 0 on
success, 1 on a failed check or invalid data, 2 on bad usage (``EXIT_OK``,
``EXIT_FAILED``, ``EXIT_USAGE`` in app/output.py).
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Modules that add sub-commands, in the order --help lists them.
COMMAND_MODULES = [
    "npst_robot.app.cli.demos",
    "npst_robot.app.cli.env",
    "npst_robot.app.cli.irl",
    "npst_robot.app.cli.train",
    "npst_robot.app.cli.evaluate",
    "npst_robot.app.cli.transfer",
    "npst_robot.app.cli.reproduce",
    "npst_robot.app.cli.sweep",
    "npst_robot.app.cli.hil",
    "npst_robot.app.cli.run",
    "npst_robot.app.cli.record",
    "npst_robot.app.cli.replay",
    "npst_robot.app.cli.tui",
]

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="npst-robot",
        description=(
            "Neural Policy Style Transfer on TEO's right arm: record demonstrations, "
            "learn rewards (MaxEnt Deep IRL), train Q-networks, transfer a style, "
            "and run it on a simulated or real arm."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
