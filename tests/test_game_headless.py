"""`clonemotion play --headless`: the whole cabinet on a simulated clock, driven by a script —
the shipped evening (coins, three songs, a high score, a practice, a second player, an operator
change to the song list) runs to its end and leaves its traces where an operator finds them."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from clonemotion.cli import main
from clonemotion.errors import ConfigError
from clonemotion.game.headless import load_script
from clonemotion.game.store import Store
from clonemotion.songs import SongList

ROOT = Path(__file__).resolve().parents[1]
EVENING = ROOT / "examples" / "evening.toml"


@pytest.fixture(scope="module")
def evening(tmp_path_factory):
    venue = tmp_path_factory.mktemp("venue")
    shutil.copytree(ROOT / "songs", venue / "songs",
                    ignore=shutil.ignore_patterns(".cache"))
    config = venue / "config.toml"
    config.write_text('[songs]\nfolder = "songs"\n[plays]\nfolder = "plays"\n')
    return venue, config


@pytest.fixture(scope="module")
def evening_output(evening):
    import contextlib
    import io

    venue, config = evening
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["--config", str(config), "play", "--headless", "--script",
                     str(EVENING)]) == 0
    return out.getvalue()


def test_the_evening_plays_its_songs_and_ends_back_in_the_attract_loop(evening_output):
    lines = evening_output.splitlines()
    results = [line for line in lines if "--finished--> results" in line]
    assert len(results) == 4
    assert [song in results[k] for k, song in enumerate(
        ("first-steps", "neon-shuffle", "thunder-stomp", "thunder-stomp"))] == [True] * 4
    assert any("[high score by ACE]" in line for line in lines)
    assert any("practice_offer --practice--> practice" in line for line in lines)
    assert any("game_over --done--> attract" in line for line in lines)
    screens = [line for line in lines if "-->" in line]
    assert "operator --leave--> attract" in screens[-1]
    summary = [line for line in lines if line.startswith("in the database ")]
    assert summary[0].endswith(": coins 4, plays 6; credits now: CREDITS 0  0/2")
    # Thunder Stomp was played, then taken off the wheel: its best is still shown.
    assert any(line.startswith("  best thunder-stomp: ") for line in lines)


def test_the_evening_leaves_its_records_behind(evening, evening_output):
    venue, _ = evening
    assert SongList.load(venue / "songs").ids(enabled_only=True) == ["first-steps",
                                                                     "neon-shuffle"]
    with Store(venue / "cabinet.sqlite") as store:
        assert store.integrity_check() == []
        assert store.coins_total() == 4
        assert store.high_scores("first-steps")[0].name == "ACE"
        assert sum(song.plays for song in store.plays_per_song()) == 6
    plays = sorted((venue / "plays").iterdir())
    assert len(plays) == 6
    assert main(["--config", str(venue / "config.toml"), "replay", "--play",
                 str(plays[0])]) == 0


def test_a_script_with_a_mistake_names_the_file_and_the_press(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[press]]\nt_s = 3\naction = "kick"\n')
    with pytest.raises(ConfigError, match=r"bad.toml: press 1 needs an action \(coin, start"):
        load_script(bad)
    bad.write_text('[[press]]\non = "select"\nt_s = 3\naction = "start"\n')
    with pytest.raises(ConfigError, match="either t_s"):
        load_script(bad)
    bad.write_text('[[players]]\nstature_m = 4.0\n')
    with pytest.raises(ConfigError, match="not a person's"):
        load_script(bad)
    bad.write_text("tempo = 3\n")
    with pytest.raises(ConfigError, match="unknown keys tempo"):
        load_script(bad)
    bad.write_text('[[press]]\non = "selct"\naction = "start"\n')
    with pytest.raises(ConfigError, match="'selct', which the cabinet does not have"):
        load_script(bad)
    bad.write_text('[[screenshot]]\non = "play"\n')
    with pytest.raises(ConfigError, match="screenshot 1 needs a file"):
        load_script(bad)
    bad.write_text('[[screenshot]]\nfile = "a.png"\non = "ply"\n')
    with pytest.raises(ConfigError, match="screenshot 1 waits for the screen 'ply'"):
        load_script(bad)
    bad.write_text('[[screenshot]]\nfile = "a.png"\non = "play"\nafter_s = 2\n')
    shot, = load_script(bad).shots
    assert shot.path == tmp_path / "a.png" and (shot.on, shot.after_s) == ("play", 2.0)


def test_presses_the_cabinet_never_got_to_are_reported(evening, tmp_path, capsys):
    venue, config = evening
    script = tmp_path / "astray.toml"
    script.write_text('end_s = 30\n[[press]]\non = "results"\naction = "start"\n')
    assert main(["--config", str(config), "play", "--headless", "--script", str(script)]) == 1
    assert "1 presses never done: the first is start (0 s into results)" in \
        capsys.readouterr().out


def test_a_script_setting_that_is_not_one_names_the_script(evening, tmp_path, capsys):
    venue, config = evening
    script = tmp_path / "odd.toml"
    script.write_text('[settings.cabinet]\ncoin_mode = "barter"\n')
    assert main(["--config", str(config), "play", "--headless", "--script", str(script)]) == 1
    assert "odd.toml [settings]: cabinet.coin_mode" in capsys.readouterr().err


def test_play_where_no_opengl_window_opens_says_what_to_do(capsys):
    """The tests' video driver (SDL's dummy) has no OpenGL: the window cannot open."""
    assert main(["play"]) == 1
    error = capsys.readouterr().err
    assert "cannot open a 1280x720 OpenGL window" in error and "--headless" in error


def test_a_cabinet_whose_songs_all_fail_says_so_and_takes_no_game(tmp_path, capsys):
    venue = tmp_path / "venue"
    shutil.copytree(ROOT / "songs", venue / "songs", ignore=shutil.ignore_patterns(".cache"))
    for song in SongList.load(venue / "songs").ids():
        (venue / "songs" / song / "motion.bvh").write_text("HIERARCHY\nROOT Hips\n{")
    config = venue / "config.toml"
    config.write_text('[songs]\nfolder = "songs"\n[plays]\nfolder = "plays"\n'
                      '[cabinet]\ncoin_mode = "pay"\n')
    script = tmp_path / "coin.toml"
    script.write_text('end_s = 20\n[[press]]\nt_s = 1\naction = "coin"\n'
                      '[[press]]\nt_s = 2\naction = "start"\n')
    main(["--config", str(config), "play", "--headless", "--script", str(script)])
    captured = capsys.readouterr()
    assert "clonemotion: first-steps is not offered: " in captured.err
    assert "no song can be played" in captured.err
    assert "coins 1, plays 0; credits now: CREDIT 1" in captured.out  # the coin is kept


def test_a_headless_run_says_it_takes_no_screenshots(evening, tmp_path, capsys):
    venue, config = evening
    script = tmp_path / "shots.toml"
    script.write_text('end_s = 5\n[[screenshot]]\nt_s = 1\nfile = "a.png"\n')
    main(["--config", str(config), "play", "--headless", "--script", str(script)])
    assert "1 [[screenshot]] entries are not taken" in capsys.readouterr().err
    assert not (tmp_path / "a.png").exists()
