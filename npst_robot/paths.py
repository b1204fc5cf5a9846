"""Where the project's shipped artefacts live.

The repository root holds ``config/``, ``data/demos/`` and ``models/``. With an
editable install (the README's commands) they are found next to the package;
``NPST_ROBOT_HOME`` points elsewhere (a copy of the repository's data).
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


def models_dir() -> Path:
    return project_root() / "models"
