"""``npst-robot tui``: the terminal UI (Textual is imported only inside the handler)."""

from __future__ import annotations

from pathlib import Path

from npst_robot.app.cli.options import add_command
from npst_robot.app.output import EXIT_OK


def register(sub) -> None:
    p = add_command(sub, "tui", cmd_tui, help="terminal UI: record demos, train, run a style live (e-stop), results")
    p.add_argument("--demo-root", type=Path, help="demo folder root for the Record screen (default runs/demos, your recordings; "
                        "the shipped data/demos only when named)")
    p.add_argument("--screen", choices=["record", "train", "run", "results"], default="record",
                   help="screen to open first (default record)")


def cmd_tui(args) -> int:
    """Open the terminal UI. Screens (keys 1-4): Record (play the scenario with the arrow keys on the
    bare env or the embodied env on any arm; save, discard or replay each episode), Train (IRL and
    Q-learning with progress and a live curve; cancellable; which model file is used), Run (NPST
    live: canvas, arm joints, Q-values of C vs G, losses; p pauses), Results (evaluation tables,
    runs, replay). On every screen: e is the e-stop of every enabled arm, ? lists the keys, Ctrl+P
    opens the command palette, q quits (asking first while a job runs; an unfinished episode is
    saved marked interrupted).
    """
    from npst_robot.app.tui.app import NpstApp

    NpstApp(demo_root=args.demo_root, first_screen=args.screen).run()
    return EXIT_OK
