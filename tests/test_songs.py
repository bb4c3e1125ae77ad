"""Song packages (clonemotion.songs.package) and the song list (clonemotion.songs.library)."""

from __future__ import annotations

import os
import warnings

import pytest

from clonemotion.errors import SongError, SongWarning
from clonemotion.songs import SongList, load_song
from tests.songs_fixtures import SONG_TOML, make_song


def test_a_good_song_loads_with_every_key(tmp_path):
    song = load_song(make_song(tmp_path))
    assert (song.id, song.title, song.artist, song.bpm) == ("test-song", "Test Song",
                                                            "The Testers", 120.0)
    assert song.offset_s == 0.5 and song.difficulty == 3
    assert song.credits["choreography"] == "made in the test"
    assert song.licence["music"] == "CC0-1.0"
    assert [label.name for label in song.labels] == ["wave"]
    assert song.music_duration_s == pytest.approx(5.0)
    assert song.motion_duration_s == pytest.approx(3.0)
    assert song.warnings == ()


BROKEN = [
    ('bpm = 120.0', 'bpm = "fast"', "bpm: must be float"),
    ('bpm = 120.0', 'bpm = 1000.0', "bpm: must be between 20 and 400"),
    ('title = "Test Song"\n', '', "title: is missing"),
    ('title = "Test Song"', 'title = " "', "title: must not be empty"),
    ('difficulty = 3', 'difficulty = 0', "difficulty: must be from 1 to 10"),
    ('difficulty = 3', 'difficulty = 2.5', "difficulty: must be int"),
    ('music = "music.wav"', 'music = "missing.wav"', "music: 'missing.wav' does not exist"),
    ('music = "music.wav"', 'music = "../music.wav"', "must name a file inside the song"),
    ('music = "music.wav"', 'music = "/etc/passwd"', "must name a file inside the song"),
    ('music = "music.wav"', 'music = "motion.bvh"', "music: 'motion.bvh' must be a .ogg"),
    ('motion = "motion.bvh"', 'motion = "music.wav"', "motion: 'music.wav' must be a .bvh"),
    ('choreography = "made in the test"\n\n[licence]', '\n[licence]',
     "credits.choreography: is missing"),
    ('end_s = 2.0', 'end_s = 0.5', "labels[1].end_s: must come after start_s"),
    ('end_s = 2.0', 'end_s = 50.0', "labels[1].end_s: 50 s is after the music's end"),
    ('offset_s = 0.5', 'offset_s = 3.0', "offset_s: the dance ends at 6.0 s"),
    ('preview_start_s = 1.0', 'preview_start_s = 4.0', "preview_start_s: the preview runs"),
    ('bpm = 120.0', 'bpm = 120.0\nbpm = 90.0', "not valid TOML"),
    ('unit = "cm"', 'unit = "furlong"', "motion: "),
    ('unit = "cm"', 'unit = "inch"', "motion_options.unit: in inch the dancer of motion.bvh "
     "is 4.37 m tall (set it to the file's length unit"),
    ('unit = "cm"', 'unit = "m"', "motion_options.unit: in m the dancer of motion.bvh is "
     "172.00 m tall"),
    ('unit = "cm"', 'unit = "mm"', "motion_options.unit in a song's song.toml"),
    ('[licence]\nmusic = "CC0-1.0"\nchoreography = "CC0-1.0"\n', '',
     "licence: is missing (add a [licence] table to the file)"),
    ('preview_start_s = 1.0', 'preview_start_s = 4.0',
     "the preview runs to 6.0 s, past the music's end (5.0 s) (start it by 3.0 s"),
]


@pytest.mark.parametrize("old, new, phrase", BROKEN)
def test_each_fault_gets_its_own_message_naming_file_and_key(tmp_path, old, new, phrase):
    assert old in SONG_TOML
    folder = make_song(tmp_path, toml=SONG_TOML.replace(old, new, 1))
    with pytest.raises(SongError) as caught:
        load_song(folder)
    assert str(caught.value).startswith(str(folder / "song.toml"))
    assert phrase in str(caught.value)


def test_unknown_keys_warn_but_load(tmp_path):
    folder = make_song(tmp_path, toml='genre = "disco"\n' + SONG_TOML + "colour = 1\n")
    with pytest.warns(SongWarning, match="unknown key"):
        song = load_song(folder)
    assert len(song.warnings) == 2
    assert "unknown key genre" in song.warnings[0]
    assert "unknown key labels[1].colour" in song.warnings[1]


def test_a_dance_that_starts_before_the_music_is_warned_of(tmp_path):
    folder = make_song(tmp_path, toml=SONG_TOML.replace("offset_s = 0.5", "offset_s = -1.5"))
    with pytest.warns(SongWarning, match="first 1.5 s come before the music starts"):
        song = load_song(folder)
    assert any("offset_s: the dance's first 1.5 s" in note for note in song.warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # at 0 or later: nothing to say
        load_song(make_song(tmp_path, "on-time"))


def test_broken_media_is_caught(tmp_path):
    folder = make_song(tmp_path)
    (folder / "music.wav").write_bytes(b"RIFF but not really audio")
    with pytest.raises(SongError, match="does not decode"):
        load_song(folder)
    folder = make_song(tmp_path, song_id="other-song")
    (folder / "motion.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    with pytest.raises(SongError, match=r"motion: .*motion.bvh, line \d+"):
        load_song(folder)


def test_missing_song_file_and_bad_folder_names(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SongError, match="needs a song.toml"):
        load_song(tmp_path / "empty")
    with pytest.raises(SongError, match="not a song id"):
        load_song(tmp_path / "Bad Name")


def listed(tmp_path, *ids):
    for song_id in ids:
        make_song(tmp_path, song_id=song_id)
    songs = SongList.load(tmp_path)
    for song_id in ids:
        songs.add(song_id)
    songs.save()
    return songs


def test_song_list_edits_are_saved_in_order(tmp_path):
    listed(tmp_path, "one", "two", "three")
    songs = SongList.load(tmp_path)
    songs.move("three", 1)
    songs.set_enabled("two", False)
    songs.save()
    again = SongList.load(tmp_path)
    assert again.ids() == ["three", "one", "two"]
    assert again.ids(enabled_only=True) == ["three", "one"]
    again.remove("one")
    again.save()
    assert SongList.load(tmp_path).ids() == ["three", "two"]


def test_hand_written_comments_survive_edits(tmp_path):
    listed(tmp_path, "one", "two")
    path = tmp_path / "songlist.toml"
    path.write_text("# the operator's note\n" + path.read_text().replace(
        'id = "two"', 'id = "two" # for the kids'))
    songs = SongList.load(tmp_path)
    songs.set_enabled("one", False)
    songs.save()
    text = path.read_text()
    assert "# the operator's note" in text and "# for the kids" in text


@pytest.mark.parametrize("text, phrase", [
    ('[[song]]\nid = "one"\n[[song]]\nid = "one"\n', "listed twice"),
    ('[[song]]\nid = "One Song"\n', "must be a song id"),
    ('[[song]]\nid = "one"\nenabled = "yes"\n', "enabled must be true or false"),
    ('[[song]]\nid = "one"\ncolour = 1\n', "unknown key 'colour'"),
    ('title = "x"\n', "unknown key 'title'"),
    ('[[song]\n', "not valid TOML"),
])
def test_bad_song_lists_are_explained(tmp_path, text, phrase):
    (tmp_path / "songlist.toml").write_text(text)
    with pytest.raises(SongError, match=phrase):
        SongList.load(tmp_path)


def test_list_edits_are_refused_before_anything_is_written(tmp_path):
    songs = listed(tmp_path, "one")
    before = songs.path.read_text()
    with pytest.raises(SongError, match="already in the list"):
        songs.add("one")
    with pytest.raises(SongError, match="position 5"):
        songs.move("one", 5)
    songs.add("ghost")
    with pytest.raises(SongError, match="no folder"):
        songs.save()
    assert songs.path.read_text() == before


def test_a_crash_between_write_and_replace_leaves_the_old_list(tmp_path, monkeypatch):
    songs = listed(tmp_path, "one", "two")
    before = songs.path.read_text()
    songs.remove("one")

    def killed(*_args):
        raise KeyboardInterrupt("power cut")

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        songs.save()
    assert SongList.load(tmp_path).ids() == ["one", "two"]
    assert songs.path.read_text() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_moving_songs_again_and_again_keeps_the_file_tidy(tmp_path):
    listed(tmp_path, "one", "two", "three")
    for _ in range(6):
        songs = SongList.load(tmp_path)
        songs.move("three", 1)
        songs.move("one", 3)
        songs.save()
    text = (tmp_path / "songlist.toml").read_text()
    assert "\n\n\n" not in text
    assert SongList.load(tmp_path).ids() == ["three", "two", "one"]
