"""course_data_dir: the caller's folder, else WARPANIM_CSE169_DATA, else an error; never ../shared."""

import pytest

from warpanim.errors import ConfigError
from warpanim.io.course_data import course_data_dir


def _course_folder(path):
    path.mkdir()
    (path / "wasp.skel").write_text("balljoint root { }\n")
    return path


def test_explicit_folder_wins_over_the_environment(tmp_path, monkeypatch):
    mine, env = _course_folder(tmp_path / "mine"), _course_folder(tmp_path / "env")
    monkeypatch.setenv("WARPANIM_CSE169_DATA", str(env))
    assert course_data_dir(str(mine)) == mine
    assert course_data_dir() == env
    assert course_data_dir(str(tmp_path / "empty")) == env  # a folder without the files falls through


def test_without_folder_or_variable_the_error_says_how_to_point_at_it_and_never_looks_beside_the_package(monkeypatch):
    # ../shared/data/cse169 beside the team's checkout holds the files, but only tests and scripts may look there.
    monkeypatch.delenv("WARPANIM_CSE169_DATA", raising=False)
    with pytest.raises(ConfigError, match="pass --set data_dir=FOLDER or set WARPANIM_CSE169_DATA"):
        course_data_dir()


def test_the_error_names_the_folders_that_were_tried(tmp_path, monkeypatch):
    monkeypatch.setenv("WARPANIM_CSE169_DATA", str(tmp_path / "env"))
    with pytest.raises(ConfigError) as exc:
        course_data_dir(str(tmp_path / "mine"))
    msg = str(exc.value)
    assert f"data_dir={tmp_path / 'mine'} has no wasp.skel" in msg
    assert f"WARPANIM_CSE169_DATA={tmp_path / 'env'} has no wasp.skel" in msg
