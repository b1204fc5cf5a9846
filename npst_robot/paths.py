"""Where the project's files live: the shipped ones (read) and the user's (written).

*Shipped* (``config/``, ``data/demos/``, ``models/``): found, in this order,

1. under ``$NPST_ROBOT_HOME`` when it is set (a copy of the repository's data, e.g. a
   test's fresh home);
2. in the source checkout the package runs from (an editable install, the README's
   commands): the folder above ``npst_robot/`` when it holds ``pyproject.toml`` and
   ``config/``;
3. as package data of an installed wheel: ``npst_robot/_shipped/`` (copied there by
   ``setup.py``'s build step), read with :mod:`importlib.resources`.

*User data* (``runs/``: trained nets and rewards, run folders, recordings in
``runs/demos/``, the trash, stored strength choices): ``$NPST_ROBOT_DATA`` when set;
else the home or checkout of 1 and 2 (``<checkout>/runs/``, as the docs show it); else,
for an installed wheel, the platform data folder ``$XDG_DATA_HOME/npst-robot`` (default
``~/.local/share/npst-robot``), never inside site-packages. ``npst-robot env paths``
prints every location and why it was chosen. Nothing writes into the shipped files
unless the user names them.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
SHIPPED_PACKAGE_FOLDER = "_shipped"
"""The package-data folder of an installed wheel that holds config/, data/demos/ and models/."""


def source_checkout() -> Path | None:
    """The source checkout the package runs from (editable install), or None for an installed wheel."""
    root = PACKAGE_DIR.parent
    return root if (root / "pyproject.toml").is_file() and (root / "config").is_dir() else None


def _installed_data() -> Path:
    return Path(str(resources.files("npst_robot") / SHIPPED_PACKAGE_FOLDER))


def project_root() -> Path:
    """The folder holding the shipped ``config/``, ``data/demos/`` and ``models/`` (see the module doc)."""
    env = os.environ.get("NPST_ROBOT_HOME")
    if env:
        return Path(env).expanduser().resolve()
    return source_checkout() or _installed_data()


def root_origin() -> str:
    """How :func:`project_root` was chosen: ``NPST_ROBOT_HOME``, ``source checkout`` or ``installed package``."""
    if os.environ.get("NPST_ROBOT_HOME"):
        return "NPST_ROBOT_HOME"
    return "source checkout" if source_checkout() else "installed package"


def user_data_home() -> Path:
    """The folder that holds ``runs/`` (see the module doc)."""
    env = os.environ.get("NPST_ROBOT_DATA")
    if env:
        return Path(env).expanduser().resolve()
    if os.environ.get("NPST_ROBOT_HOME") or source_checkout():
        return project_root()
    xdg = os.environ.get("XDG_DATA_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".local" / "share") / "npst-robot"


def user_data_origin() -> str:
    if os.environ.get("NPST_ROBOT_DATA"):
        return "NPST_ROBOT_DATA"
    if os.environ.get("NPST_ROBOT_HOME") or source_checkout():
        return f"beside the shipped files ({root_origin()})"
    return "platform data folder (XDG_DATA_HOME, default ~/.local/share)"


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
    """``runs/<parts...>`` under the user data home: where commands write by default."""
    return user_data_home().joinpath("runs", *parts)


def display_path(path) -> str:
    """``path`` relative to the shipped root or the user data home when it lies inside one, else as given."""
    p = Path(path)
    for base in (project_root(), user_data_home()):
        for here, there in ((p.absolute(), base.absolute()), (p.resolve(), base.resolve())):
            try:  # as written first, so a file reached through a linked folder keeps the link's name
                return str(here.relative_to(there))
            except ValueError:
                continue
    return str(p)
