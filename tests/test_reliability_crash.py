"""Crash safety (issue 12, item 3): a writer process recording coins, games, plays and high
scores and editing the song list and the settings is SIGKILLed at random moments
(scripts/crash_safety.py; its long run is 200 kills); the store stays whole and loses nothing
that was committed, and each file is its old version or its new one, byte for byte."""

from __future__ import annotations

from pathlib import Path

from tests.project_scripts import load

ROOT = Path(__file__).resolve().parents[1]


CRASH = load("crash_safety")


def test_killing_the_writer_at_random_loses_nothing_and_tears_no_file(tmp_path):
    report = CRASH.soak(tmp_path, kills=20, seed=2026, check_every=20)
    assert report["problems"] == []
    assert report["kills"] == 20
    writes = report["writes"]
    # every kind of write was under way when some kill came
    assert all(count > 0 for count in writes.values()), writes


def test_a_writers_line_goes_out_in_one_write_so_a_kill_cannot_split_it(monkeypatch):
    """With PYTHONUNBUFFERED, print writes the text and the newline apart: a kill between the
    two ran the killer's "ended -9" onto the writer's last line, and the run waited forever."""
    written = []
    monkeypatch.setattr(CRASH.POWER_CUT.os, "write", lambda fd, data: written.append(data))
    CRASH.POWER_CUT.say("coin 90")
    assert written == [b"coin 90\n"]


def test_the_check_sees_a_torn_file_and_a_file_two_versions_on(tmp_path):
    CRASH.prepare(tmp_path)
    scratch = tmp_path / "scratch"
    CRASH.prepare(scratch)
    songlist = tmp_path / "songs" / "songlist.toml"
    settings = tmp_path / "config.toml"
    first_list, first_settings = songlist.read_text(), settings.read_text()
    seed = 5
    assert CRASH.check_run(tmp_path, seed, [], scratch, first_list, first_settings) == []
    songlist.write_text(first_list[: len(first_list) // 2])  # torn in the middle
    problems = CRASH.check_run(tmp_path, seed, [], scratch, first_list, first_settings)
    assert any("songlist.toml after run 5 is neither version 0" in p for p in problems)
    songlist.write_text(first_list)
    versions = CRASH.Versions(first_settings, lambda text, number: _changed(
        scratch, text, seed, number), scratch)
    assert versions.version(3) not in (versions.version(1), versions.version(2))
    settings.write_text(versions.version(3))  # one write returned: 3 is two too many
    problems = CRASH.check_run(tmp_path, seed, ["settings 0"], scratch, first_list,
                               first_settings)
    assert problems == ["config.toml after run 5 is neither version 1 (the last write that "
                        "returned) nor 2"]
    settings.write_text(versions.version(2))  # the write under way had finished
    assert CRASH.check_run(tmp_path, seed, ["settings 0"], scratch, first_list,
                           first_settings) == []
    settings.write_text(versions.version(1))
    assert CRASH.check_run(tmp_path, seed, ["settings 0"], scratch, first_list,
                           first_settings) == []


def _changed(scratch: Path, text: str, seed: int, number: int) -> str:
    from clonemotion.config import load_config
    from clonemotion.game.operator import change_settings

    path = scratch / "config.toml"
    path.write_text(text)
    change_settings(load_config(path), CRASH.settings_change(seed, number))
    return path.read_text()


def test_the_check_sees_a_lost_high_score(tmp_path):
    from datetime import UTC, datetime

    from clonemotion.game.store import Store

    path = tmp_path / "cabinet.sqlite"
    with Store(path) as store:
        store.add_high_score("alpha", "ACE", 50.0, datetime(2026, 12, 1, tzinfo=UTC))
    assert CRASH.check_scores(path, [("alpha", 50.0, "ACE")]) == []
    assert CRASH.check_scores(path, [("alpha", 60.0, "BO")]) == [
        "high score BO 60.0 of alpha returned but is missing"]
