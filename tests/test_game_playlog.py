"""Every play is recorded, and replaying the recording gives the play's result, field by field;
a damaged or outdated recording is refused saying why."""

from __future__ import annotations

import functools
import json
import re
import shutil
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from clonemotion.body import calibration_of_body
from clonemotion.cli import main
from clonemotion.errors import ConfigError, MarkerFileError, SongError
from clonemotion.evaluate import EvaluationSettings
from clonemotion.game import PlaySetup, Session, prepare_chart
from clonemotion.game.playlog import list_plays, read_play, replay_frames, write_play
from clonemotion.kinematics import Body
from clonemotion.tracking.frame import MarkerFrame
from tests.evaluate_players import SONGS, STATURE_M, setup, take

WHEN = datetime(2026, 12, 16, 21, 30, 5)


@functools.cache
def chart_for(song_id: str, calibration):
    return prepare_chart(setup(song_id).song, calibration)


def live_play(song_id="first-steps", **options):
    """A play as the cabinet makes one: frames fed one at a time, with gaps and a late frame."""
    s = setup(song_id)
    calibration = calibration_of_body(Body.from_stature(STATURE_M))
    play_setup = PlaySetup(s.song.id, calibration, EvaluationSettings(), offset_ms=-20.0,
                           **options)
    session = Session(chart_for(song_id, play_setup.calibration), settings=play_setup.settings,
                      start_s=play_setup.start_s, end_s=play_setup.end_s)
    t_s, markers, visible = take(s, delay_s=0.1, noise_m=0.006, dropout=0.1,
                                 amplitude={"right_hand": 0.6}, seed=7)
    for k, (t, m, v) in enumerate(zip(t_s, markers, visible)):
        session.feed(MarkerFrame(t, m, v))
        if k == 500:
            session.feed(MarkerFrame(t - 0.5, m, v))  # a frame from the past: left out
    return s, play_setup, session


def assert_same_result(one, other):
    assert (one.score, one.moment_score, one.grade) == (other.score, other.moment_score,
                                                        other.grade)
    assert one.limbs == other.limbs
    assert one.advice == other.advice
    assert len(one.flashes) == len(other.flashes)
    for a, b in zip(one.flashes, other.flashes):
        assert (a.t_s, a.joint, a.tier, a.text, a.offset_s, a.label) == \
            (b.t_s, b.joint, b.tier, b.text, b.offset_s, b.label)
        assert np.array_equal(a.error_m, b.error_m, equal_nan=True)
        assert a.distance == b.distance or (np.isnan(a.distance) and np.isnan(b.distance))
    for name in ("t_s", "reference", "player", "aligned", "fitted", "seen", "warp_s"):
        assert np.array_equal(getattr(one.curves, name), getattr(other.curves, name),
                              equal_nan=True), name


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    s, play_setup, session = live_play()
    folder = write_play(tmp_path_factory.mktemp("plays"), s.song, play_setup, session, WHEN)
    return s, play_setup, session, folder


def test_a_play_is_a_folder_of_c3d_body_and_settings(recorded):
    _, _, session, folder = recorded
    assert folder.name == "20261216-213005-first-steps"
    assert sorted(p.name for p in folder.iterdir()) == ["body.toml", "markers.c3d", "play.toml"]
    assert not list(folder.parent.glob(".*partial"))
    text = (folder / "play.toml").read_text()
    assert "song = \"first-steps\"" in text and "offset_ms = -20.0" in text


def test_replaying_a_recorded_play_gives_the_identical_result(recorded):
    s, play_setup, session, folder = recorded
    play = read_play(folder)
    assert play.setup == play_setup
    # The replay makes its chart from what the recording holds, as `replay --play` does.
    replayed = Session(prepare_chart(s.song, play.setup.calibration),
                       settings=play.setup.settings)
    replay_frames(replayed, play.frames)
    assert_same_result(session.finish(), replayed.finish())
    assert play.shown["score"] == round(session.finish().score, 3)


def test_a_practice_play_keeps_its_range(tmp_path):
    s, play_setup, session = live_play(start_s=20.0, end_s=35.0, speed=0.5)
    play = read_play(write_play(tmp_path, s.song, play_setup, session, WHEN))
    assert (play.setup.start_s, play.setup.end_s, play.setup.speed) == (20.0, 35.0, 0.5)
    replayed = replay_frames(Session(chart_for(s.song.id, play.setup.calibration),
                                     start_s=20.0, end_s=35.0), play.frames)
    assert_same_result(session.finish(), replayed.finish())


def test_two_plays_in_one_second_get_two_folders(tmp_path):
    s, play_setup, session = live_play()
    first = write_play(tmp_path, s.song, play_setup, session, WHEN)
    second = write_play(tmp_path, s.song, play_setup, session, WHEN)
    assert first != second and second.name.endswith("-2")
    later = [write_play(tmp_path, s.song, play_setup, session, WHEN) for _ in range(9)]
    assert later[-1].name.endswith("-11")
    assert [path for path, _ in list_plays(tmp_path)] == [first, second, *later]  # in order


def test_the_replay_command_checks_the_play_and_writes_the_same_json_twice(recorded, tmp_path,
                                                                            capsys):
    *_, folder = recorded
    assert main(["replay", "--play", str(folder), "--folder", str(SONGS), "--json",
                 str(tmp_path / "a.json")]) == 0
    assert "the same result as the play showed" in capsys.readouterr().out
    # A second process: the same bytes but for the time it took.
    subprocess.run([sys.executable, "-m", "clonemotion", "replay", "--play", str(folder),
                    "--folder", str(SONGS), "--json", str(tmp_path / "b.json")], check=True,
                   capture_output=True)
    texts = [re.sub(r'"elapsed_s": [0-9.]+', "", (tmp_path / name).read_text())
             for name in ("a.json", "b.json")]
    assert texts[0] == texts[1]
    document = json.loads((tmp_path / "a.json").read_text())
    assert document["song"] == "first-steps" and len(document["flashes"]) > 50


def test_a_play_of_a_changed_song_is_refused(recorded, tmp_path):
    *_, folder = recorded
    songs = tmp_path / "songs"
    shutil.copytree(SONGS / "first-steps", songs / "first-steps")
    with open(songs / "first-steps" / "song.toml", "a") as stream:
        stream.write("\n# an edit\n")
    with pytest.raises(SongError, match="changed since the play"):
        main_raising(["replay", "--play", str(folder), "--folder", str(songs)])


def main_raising(argv):
    """Run a command through its handler so that its error is raised, not printed."""
    from clonemotion.cli import build_parser
    from clonemotion.config import load_config

    args = build_parser().parse_args(argv)
    args.settings = load_config(None)
    return args.handler(args)


@pytest.mark.parametrize("damage, error, phrase", [
    (lambda f: (f / "play.toml").write_text("format = 1\nsong = 3\n"), ConfigError, "missing"),
    (lambda f: (f / "play.toml").write_text("format = 9\n"), ConfigError, "format 9"),
    (lambda f: (f / "play.toml").unlink(), ConfigError, "not a recorded play"),
    (lambda f: (f / "play.toml").write_text((f / "play.toml").read_text().replace(
        "judge_window_s = 0.2", "judge_window_s = -1.0")), ConfigError,
     r"play\.toml: evaluation\.judge_window_s"),
    (lambda f: (f / "markers.c3d").write_bytes(b"\0" * 300), MarkerFileError, "markers.c3d"),
    (lambda f: (f / "play.toml").write_text(re.sub(r"(?m)^frames = .*$", 'frames = "many"',
                                                   (f / "play.toml").read_text())),
     ConfigError, r"play\.toml: .*frames = 'many' is not a whole number"),
    (lambda f: (f / "play.toml").write_text(re.sub(r"(?m)^frames = .*$", "frames = 7",
                                                   (f / "play.toml").read_text())),
     MarkerFileError, r"markers\.c3d: it holds \d+ frames but play\.toml says the play had 7"),
])
def test_a_damaged_play_names_the_file_and_the_fault(recorded, tmp_path, damage, error, phrase):
    *_, folder = recorded
    copy = tmp_path / folder.name
    shutil.copytree(folder, copy)
    damage(copy)
    with pytest.raises(error, match=phrase):
        read_play(copy)


def test_a_play_that_cannot_be_written_leaves_no_half_folder(tmp_path, monkeypatch):
    import clonemotion.game.playlog as playlog

    s, play_setup, session = live_play()

    def full_disk(*args, **kwargs):
        from clonemotion.errors import FileWriteError
        raise FileWriteError("cannot write play.toml: no space left")

    monkeypatch.setattr(playlog, "write_atomic", full_disk)
    with pytest.raises(Exception, match="no space left"):
        write_play(tmp_path, s.song, play_setup, session, WHEN)
    assert list(Path(tmp_path).iterdir()) == []


def test_the_operator_lists_and_clears_the_plays(tmp_path, monkeypatch, capsys):
    s, play_setup, session = live_play()
    plays = tmp_path / "plays"
    write_play(plays, s.song, play_setup, session, WHEN)
    (plays / ".20261216-000000-x.partial").mkdir()  # a crash's leftover
    (plays / "notes.txt").write_text("the operator's own file")
    config = tmp_path / "config.toml"
    config.write_text(f'[plays]\nfolder = "{plays}"\n')
    assert main(["--config", str(config), "plays", "list"]) == 0
    listed = capsys.readouterr().out
    assert "20261216-213005-first-steps  first-steps  score" in listed
    assert ".partial" not in listed
    assert main(["--config", str(config), "plays", "clear"]) == 1
    assert "--yes" in capsys.readouterr().out
    assert main(["--config", str(config), "plays", "clear", "--yes"]) == 0
    assert "deleted 1 recorded plays" in capsys.readouterr().out
    assert sorted(p.name for p in plays.iterdir()) == ["notes.txt"]
