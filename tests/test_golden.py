"""The golden plays (``tests/golden/``, made by ``python -m tests.make_golden``) replay to exactly
the results they were made with. A change that alters a result must remake them on purpose and
say why in its commit."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from clonemotion.cli import main
from clonemotion.game import Session, prepare_chart
from clonemotion.game.playlog import read_play, replay_frames
from clonemotion.songs import load_song
from tests.evaluate_players import SONGS
from tests.make_golden import GOLDEN, PLAYS, expected

FOLDERS = sorted(path for path in GOLDEN.iterdir() if (path / "play.toml").is_file())


def test_every_golden_play_is_there():
    assert [path.name for path in FOLDERS] == sorted(name for name, *_ in PLAYS)


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda path: path.name)
def test_a_golden_play_replays_to_its_result(folder: Path):
    play = read_play(folder)
    song = load_song(SONGS / play.setup.song_id, check_media=False)
    session = Session(prepare_chart(song, play.setup.calibration), settings=play.setup.settings,
                      start_s=play.setup.start_s, end_s=play.setup.end_s)
    result = replay_frames(session, play.frames).finish()
    assert expected(result, song.id, session.frames) == json.loads(
        (folder / "expected.json").read_text())


def test_the_replay_command_agrees_with_a_golden_play(tmp_path, capsys):
    folder = FOLDERS[0]
    assert main(["replay", "--play", str(folder), "--folder", str(SONGS), "--json",
                 str(tmp_path / "r.json")]) == 0
    assert "the same result as the play showed" in capsys.readouterr().out
    got = json.loads((tmp_path / "r.json").read_text())
    want = json.loads((folder / "expected.json").read_text())
    for key in ("score", "moment_score", "grade", "flashes", "advice", "frames"):
        assert got[key] == want[key], key
