"""Progress that fits where it goes: a bar on a terminal, one line per finished unit elsewhere, nothing
with --quiet."""

from __future__ import annotations

import pytest

from npst_robot.app import output
from npst_robot.app.cli.main import main


@pytest.fixture(autouse=True)
def _not_quiet():
    output.set_quiet(False)
    yield
    output.set_quiet(False)


def test_without_a_terminal_a_unit_of_work_is_one_line_with_its_figures(capsys):
    bar = output.progress(total=5, desc="irl grid/fall")
    assert isinstance(bar, output.LineProgress)  # pytest's stderr is not a terminal
    for _ in range(3):
        bar.update(1)
    bar.set_postfix(gap="0.012")
    bar.close()
    bar.close()  # once only
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("irl grid/fall: 3/5 in ") and err[0].endswith(" s (gap=0.012)")
    assert list(output.progress(range(4), desc="rows")) == [0, 1, 2, 3]  # iterating counts and closes
    assert capsys.readouterr().err.startswith("rows: 4/4 in ")


def test_disabled_or_quiet_progress_prints_nothing_but_failures_still_show(capsys):
    with output.progress(total=2, desc="silent", disable=True) as bar:
        bar.update(2)
    output.set_quiet(True)
    with output.progress(total=2, desc="quiet") as bar:
        bar.update(2)
    output.progress_line("start grid/irl/content")
    output.progress_line("done grid/irl/content (1/9, 0.4 s)")
    output.progress_line("FAILED grid/train/content-sqn (2/9): boom")
    assert capsys.readouterr().err.splitlines() == ["FAILED grid/train/content-sqn (2/9): boom"]


def test_the_command_line_quiet_flag_and_its_environment_variable(tmp_path, capsys, monkeypatch, tiny_preset):
    args = ["irl", "--scenario", "grid", "--behaviour", "fall", "--preset", str(tiny_preset)]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert "irl grid/fall: 4/4 in " in capsys.readouterr().err
    assert main(["--quiet", *args, "--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err
    assert "irl grid/fall:" not in err and "b" in err  # the result line (where the reward went) stays
    import os

    assert os.environ.get("NPST_ROBOT_QUIET") == "1"  # the workers a command starts inherit it
    output.set_quiet(False)  # clears it again, so monkeypatch restores "unset" after the test
    monkeypatch.setenv("NPST_ROBOT_QUIET", "1")
    assert main([*args, "--out", str(tmp_path / "c")]) == 0
    assert "irl grid/fall:" not in capsys.readouterr().err
