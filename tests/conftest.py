"""Test-wide settings: one torch thread (2-core machines), deterministic numpy."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

os.environ.setdefault("OMP_NUM_THREADS", "1")
# The tests' core claims (policies/compute.claim_cores) stay apart from the machine's other
# commands, and are shared by the workers of one parallel run (pytest-xdist): a training
# that one worker starts sees the cores that the other workers' trainings hold.
if "NPST_ROBOT_CORE_LOCKS" not in os.environ:
    _run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if _run:
        _locks = os.path.join(tempfile.gettempdir(), f"npst-robot-test-cores-{_run}")
        os.makedirs(_locks, exist_ok=True)
    else:
        # Made here, so removed here: the workers of a parallel run inherit this folder
        # from the controller, which exits after them.
        _locks = tempfile.mkdtemp(prefix="npst-robot-test-cores-")
        atexit.register(shutil.rmtree, _locks, ignore_errors=True)
    os.environ["NPST_ROBOT_CORE_LOCKS"] = _locks

try:  # torch is a dependency, but keep collection working without it
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass


import pytest  # noqa: E402 - after the environment settings above


@pytest.fixture(autouse=True)
def _strength_cache_outside_the_project(tmp_path_factory, monkeypatch):
    """The strength rule's stored choices (policies/strength.py) go to a temp folder in tests, not the
    project's runs/strength/; the shipped choices beside models/ are still read."""
    import npst_robot.policies.strength as strength

    user = tmp_path_factory.getbasetemp() / "strength-cache"
    real = strength.cache_folders
    monkeypatch.setattr(strength, "cache_folders", lambda scenario: [real(scenario)[0], user])


@pytest.fixture(autouse=True)
def _trash_and_datasets_outside_the_project(tmp_path_factory, monkeypatch):
    """Trashed demos (envs/demo_tools.py) and Minari datasets go to temp folders in tests, never to the
    project's runs/trash/ or the user's ~/.minari/."""
    import npst_robot.envs.demo_tools as demo_tools

    base = tmp_path_factory.mktemp("user-data")
    monkeypatch.setattr(demo_tools, "trash_root", lambda: base / "trash")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(base / "minari"))
