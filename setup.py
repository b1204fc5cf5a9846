"""Build step of the wheel: the shipped config, demonstrations and models become package data.

Everything else is in pyproject.toml. In the repository these folders live at the top
(``config/``, ``data/demos/``, ``models/``, where the docs point); a built wheel carries a
copy under ``npst_robot/_shipped/``, which ``npst_robot/paths.py`` finds when the package
is installed rather than run from a checkout. Editable installs read the checkout itself.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
SHIPPED = ("config", "data/demos", "data/styles", "models")


class BuildWithShippedData(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the checkout's own folders
        target = Path(self.build_lib) / "npst_robot" / "_shipped"
        for rel in SHIPPED:
            src = ROOT / rel
            if not src.is_dir():
                raise SystemExit(f"setup.py: {src} is missing; build from a full checkout or sdist")
            shutil.copytree(src, target / rel, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc", ".*"))


setup(cmdclass={"build_py": BuildWithShippedData})
