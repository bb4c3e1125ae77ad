"""Settings (clonemotion.config) and the commented config.toml at the repository root."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from clonemotion.config import SETTINGS, load_config, parse_config
from clonemotion.errors import ConfigError

ROOT_CONFIG = Path(__file__).resolve().parents[1] / "config.toml"


def test_root_config_lists_every_setting_with_its_default():
    document = tomllib.loads(ROOT_CONFIG.read_text())
    listed = {f"{section}.{key}": value for section, table in document.items()
              for key, value in table.items()}
    assert listed == {s.name: s.default for s in SETTINGS}


def test_root_config_explains_every_setting_in_a_comment():
    lines = ROOT_CONFIG.read_text().splitlines()
    for setting in SETTINGS:
        at = next(i for i, line in enumerate(lines) if line.startswith(f"{setting.key} ="))
        assert lines[at - 1].startswith("#"), f"{setting.name} has no comment above it"


def test_defaults_hold_without_a_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("CLONEMOTION_CONFIG", raising=False)
    config = load_config()
    assert config.source is None
    assert config["motion.game_fps"] == 60


def test_environment_names_the_file(tmp_path, monkeypatch):
    path = tmp_path / "cabinet.toml"
    path.write_text("[motion]\ngame_fps = 30\n")
    monkeypatch.setenv("CLONEMOTION_CONFIG", str(path))
    assert load_config()["motion.game_fps"] == 30


@pytest.mark.parametrize("text, phrase", [
    ("[motoin]\nunit = 'cm'\n", "did you mean 'motion'"),
    ("[motion]\ngamefps = 30\n", "did you mean 'game_fps'"),
    ("[motion]\ngame_fps = 'fast'\n", "must be int"),
    ("[motion]\ngame_fps = true\n", "must be int"),
    ("[motion]\ngame_fps = 1000\n", "between 10 and 240"),
    ("[motion]\nunit = 'furlong'\n", "must be one of"),
    ("motion = 3\n", "must be a [section]"),
    ("[motion\n", "not valid TOML"),
])
def test_bad_settings_name_the_file_and_the_key(text, phrase):
    with pytest.raises(ConfigError) as caught:
        parse_config(text, "cabinet.toml")
    assert str(caught.value).startswith("cabinet.toml: ")
    assert phrase in str(caught.value)


def test_missing_named_file_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="no such settings file"):
        load_config(tmp_path / "absent.toml")


def test_usable_settings_keep_what_is_right_and_say_what_is_wrong(tmp_path):
    from clonemotion.config import usable_config

    settings = tmp_path / "cabinet.toml"
    settings.write_text('[songs]\nfolder = "library"\n[motion]\ngame_fps = "fast"\n')
    config, problems = usable_config(settings)
    assert config.path("songs.folder") == tmp_path / "library"  # from the file's folder
    assert config["motion.game_fps"] == 60 and len(problems) == 1
    assert "motion.game_fps" in problems[0]
    settings.write_text("[songs\n")
    config, problems = usable_config(settings)
    assert config.path("songs.folder") == tmp_path / "songs" and "not valid TOML" in problems[0]
    assert usable_config(tmp_path / "none.toml")[1][0].endswith("$CLONEMOTION_CONFIG")
