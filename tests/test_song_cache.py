"""Derived data cached next to a song, keyed by content (clonemotion.songs.cache)."""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.songs.cache import CACHE_FOLDER, load_or_build


@pytest.fixture()
def song(tmp_path):
    folder = tmp_path / "song"
    folder.mkdir()
    (folder / "motion.bvh").write_text("frames")
    return folder


def counting_builder(calls):
    def build():
        calls.append(1)
        return {"contacts": np.arange(len(calls) * 3)}
    return build


def test_built_once_then_read_from_the_cache(song):
    calls = []
    inputs = [song / "motion.bvh"]
    first = load_or_build(song, "contacts", inputs, counting_builder(calls), version="1")
    second = load_or_build(song, "contacts", inputs, counting_builder(calls), version="1")
    assert len(calls) == 1
    np.testing.assert_array_equal(first["contacts"], second["contacts"])


def test_a_changed_input_or_method_is_never_served_stale(song):
    calls = []
    inputs = [song / "motion.bvh"]
    load_or_build(song, "contacts", inputs, counting_builder(calls), version="1")
    (song / "motion.bvh").write_text("other frames")
    again = load_or_build(song, "contacts", inputs, counting_builder(calls), version="1")
    assert len(calls) == 2 and len(again["contacts"]) == 6
    load_or_build(song, "contacts", inputs, counting_builder(calls), version="2")
    assert len(calls) == 3
    assert len(list((song / CACHE_FOLDER).glob("contacts-*.npz"))) == 1  # stale ones removed


def test_a_torn_cache_file_is_built_again(song):
    calls = []
    inputs = [song / "motion.bvh"]
    load_or_build(song, "contacts", inputs, counting_builder(calls), version="1")
    entry = next((song / CACHE_FOLDER).glob("contacts-*.npz"))
    entry.write_bytes(entry.read_bytes()[:20])
    result = load_or_build(song, "contacts", inputs, counting_builder(calls), version="1")
    assert len(calls) == 2 and len(result["contacts"]) == 6


def test_an_unwritable_cache_costs_only_time(song, monkeypatch):
    import clonemotion.songs.cache as cache

    def refuse(*_args):
        raise cache.FileWriteError("disk full")

    monkeypatch.setattr(cache, "write_atomic", refuse)
    result = load_or_build(song, "contacts", [song / "motion.bvh"], lambda: {"a": [1]},
                           version="1")
    assert list(result["a"]) == [1]


def test_a_songs_dance_is_read_back_from_its_cache_exactly_as_it_was_mapped(tmp_path,
                                                                              monkeypatch):
    import clonemotion.songs.derived as derived
    from clonemotion.motion import map_to_game, read_bvh
    from clonemotion.songs import load_song
    from tests.songs_fixtures import make_song

    song = load_song(make_song(tmp_path))
    mapped = map_to_game(read_bvh(song.motion_file, unit=song.motion_unit).motion,
                         song.rig).motion
    derived.reference_motion(song)  # builds the entry

    def no_parsing(*_args, **_kwargs):
        raise AssertionError("the cached dance was parsed again")

    monkeypatch.setattr(derived, "read_bvh", no_parsing)
    cached = derived.reference_motion(song)
    assert cached.skeleton.names == mapped.skeleton.names
    for got, want in ((cached.skeleton.parents, mapped.skeleton.parents),
                      (cached.skeleton.offsets_m, mapped.skeleton.offsets_m),
                      (cached.skeleton.is_end, mapped.skeleton.is_end),
                      (cached.root_positions_m, mapped.root_positions_m),
                      (cached.local_quats, mapped.local_quats)):
        np.testing.assert_array_equal(got, want)
    assert cached.fps == mapped.fps
    np.testing.assert_array_equal(cached.positions_m, mapped.positions_m)


def test_a_missing_input_is_left_to_the_builder_to_explain(song):
    from clonemotion.errors import BVHError

    def build():
        raise BVHError(song / "gone.bvh", "no such file (check the path)")

    with pytest.raises(BVHError, match="gone.bvh: no such file"):
        load_or_build(song, "reference", [song / "gone.bvh"], build, version="1")


def test_a_song_whose_motion_is_missing_says_so_in_words(tmp_path, capsys):
    from clonemotion.cli import main
    from tests.songs_fixtures import make_song

    song = make_song(tmp_path)
    (song / "motion.bvh").unlink()
    assert main(["retarget", str(song), "--height", "1.6", "--output",
                 str(tmp_path / "out.bvh")]) == 1
    assert "motion.bvh: no such file" in capsys.readouterr().err


def test_a_changed_unit_in_song_toml_maps_the_dance_again(tmp_path):
    from clonemotion.songs import load_song
    from clonemotion.songs.derived import reference_motion
    from tests.songs_fixtures import make_song

    folder = make_song(tmp_path)
    in_cm = reference_motion(load_song(folder))
    text = (folder / "song.toml").read_text()
    (folder / "song.toml").write_text(text.replace('unit = "cm"', 'unit = "inch"'))
    in_inches = reference_motion(load_song(folder, check_media=False))  # no human size
    np.testing.assert_allclose(in_inches.skeleton.offsets_m, in_cm.skeleton.offsets_m * 2.54)
