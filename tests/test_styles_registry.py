"""The style registry (npst_robot.styles): names, entries, and remove / restore that lose nothing."""

import pytest

from npst_robot import styles, vocab
from npst_robot.styles import StyleError


@pytest.fixture()
def home(tmp_path, monkeypatch):
    monkeypatch.setenv("NPST_ROBOT_DATA", str(tmp_path))
    return tmp_path


def test_the_shipped_styles_are_data_and_the_paper_s_come_first(home):
    entries = styles.registered()
    assert [e.name for e in entries][:2] == list(vocab.STYLES)
    nervous = styles.get("nervous")
    assert nervous.origin == "shipped" and nervous.latent == "paper" and nervous.metric("grid") == "nervous_moves"
    assert styles.get("fall").metric("catch") == "neg_mean_paddle"
    assert all(e.origin == "shipped" for e in entries)


@pytest.mark.parametrize("name", ["Sway", "1abc", "content", "a-b", "a.b", "a/b", "", "x" * 33, "nervous"])
def test_bad_or_taken_names_are_refused_with_the_rule(home, name):
    with pytest.raises(StyleError) as err:
        styles.create(name, ["grid"])
    text = str(err.value)
    assert ("[a-z][a-z0-9_]{0,31}" in text) or ("already exists" in text)
    assert not (home / "runs" / "styles").exists() or not any((home / "runs" / "styles").iterdir())


def test_a_new_style_is_registered_checked_and_listed(home):
    entry = styles.create("sway", ["grid"], "drifts side to side")
    assert (home / "runs" / "styles" / "sway" / "style.toml").is_file()
    assert styles.names()[:2] == ("nervous", "fall") and styles.names()[-1] == "sway"
    assert "sway" not in styles.behaviour_names("catch") and styles.behaviour_names("catch")[0] == "content"
    assert styles.check_style("sway") == "sway" and entry.metric("grid") == styles.SCORE
    with pytest.raises(StyleError, match="is for grid, not catch"):
        styles.get("sway", "catch")
    with pytest.raises(ValueError, match="styles new wobbly"):
        styles.check_behaviour("wobbly")


def test_a_broken_style_file_is_named_with_its_field(home):
    folder = home / "runs" / "styles" / "odd"
    folder.mkdir(parents=True)
    (folder / "style.toml").write_text('name = "odd"\nscenarios = ["grid", "chess"]\n')
    with pytest.raises(StyleError, match=r"odd/style.toml: field 'scenarios'"):
        styles.registered()
    (folder / "style.toml").write_text('name = "other"\nscenarios = ["grid"]\n')
    with pytest.raises(StyleError, match="differs from its folder"):
        styles.registered()


def test_remove_moves_the_style_and_its_demos_to_the_trash_and_restore_brings_them_back(home):
    styles.create("sway", ["grid"])
    demos = home / "runs" / "demos" / "grid" / "sway"
    demos.mkdir(parents=True)
    (demos / "episode_000.json").write_text("{}")
    trash = styles.remove("sway")
    assert "sway" not in styles.names() and not demos.exists()
    assert (trash / "demos" / "grid" / "sway" / "episode_000.json").read_text() == "{}"
    with pytest.raises(StyleError, match="shipped style"):
        styles.remove("nervous")
    with pytest.raises(StyleError, match="unknown style 'gone'"):
        styles.remove("gone")
    styles.restore("sway")
    assert "sway" in styles.names() and (demos / "episode_000.json").read_text() == "{}"
    assert not trash.exists()
    with pytest.raises(StyleError, match="no removed style"):
        styles.restore("sway")
