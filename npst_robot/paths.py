"""Where the project's shipped artefacts live.

The repository root holds ``config/``, ``data/demos/`` and ``models/``. With an
editable install (the README's commands) they are found next to the package;
``NPST_ROBOT_HOME`` points elsewhere (a copy of the repository's data).

What the user makes goes under ``runs/`` (the user's data home): trained nets and
rewards (``runs/train/``, ``runs/irl/``), run folders, and recorded demonstrations
(``runs/demos/<scenario>/<behaviour>/``, :func:`user_demos_dir`). Nothing writes into
the shipped ``data/demos/`` or ``models/`` unless the user names them.
"""

from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path:
    env = os.environ.get("NPST_ROBOT_HOME")
    if env:
        return Path(env).expanduser().resolve()
    return Path(__file__).resolve().parent.parent


def config_dir() -> Path:
    return project_root() / "config"


def demos_dir() -> Path:
    return project_root() / "data" / "demos"


def user_demos_dir() -> Path:
    """``runs/demos/``: where recordings go by default (the shipped ``data/demos/`` only when named)."""
    return runs_dir("demos")


def models_dir() -> Path:
    return project_root() / "models"


def runs_dir(*parts: str) -> Path:
    """``runs/<parts...>`` under the project root: where commands write by default."""
    return project_root().joinpath("runs", *parts)


def display_path(path) -> str:
    """``path`` relative to the project root when it lies inside it, else as given."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(project_root()))
    except ValueError:
        return str(p)
