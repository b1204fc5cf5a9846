"""``npst-robot tui``: the terminal UI (Textual is imported only inside the handler)."""

from __future__ import annotations

from pathlib import Path

from npst_robot.app.cli.options import add_command
from npst_robot.app.output import EXIT_FAILED, EXIT_OK, info, usage


def register(sub) -> None:
    p = add_command(sub, "tui", cmd_tui, help="terminal UI: record demos, train, run a style live (e-stop), results")
    p.add_argument("--demo-root", type=Path, help="demo folder root for the Record screen (default runs/demos, your recordings; "
                        "the shipped data/demos only when named)")
    p.add_argument("--screen", choices=["record", "train", "run", "results", "episodes"], default="record",
                   help="screen to open first (default record)")


def cmd_tui(args) -> int:
    """Open the terminal UI. Screens (keys 1-5): Record (play the scenario with the arrow keys on the
    bare env or the embodied env on any arm; save, discard or replay each episode; trash or record
    again the last saved one), Train (IRL and
    Q-learning with progress and a live curve; cancellable; which model file is used), Run (NPST
    live: canvas, arm joints, Q-values of C vs G, losses; p pauses), Results (evaluation tables,
    runs, replay), Episodes (browse a demo set: replay an episode step by step, move one to the
    trash, restore it). On every screen: e is the e-stop of every enabled arm, ? lists the keys, Ctrl+P
    opens the command palette, q quits (asking first while a job runs; an unfinished episode is
    saved marked interrupted).
    """
    import sys

    from npst_robot.io import check_output_dir

    if not (sys.stdin.isatty() and sys.stdout.isatty()):
        return usage("the terminal UI needs a terminal: stdin and stdout must be a TTY (run it in a terminal, "
                     "not from a pipe or a script; `npst-robot record` records from piped keys)")
    if args.demo_root is not None:
        try:  # a file, or a folder that cannot be written, is refused now, not at the first save
            check_output_dir(args.demo_root, what="--demo-root")
        except OSError as exc:
            return usage(exc)
    from npst_robot.app.tui.app import NpstApp

    app = NpstApp(demo_root=args.demo_root, first_screen=args.screen)
    app.run()
    for note in app.exit_notes:
        info(note)
    return EXIT_FAILED if app.exit_notes else EXIT_OK
