"""The ``npst-robot`` command line.

Each command group lives in its own module exposing ``register(subparsers)``;
the handler it sets with ``set_defaults(func=...)`` returns the exit status.
Conventions for every command: ``--help`` explains; ``--json`` prints exactly
one JSON document on stdout (human text goes to stderr), on a failure the error
document ``{"error": {"kind", "message", "exit_code"}}``; exit status 0 on
success, 1 on a failed check or invalid data, 2 on bad usage (argparse's errors,
an unknown or invalid preset or config file), 130 when interrupted (``EXIT_OK``,
``EXIT_FAILED``, ``EXIT_USAGE``, ``EXIT_INTERRUPTED`` in app/output.py). No
command ends in a traceback: an unexpected exception is one ``error:`` line and
exit status 1 (``NPST_ROBOT_DEBUG=1`` shows the traceback).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from npst_robot.app.output import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, fail, json_mode, quiet, set_json_mode, set_quiet

# Modules that add sub-commands, in the order --help lists them.
COMMAND_MODULES = [
    "npst_robot.app.cli.demos",
    "npst_robot.app.cli.styles",
    "npst_robot.app.cli.env",
    "npst_robot.app.cli.irl",
    "npst_robot.app.cli.train",
    "npst_robot.app.cli.evaluate",
    "npst_robot.app.cli.transfer",
    "npst_robot.app.cli.reproduce",
    "npst_robot.app.cli.sweep",
    "npst_robot.app.cli.strength",
    "npst_robot.app.cli.hil",
    "npst_robot.app.cli.mujoco",
    "npst_robot.app.cli.run",
    "npst_robot.app.cli.record",
    "npst_robot.app.cli.replay",
    "npst_robot.app.cli.tui",
]

class Parser(argparse.ArgumentParser):
    """argparse, but a usage error under ``--json`` also prints the JSON error document (exit status 2)."""

    def error(self, message):
        self.print_usage(sys.stderr)
        if json_mode():
            fail(f"{self.prog}: {message}", EXIT_USAGE, kind="usage")
        else:
            print(f"{self.prog}: error: {message}", file=sys.stderr)
        self.exit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="npst-robot",
        description=(
            "Neural Policy Style Transfer on TEO's right arm: record demonstrations, "
            "learn rewards (MaxEnt Deep IRL), train Q-networks, transfer a style, "
            "and run it on a simulated or real arm."
        ),
    )
    parser.add_argument("--quiet", action="store_true", dest="quiet_progress",
                        help="no progress bars or progress lines (also NPST_ROBOT_QUIET=1); results and errors "
                        "are still printed. Without a terminal, progress is one line per finished unit of work")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    set_json_mode("--json" in argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    set_quiet(args.quiet_progress or quiet())
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return fail("interrupted", EXIT_INTERRUPTED, kind="interrupted")
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one clear line, never a traceback
        if os.environ.get("NPST_ROBOT_DEBUG"):
            raise
        return fail(f"{type(exc).__name__}: {exc} (set NPST_ROBOT_DEBUG=1 to see the traceback)", EXIT_FAILED,
                    kind=type(exc).__name__)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
