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
