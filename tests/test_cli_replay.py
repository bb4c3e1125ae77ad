"""`clonemotion replay`: a recording of a play in, through the same Session as live play, the
score and the advice out; a recorded play replayed gives the result it showed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clonemotion.cli import main
from clonemotion.tracking.c3d import write_marker_c3d
from clonemotion.tracking.frame import MarkerFrame
from tests.evaluate_players import SONGS, TRACKER_HZ, setup, take

TENNIS_MAP = ("head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,left_foot=LANK,"
              "right_foot=RANK")


def recording(path, **options):
    """A C3D of the synthetic dancer playing First Steps; its first frame is music time 0."""
    t_s, markers, visible = take(setup("first-steps"), **options)
    frames = [MarkerFrame(t, m, v) for t, m, v in zip(t_s - t_s[0], markers, visible)]
    write_marker_c3d(path, frames, TRACKER_HZ)
    return path


def evaluate(*arguments):
    return main(["replay", "--song", "first-steps", "--folder", str(SONGS), "--height", "1.62",
                 *map(str, arguments)])


def test_a_good_play_gets_a_high_score_and_a_json_result(tmp_path, capsys):
    take_file = recording(tmp_path / "play.c3d", delay_s=0.05, noise_m=0.005)
    assert evaluate("--markers", take_file, "--json", tmp_path / "result.json") == 0
    out = capsys.readouterr().out
    assert out.startswith("First Steps: score ")
    document = json.loads((tmp_path / "result.json").read_text())
    assert document["song"] == "first-steps"
    assert document["score"] >= 85 and document["grade"] in ("S", "A")
    assert document["frames"] == int(np.ceil(setup("first-steps").duration_s * TRACKER_HZ))
    assert document["duration_s"] == pytest.approx(setup("first-steps").duration_s, abs=0.02)
    assert document["elapsed_s"] > 0
    assert {"time_s", "joint", "tier", "text"} <= set(document["flashes"][0])
    for item in document["advice"]:
        assert {"kind", "limb", "time_s", "direction", "magnitude", "text"} <= set(item)


def test_a_timid_right_arm_is_told_so(tmp_path, capsys):
    take_file = recording(tmp_path / "timid.c3d", delay_s=0.05, noise_m=0.005,
                          amplitude={"right_hand": 0.5})
    assert evaluate("--markers", take_file) == 0
    out = capsys.readouterr().out
    assert "advice: Your right arm moves too little" in out


def test_a_recording_that_is_not_this_song_is_refused_with_what_to_do(corpus, capsys):
    tennis = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    assert evaluate("--markers", tennis, "--marker-map", TENNIS_MAP) == 1
    error = capsys.readouterr().err
    assert str(tennis) in error and "21.8 s" in error
    assert "record the whole song: the recording lasts" in error  # too short for any start


def test_a_whole_take_said_to_start_in_the_wrong_place_is_told_about_start_s(tmp_path, capsys):
    take_file = recording(tmp_path / "play.c3d")
    assert evaluate("--markers", take_file, "--start-s", "40") == 1
    error = capsys.readouterr().err
    assert "say with --start-s when in the song the recording starts" in error


def test_an_unreadable_recording_names_the_file(corpus, capsys):
    broken = corpus / "c3d" / "format-suite" / "sgi_int.c3d"
    assert evaluate("--markers", broken) == 1
    assert str(broken) in capsys.readouterr().err


def test_a_json_path_in_a_missing_folder_is_refused(tmp_path, capsys):
    take_file = recording(tmp_path / "play.c3d")
    assert evaluate("--markers", take_file, "--json", tmp_path / "nowhere" / "r.json") == 1
    assert "--json" in capsys.readouterr().err


def test_a_calibrated_body_file_is_used_for_the_player(tmp_path, capsys):
    from clonemotion.body import calibration_of_body
    from clonemotion.body.bodyfile import write_body_file
    from clonemotion.kinematics import Body

    body_file = tmp_path / "player.toml"
    write_body_file(body_file, calibration_of_body(Body.from_stature(1.62)))
    take_file = recording(tmp_path / "play.c3d", delay_s=0.05, noise_m=0.005)
    assert main(["replay", "--song", "first-steps", "--folder", str(SONGS), "--body",
                 str(body_file), "--markers", str(take_file), "--json",
                 str(tmp_path / "r.json")]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["score"] >= 85


def test_the_real_tennis_serve_against_a_corpus_dance_scores_low_and_sane(corpus, tmp_path,
                                                                         capsys):
    """Real markers from a real tracker, a song imported from a real dance: no crash, and a
    tennis serve is no Macarena."""
    songs = tmp_path / "songs"
    songs.mkdir()
    assert main(["songs", "--folder", str(songs), "import-bvh",
                 str(corpus / "bvh" / "cmu_143_35.bvh"), "--title", "Macarena", "--bpm", "103",
                 "--id", "macarena"]) == 0
    tennis = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    assert main(["replay", "--song", "macarena", "--folder", str(songs), "--markers",
                 str(tennis), "--marker-map", TENNIS_MAP, "--calibrate-from-start",
                 "--placement", "plug-in-gait", "--json", str(tmp_path / "r.json")]) == 0
    document = json.loads((tmp_path / "r.json").read_text())
    assert 0 < document["score"] < 50 and document["grade"] in ("D", "E")
    assert document["frames"] == 1092 and document["advice"]
    assert "Macarena: score" in capsys.readouterr().out


def test_a_recording_too_slow_to_judge_is_refused(tmp_path, capsys):
    t_s, markers, visible = take(setup("first-steps"))
    slow = slice(None, None, 12)  # 10 frames a second
    frames = [MarkerFrame(t, m, v) for t, m, v in zip(t_s[slow] - t_s[0], markers[slow],
                                                       visible[slow])]
    write_marker_c3d(tmp_path / "slow.c3d", frames, 10.0)
    assert evaluate("--markers", tmp_path / "slow.c3d") == 1
    assert "too few" in capsys.readouterr().err


def test_replay_needs_the_song_and_the_player(tmp_path, capsys):
    take_file = recording(tmp_path / "play.c3d")
    assert main(["replay", "--markers", str(take_file), "--height", "1.7"]) == 1
    assert "--song" in capsys.readouterr().err
    assert main(["replay", "--song", "first-steps", "--folder", str(SONGS), "--markers",
                 str(take_file)]) == 1
    assert "--calibrate-from-start" in capsys.readouterr().err


def test_a_play_folder_that_is_not_there_says_where_plays_are_listed(tmp_path, capsys):
    assert main(["replay", "--play", str(tmp_path / "gone")]) == 1
    assert "no such folder (`clonemotion plays list`" in capsys.readouterr().err


def test_calibrating_from_a_take_with_no_t_pose_says_which_option_helps(corpus, tmp_path,
                                                                         capsys):
    tennis = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    assert main(["calibrate", "body", "--markers", str(tennis), "--marker-map", TENNIS_MAP,
                 "--out", str(tmp_path / "b.toml")]) == 1
    error = capsys.readouterr().err
    assert "raise both arms to the sides" in error and "--standing accepts" in error


# -- filming a replay (offscreen, the same pictures the cabinet shows) --------------------------

GOLDEN_PLAY = SONGS.parent / "tests" / "golden" / "first-steps-close"


def _replay_play(*arguments):
    return main(["replay", "--play", str(GOLDEN_PLAY), "--folder", str(SONGS),
                 "--size", "160x90", "--fps", "4", *map(str, arguments)])


def test_a_play_whose_result_differs_from_what_it_showed_says_both_in_words(tmp_path, capsys):
    import shutil

    play = tmp_path / "play"
    shutil.copytree(GOLDEN_PLAY, play)
    text = (play / "play.toml").read_text()
    (play / "play.toml").write_text(text.replace("score = 96.731", "score = 50.0"))
    assert main(["replay", "--play", str(play), "--folder", str(SONGS)]) == 1
    out, error = capsys.readouterr()
    assert "First Steps: score 97 (S)" in out
    assert ("the replay DIFFERS from the play, which showed score 50.0 (S), moment by moment "
            "100.0, advice: none") in error


def test_a_replay_filmed_as_png_frames_ends_on_its_results(tmp_path, capsys):
    import cv2

    folder = tmp_path / "frames"
    assert _replay_play("--frames", folder) == 0
    out = capsys.readouterr().out
    assert "the same result as the play showed" in out  # filming changes nothing in the play
    frames = sorted(folder.glob("frame_*.png"))
    assert f"filmed {len(frames)} pictures of 160x90 at 4 a second into {folder}" in out
    first, last = (cv2.imread(str(path)) for path in (frames[0], frames[-1]))
    assert first.shape == last.shape == (90, 160, 3)
    assert np.abs(first.astype(int) - last.astype(int)).mean() > 5  # the play, then results


def test_a_replay_filmed_as_a_video_has_every_picture(tmp_path, capsys):
    import cv2

    video = tmp_path / "play.avi"
    assert _replay_play("--video", video) == 0
    out = capsys.readouterr().out
    pictures = int(out.split("filmed ")[1].split(" ")[0])
    capture = cv2.VideoCapture(str(video))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == pictures
    capture.release()


def test_a_filmed_whole_song_shows_the_songs_clock(tmp_path, monkeypatch):
    import clonemotion.render.film as film
    from clonemotion.game.cabinet import song_length_s
    from clonemotion.songs import load_song

    filmed = []

    def watched(dance, frames, *arguments, **options):
        filmed.append(dance)
        return film_play(dance, frames[:int(TRACKER_HZ)], *arguments, **options)

    film_play = film.film_play
    monkeypatch.setattr(film, "film_play", watched)
    take_file = recording(tmp_path / "play.c3d", delay_s=0.05, noise_m=0.005)
    assert evaluate("--markers", take_file, "--frames", tmp_path / "frames", "--size", "64x64",
                    "--fps", "1") == 0
    [dance] = filmed
    length_s = song_length_s(load_song(SONGS / "first-steps"))
    assert (dance.start_s, dance.end_s) == (0.0, pytest.approx(length_s)) and length_s > 60


@pytest.mark.parametrize("arguments, words", [
    (("--size", "wide"), "WIDTHxHEIGHT"),
    (("--size", "10x10"), "from 64x64"),
    (("--fps", "0"), "1 to 240"),
    (("--fps", "0.5"), "1 to 240"),
])
def test_bad_film_settings_say_what_to_give(tmp_path, capsys, arguments, words):
    assert main(["replay", "--play", str(GOLDEN_PLAY), "--folder", str(SONGS),
                 "--frames", str(tmp_path / "f"), *arguments]) != 0
    assert words in capsys.readouterr().err
