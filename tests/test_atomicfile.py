"""Atomic file writes (clonemotion.atomicfile): old or new, never torn, usual permissions."""

from __future__ import annotations

import os

import pytest

from clonemotion.atomicfile import write_atomic
from clonemotion.errors import FileWriteError


def test_new_files_get_the_usual_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        write_atomic(tmp_path / "new.txt", "hello")
    finally:
        os.umask(mask)
    assert (tmp_path / "new.txt").stat().st_mode & 0o777 == 0o644


def test_replaced_files_keep_their_permissions(tmp_path):
    target = tmp_path / "list.toml"
    target.write_text("old")
    target.chmod(0o640)
    write_atomic(target, b"new")
    assert target.read_bytes() == b"new"
    assert target.stat().st_mode & 0o777 == 0o640


def test_a_crash_before_the_rename_leaves_the_old_file_and_no_litter(tmp_path, monkeypatch):
    target = tmp_path / "scores.toml"
    target.write_text("old")

    def crash(*_args):
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(FileWriteError, match="unchanged"):
        write_atomic(target, "new")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["scores.toml"]


@pytest.mark.parametrize("make, phrase", [
    (lambda tmp: tmp / "missing" / "out.bvh", "does not exist"),
    (lambda tmp: tmp, "it is a folder"),
])
def test_unwritable_targets_are_one_clear_error(tmp_path, make, phrase):
    with pytest.raises(FileWriteError, match=phrase):
        write_atomic(make(tmp_path), "data")


def test_a_cabinet_removes_what_cut_off_writes_left_but_not_a_write_under_way(tmp_path):
    """A power cut during a write leaves its temporary file beside the settings or the song
    list; the cabinet removes such leftovers when it opens, but not one just made (another
    process's write under way)."""
    import os
    import time

    from clonemotion.config import load_config
    from clonemotion.game.host import open_cabinet
    from tests.render_scenes import EPOCH, venue

    config = venue(tmp_path)
    stale = [config.parent / ".config.toml.x1y2.tmp",
             tmp_path / "songs" / ".songlist.toml.a9b8.tmp"]
    fresh = config.parent / ".config.toml.z3w4.tmp"
    for path in (*stale, fresh):
        path.write_text("half a file")
    an_hour_ago = time.time() - 3600
    for path in stale:
        os.utime(path, (an_hour_ago, an_hour_ago))
    machine = open_cabinet(load_config(config), EPOCH)
    machine.cabinet.credits.credits.close()
    assert not any(path.exists() for path in stale)
    assert fresh.exists()
