"""Where shipped files and user data are found: a checkout, NPST_ROBOT_HOME, an installed wheel."""

import json
import subprocess
import sys
import zipfile

import pytest

from npst_robot import paths


def test_a_checkout_reads_and_writes_beside_itself(monkeypatch):
    monkeypatch.delenv("NPST_ROBOT_HOME", raising=False)
    monkeypatch.delenv("NPST_ROBOT_DATA", raising=False)
    root = paths.source_checkout()
    assert root is not None and paths.project_root() == root and paths.root_origin() == "source checkout"
    assert paths.runs_dir("demos") == root / "runs" / "demos"
    assert paths.display_path(root / "runs" / "x") == "runs/x"


def test_an_installed_package_reads_package_data_and_writes_to_the_platform_data_folder(monkeypatch, tmp_path):
    monkeypatch.delenv("NPST_ROBOT_HOME", raising=False)
    monkeypatch.delenv("NPST_ROBOT_DATA", raising=False)
    monkeypatch.setattr(paths, "source_checkout", lambda: None)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert paths.project_root() == paths.PACKAGE_DIR / "_shipped" and paths.root_origin() == "installed package"
    assert paths.runs_dir() == tmp_path / "xdg" / "npst-robot" / "runs"
    assert not str(paths.runs_dir()).startswith(str(paths.PACKAGE_DIR))
    monkeypatch.setenv("NPST_ROBOT_DATA", str(tmp_path / "mine"))
    assert paths.runs_dir("demos") == tmp_path / "mine" / "runs" / "demos"
    assert paths.user_data_origin() == "NPST_ROBOT_DATA"


def test_env_paths_json(monkeypatch, tmp_path, capsys):
    from npst_robot.app.cli.main import main

    monkeypatch.setenv("NPST_ROBOT_HOME", str(tmp_path))
    assert main(["env", "paths", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["shipped"]["chosen_by"] == "NPST_ROBOT_HOME" and doc["shipped"]["config"] == str(tmp_path / "config")
    assert doc["user"]["runs"] == str(tmp_path / "runs")


@pytest.mark.slow
def test_the_wheel_carries_the_shipped_files_the_stylesheets_and_the_license(tmp_path):
    """What `pip install .` installs (scripts/check_wheel.sh, run by CI, installs it into a fresh venv)."""
    root = paths.source_checkout()
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w",
                    str(tmp_path), str(root)], check=True, capture_output=True, timeout=300)
    (wheel,) = tmp_path.glob("npst_robot-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {n for n in names if n.startswith("npst_robot/_shipped/")}
    for folder in ("config", "data/demos", "models"):
        want = {f"npst_robot/_shipped/{p.relative_to(root).as_posix()}" for p in (root / folder).rglob("*")
                if p.is_file() and "__pycache__" not in p.parts and not p.name.startswith(".")}
        assert want and want <= shipped, f"{folder}: missing {sorted(want - shipped)[:5]}"
    tcss = {p.name for p in (root / "npst_robot" / "app" / "tui").glob("*.tcss")}
    assert {f"npst_robot/app/tui/{n}" for n in tcss} <= names
    assert any(n.endswith("dist-info/licenses/LICENSE") for n in names)
