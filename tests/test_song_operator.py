"""The operator's song commands: check, add from removable media, remove, import a BVH."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clonemotion.cli import main
from clonemotion.errors import SongError
from clonemotion.motion import Motion
from clonemotion.songs import SongList
from clonemotion.songs.operator import add_song, check_songs, detect_tempo_bpm, remove_song, slug
from tests.songs_fixtures import make_song


@pytest.fixture()
def library(tmp_path):
    folder = tmp_path / "songs"
    folder.mkdir()
    return folder


@pytest.fixture()
def usb(tmp_path):
    return tmp_path / "usb"


def test_add_copies_checks_and_lists_the_song(library, usb):
    make_song(usb)
    song = add_song(usb / "test-song", library, max_file_mb=5)
    assert song.title == "Test Song"
    assert (library / "test-song" / "motion.bvh").is_file()
    assert SongList.load(library).ids() == ["test-song"]
    assert sorted(p.name for p in library.iterdir()) == ["songlist.toml", "test-song"]


def library_unchanged(library) -> bool:
    return sorted(p.name for p in library.iterdir()) in ([], ["songlist.toml"])


def test_add_refuses_links_that_point_outside(library, usb, tmp_path):
    song = make_song(usb)
    (tmp_path / "secret.txt").write_text("operator's password")
    (song / "notes.txt").symlink_to(tmp_path / "secret.txt")
    with pytest.raises(SongError, match="link that points outside"):
        add_song(song, library, max_file_mb=5)
    assert library_unchanged(library)


def test_add_refuses_pipes_and_devices(library, usb):
    import os

    song = make_song(usb)
    os.mkfifo(song / "trap")
    with pytest.raises(SongError, match="not a regular file"):
        add_song(song, library, max_file_mb=5)
    assert library_unchanged(library)


def test_add_refuses_big_files(library, usb):
    song = make_song(usb)
    (song / "extra.bin").write_bytes(b"\0" * (2 * 1024 * 1024 + 1))
    with pytest.raises(SongError, match="more than the 2 MB"):
        add_song(song, library, max_file_mb=2)
    assert library_unchanged(library)


def test_add_refuses_music_that_does_not_decode(library, usb):
    song = make_song(usb)
    (song / "music.wav").write_bytes(b"not audio at all")
    with pytest.raises(SongError, match="does not decode"):
        add_song(song, library, max_file_mb=5)
    assert library_unchanged(library)


def test_add_refuses_a_song_already_there_and_bad_ids(library, usb):
    make_song(usb)
    add_song(usb / "test-song", library, max_file_mb=5)
    with pytest.raises(SongError, match="already in the library"):
        add_song(usb / "test-song", library, max_file_mb=5)
    bad = usb / "Bad Name"
    bad.mkdir()
    (bad / "song.toml").write_text("")
    with pytest.raises(SongError, match="not a song id"):
        add_song(bad, library, max_file_mb=5)


def test_remove_takes_the_song_off_the_list_and_the_disk(library, usb):
    make_song(usb)
    add_song(usb / "test-song", library, max_file_mb=5)
    remove_song(library, "test-song")
    assert SongList.load(library).ids() == []
    assert not (library / "test-song").exists()


def test_check_reports_every_song_and_its_faults(library):
    make_song(library, song_id="good")
    broken = make_song(library, song_id="broken")
    (broken / "music.wav").unlink()
    results = {r.song_id: r for r in check_songs(library)}
    assert results["good"].error is None
    assert "music" in results["broken"].error


def test_cli_song_commands(library, usb, capsys):
    make_song(usb)
    folder = ["songs", "--folder", str(library)]
    assert main(folder + ["add", str(usb / "test-song")]) == 0
    assert main(folder + ["list"]) == 0
    listed = capsys.readouterr().out
    assert "1. test-song: Test Song — The Testers, 120 bpm" in listed
    assert "`clonemotion songs check` also reads the music and motion" in listed  # not read here
    assert main(folder + ["disable", "test-song"]) == 0
    assert main(folder + ["list"]) == 0
    assert "(disabled)" in capsys.readouterr().out
    assert main(folder + ["show", "test-song"]) == 0
    assert "licence: CC0-1.0" in capsys.readouterr().out
    assert main(folder + ["check"]) == 0
    (library / "test-song" / "music.wav").write_bytes(b"junk")
    assert main(folder + ["check"]) == 1
    assert "ERROR" in capsys.readouterr().out
    assert main(folder + ["move", "test-song", "3"]) == 1
    assert "position 3" in capsys.readouterr().err


def test_tempo_is_found_from_the_movement():
    fps, bpm = 60.0, 112.0
    t_s = np.arange(int(20 * fps)) / fps
    from tests.test_rigs import dancing

    base = dancing(frames=len(t_s))
    root = base.root_positions_m.copy()
    root[:, 1] += 0.05 * np.abs(np.sin(np.pi * bpm / 60.0 * t_s))  # a bounce on every beat
    root[:, 0] = 0.0
    quats = np.repeat(base.local_quats[:1], len(t_s), axis=0)
    bouncing = Motion(base.skeleton, fps, root, quats)
    assert detect_tempo_bpm(bouncing) == pytest.approx(bpm, rel=0.02)


def test_a_still_motion_has_no_tempo():
    from tests.test_rigs import dancing

    base = dancing(frames=40)
    still = Motion(base.skeleton, base.fps, np.repeat(base.root_positions_m[:1], 40, axis=0),
                   np.repeat(base.local_quats[:1], 40, axis=0))
    with pytest.raises(SongError, match="too still"):
        detect_tempo_bpm(still)


def test_slug_makes_song_ids():
    assert slug("Chicken Dance!") == "chicken-dance"
    assert slug("***") == ""


TINY_SONG = """
title = "Tiny"
artist = "Testers"
bpm = 120.0
offset_s = 0.0
difficulty = 1
music = "music.ogg"
motion = "motion.bvh"
preview_start_s = 0.0
preview_length_s = 2.0
[credits]
music = "Original test"
choreography = "Original test"
[licence]
music = "CC0-1.0"
choreography = "CC0-1.0"
[motion_options]
unit = "cm"
"""
TINY_DANCE = """
bpm = 120
beats = 8
[[key]]
beat = 0
[[key]]
beat = 4
left_shoulder = [0, -55, 35]
right_shoulder = [0, 55, -35]
touch = [["left_hand", "right_hand"]]
"""
TINY_MUSIC = """
bpm = 120.0
bars = 2
seed = 1
[[track]]
instrument = "kick"
gain = 0.9
pattern = "x... x... x... x..."
"""


def tiny_song(library, dance=TINY_DANCE, music=TINY_MUSIC):
    folder = library / "tiny"
    folder.mkdir()
    (folder / "song.toml").write_text(TINY_SONG)
    (folder / "choreo.toml").write_text(dance)
    (folder / "music.toml").write_text(music)
    return folder


def test_build_makes_motion_and_music_from_the_recipes(library, capsys):
    folder = tiny_song(library)
    assert main(["songs", "--folder", str(library), "build"]) == 0
    assert "built tiny: 4.0 s of dance, 4.8 s of music" in capsys.readouterr().out
    from clonemotion.songs import load_song

    song = load_song(folder)
    assert song.motion_duration_s == pytest.approx(4.0)


def test_build_refuses_a_recipe_at_another_tempo(library, capsys):
    folder = tiny_song(library, music=TINY_MUSIC.replace("bpm = 120.0", "bpm = 90.0"))
    assert main(["songs", "--folder", str(library), "build", "tiny"]) == 1
    assert "bpm: 90 differs from the song's 120" in capsys.readouterr().err
    assert not (folder / "motion.bvh").exists()  # refused before anything was written


def test_add_errors_name_the_folder_the_operator_gave(library, usb):
    song = make_song(usb)
    text = (song / "song.toml").read_text()
    (song / "song.toml").write_text(text.replace("preview_start_s", "preveiw_start_s"))
    with pytest.raises(SongError) as caught:
        add_song(song, library, max_file_mb=5)
    message = str(caught.value)
    assert message.startswith(str(song / "song.toml")) and ".incoming" not in message
    assert "preveiw_start_s: a typo?" in message
    with pytest.raises(SongError, match="does not exist"):
        add_song(usb / "nowhere", library, max_file_mb=5)


def test_listing_shows_unlisted_song_folders_and_unknown_ids_are_named(library, capsys):
    make_song(library, song_id="stray")
    assert main(["songs", "list", "--folder", str(library)]) == 0
    out = capsys.readouterr().out
    assert "does not exist yet" in out and "not listed (the cabinet does not offer them): stray" \
        in out
    assert main(["songs", "show", "nope", "--folder", str(library)]) == 1
    assert "no song 'nope'" in capsys.readouterr().err


def test_import_refuses_bad_arguments_before_any_work(library, tmp_path):
    from clonemotion.songs.operator import import_bvh

    bvh = tmp_path / "any.bvh"
    bvh.write_text("not read")
    with pytest.raises(SongError, match="no letters or digits"):
        import_bvh(bvh, library, title="!!!")
    with pytest.raises(SongError, match="not a dance tempo"):
        import_bvh(bvh, library, title="Ok", bpm=0.0)
    with pytest.raises(SongError, match="Ogg Vorbis, WAV or FLAC"):
        import_bvh(bvh, library, title="Ok", music=tmp_path / "tune.bvh")


def test_music_without_audio_is_refused(tmp_path):
    import soundfile

    from clonemotion.songs import load_song

    song = make_song(tmp_path)
    soundfile.write(song / "music.wav", np.zeros((0, 1)), 8000)
    with pytest.raises(SongError, match="holds no audio"):
        load_song(song)


def test_import_refuses_music_shorter_than_the_dance_and_a_wrong_unit(library, tmp_path, corpus):
    import soundfile

    from clonemotion.songs.operator import import_bvh

    bvh = corpus / "bvh" / "cmu_143_35.bvh"
    short = tmp_path / "short.wav"
    soundfile.write(short, np.zeros((8000 * 2, 1)), 8000)
    with pytest.raises(SongError) as caught:
        import_bvh(bvh, library, title="Macarena", music=short)
    message = str(caught.value)
    assert message.startswith(f"{short}: lasts 2.0 s, but the dance lasts ")
    assert "give music at least as long as the dance" in message
    with pytest.raises(SongError, match=r"in m its dancer is \d+\.\d\d m tall \(give the "
                                        r"file's length unit with --unit"):
        import_bvh(bvh, library, title="Macarena", unit="m")
    assert SongList.load(library).ids() == [] and not (library / "macarena").exists()


def test_an_imported_song_that_fails_its_check_names_what_it_was_made_from(library, tmp_path,
                                                                          monkeypatch):
    import clonemotion.songs.operator as operator
    from clonemotion.motion import write_bvh
    from tests.test_rigs import dancing

    def failing_check(folder):
        raise SongError(Path(folder) / "song.toml", "offset_s: a fault of the made song")

    bvh = tmp_path / "dance.bvh"
    write_bvh(bvh, dancing(frames=91))
    monkeypatch.setattr(operator, "load_song", failing_check)
    with pytest.raises(SongError) as caught:
        operator.import_bvh(bvh, library, title="Dance", bpm=120.0)
    assert str(caught.value) == f"the song made from {bvh}: song.toml: offset_s: a fault of " \
        "the made song"
    assert SongList.load(library).ids() == []
