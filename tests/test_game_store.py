"""The cabinet's database (clonemotion.game.store): schema and migrations, the errors a person
can cause, the money ledger, plays, the machine's high scores and the bookkeeping, all on
timelines with named times."""

from __future__ import annotations

import os
import sqlite3
from datetime import date, datetime, timedelta, timezone

import pytest

from clonemotion.errors import StoreError
from clonemotion.game.store import (
    MIGRATIONS,
    SCHEMA_VERSION,
    Balance,
    Store,
    check_name,
)

CET = timezone(timedelta(hours=1))
# Wednesday 16 December 2026 in a venue one hour east of UTC (ISO week 51).
OPEN = datetime(2026, 12, 16, 18, 0, tzinfo=CET)
EVENING = OPEN + timedelta(hours=3, minutes=30)      # 21:30 the same day
LATE = OPEN + timedelta(hours=5, minutes=59)         # 23:59 Wednesday
AFTER_MIDNIGHT = OPEN + timedelta(hours=6, minutes=1)  # 00:01 Thursday
NEXT_WEEK = OPEN + timedelta(days=7)


def one_more(balance: Balance) -> Balance:
    return Balance(balance.credits + 1, balance.coins)


@pytest.fixture
def store(tmp_path):
    with Store(tmp_path / "cabinet.sqlite") as opened:
        yield opened


def test_a_new_file_gets_the_latest_schema_in_wal_with_full_sync(tmp_path):
    path = tmp_path / "cabinet.sqlite"
    with Store(path) as store:
        assert store.schema_version == SCHEMA_VERSION
        assert store.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert store.db.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
        assert store.db.execute("PRAGMA foreign_keys").fetchone()[0] == 1
        assert store.integrity_check() == []
    with Store(path) as again:  # reopening migrates nothing and keeps the file
        assert again.schema_version == SCHEMA_VERSION


def test_an_old_file_is_migrated_in_order_and_keeps_its_coins(tmp_path):
    path = tmp_path / "cabinet.sqlite"
    old = sqlite3.connect(path)
    old.execute("CREATE TABLE schema_version (version INTEGER NOT NULL)")
    old.execute("INSERT INTO schema_version VALUES (1)")
    for statement in MIGRATIONS[0]:
        old.execute(statement)
    old.execute("INSERT INTO coins (t_s, local, day, week, weekday, hour, source, banked) "
                "VALUES (0, '1970-01-01T01:00:00+01:00', '1970-01-01', '1970-W01', 4, 1, "
                "'coin', 1)")
    old.execute("INSERT INTO ledger (t_s, kind, coin_id, credits_delta, coins_delta, credits, "
                "coins) VALUES (0, 'coin', 1, 1, 0, 1, 0)")
    old.commit()
    old.close()
    with Store(path) as store:
        assert store.schema_version == SCHEMA_VERSION == 2
        assert store.balance() == Balance(1, 0)
        assert store.coins_total() == 1
        play = store.record_play(EVENING, "first-steps", score=80.0, grade="A",
                                 moment_score=75.0, stages=1)
        assert store.add_high_score("first-steps", "AB", 80.0, EVENING, play_id=play) == 1
        assert store.integrity_check() == []


def test_a_file_from_a_newer_version_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "cabinet.sqlite"
    Store(path).close()
    raw = sqlite3.connect(path)
    raw.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION + 5,))
    raw.commit()
    raw.close()
    with pytest.raises(StoreError) as caught:
        Store(path)
    message = str(caught.value)
    assert str(path) in message and "newer" in message and "update CloneMotion" in message


def test_a_file_that_is_not_a_database_is_refused_with_what_to_do(tmp_path):
    path = tmp_path / "cabinet.sqlite"
    path.write_text("[cabinet]\ncoin_mode = 'pay'\n" * 50)
    with pytest.raises(StoreError) as caught:
        Store(path)
    assert str(path) in str(caught.value)
    assert "not a cabinet database" in str(caught.value)


def test_another_programs_database_is_not_taken_over(tmp_path):
    path = tmp_path / "other.sqlite"
    raw = sqlite3.connect(path)
    raw.execute("CREATE TABLE recipes (name TEXT)")
    raw.commit()
    raw.close()
    with pytest.raises(StoreError, match="not the cabinet's.*recipes"):
        Store(path)


def test_a_missing_folder_or_a_folder_as_the_file_is_refused(tmp_path):
    with pytest.raises(StoreError, match="does not exist"):
        Store(tmp_path / "no-such-folder" / "cabinet.sqlite")
    (tmp_path / "a-file").write_text("")
    with pytest.raises(StoreError, match="does not exist"):
        Store(tmp_path / "a-file" / "cabinet.sqlite")
    with pytest.raises(StoreError, match="is a folder"):
        Store(tmp_path)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root writes to read-only folders; needs an ordinary user")
def test_a_read_only_folder_is_refused_with_what_to_do(tmp_path):
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(StoreError, match="writable"):
            Store(folder / "cabinet.sqlite")
    finally:
        folder.chmod(0o700)


def test_a_database_another_program_holds_locked_is_a_clear_error(tmp_path):
    path = tmp_path / "cabinet.sqlite"
    with Store(path, timeout_s=0.05) as store:
        other = sqlite3.connect(path, isolation_level=None)
        other.execute("BEGIN IMMEDIATE")  # another writer holds the lock
        try:
            with pytest.raises(StoreError) as caught:
                store.record_coin(EVENING, one_more)
            assert str(path) in str(caught.value) and "locked" in str(caught.value)
        finally:
            other.execute("ROLLBACK")
            other.close()
        # nothing half-written; the next coin goes in
        assert store.coins_total() == 0
        store.record_coin(EVENING, one_more)
        assert store.balance() == Balance(1, 0)


def test_now_must_be_an_aware_datetime(store):
    with pytest.raises(TypeError, match="timezone-aware"):
        store.record_coin(datetime(2026, 12, 16, 20, 0), one_more)
    with pytest.raises(TypeError, match="timezone-aware"):
        store.record_coin(1_700_000_000.0, one_more)


# -- money -----------------------------------------------------------------------------------

def test_a_coin_and_its_credit_are_one_record(store):
    record = store.record_coin(EVENING, one_more)
    assert record.banked and record.balance == Balance(1, 0)
    unbanked = store.record_coin(EVENING, lambda balance: None)  # e.g. free play
    assert not unbanked.banked and unbanked.balance == Balance(1, 0)
    assert store.coins_total() == 2 and store.balance() == Balance(1, 0)
    assert store.integrity_check() == []


def test_a_failure_while_banking_leaves_neither_coin_nor_credit(store):
    def broken(balance: Balance) -> Balance:
        raise RuntimeError("the rules failed half-way")

    with pytest.raises(RuntimeError):
        store.record_coin(EVENING, broken)
    assert store.coins_total() == 0 and store.balance() == Balance()


def test_the_ledger_check_finds_a_balance_that_does_not_add_up(store):
    store.record_coin(EVENING, one_more)
    store.db.execute("UPDATE ledger SET credits = 5")
    assert any("adds up" in problem or "add up" in problem
               for problem in store.integrity_check())


def test_a_game_is_paid_in_the_same_transaction_and_refused_without_credit(store):
    with pytest.raises(StoreError, match="no credit"):
        store.start_game(EVENING, mode="pay", stages=3, pay=lambda balance: None)
    assert store.open_game() is None  # nothing written
    store.record_coin(OPEN, one_more)
    game = store.start_game(EVENING, mode="pay", stages=3,
                            pay=lambda b: Balance(b.credits - 1, b.coins))
    assert store.balance() == Balance(0, 0)
    assert store.open_game() == game and game.stages_left == 3
    assert store.charge_stages(game.game_id, 2, EVENING).stages_left == 1
    store.end_game(game.game_id, LATE)
    assert store.open_game() is None
    with pytest.raises(StoreError, match="not open"):
        store.charge_stages(game.game_id, 1, LATE)
    assert store.integrity_check() == []


def test_starting_a_game_ends_the_one_left_open(store):
    first = store.start_game(OPEN, mode="free", stages=3, pay=None)
    second = store.start_game(EVENING, mode="free", stages=None, pay=None)
    assert store.game(first.game_id).ended is not None
    assert store.open_game() == second and second.stages_left is None


# -- high scores -----------------------------------------------------------------------------

@pytest.mark.parametrize("name, kept", [("A", "A"), ("AB12", "AB12"), ("A B", "A B"),
                                        ("ZZ  ", "ZZ"), (" JO", " JO")])
def test_names_of_one_to_four_letters_digits_and_spaces(name, kept):
    assert check_name(name) == kept


@pytest.mark.parametrize("name", ["", "    ", "ABCDE", "ab", "A-B", "É", "A\n", 7])
def test_other_names_are_refused(name):
    with pytest.raises(StoreError, match="name"):
        check_name(name)


def test_the_machine_keeps_the_top_ten_per_song_and_the_earlier_keeps_a_tie(store):
    at = [OPEN + timedelta(minutes=minute) for minute in range(20)]
    scores = [50, 70, 90, 70, 60, 80, 40, 95, 70, 30, 85]
    for index, score in enumerate(scores):
        store.add_high_score("neon-shuffle", f"P{index}", score, at[index])
    store.add_high_score("first-steps", "OTHR", 99, at[0])  # another song's list apart
    table = store.high_scores("neon-shuffle")
    assert [entry.rank for entry in table] == list(range(1, 11))
    # 70 three times, in the order they were set (P1 at minute 1, P3 at 3, P8 at 8); 30 fell off
    assert [(entry.name, entry.score) for entry in table] == [
        ("P7", 95), ("P2", 90), ("P10", 85), ("P5", 80), ("P1", 70), ("P3", 70), ("P8", 70),
        ("P4", 60), ("P0", 50), ("P6", 40)]
    assert store.db.execute("SELECT count(*) FROM high_scores WHERE song = 'neon-shuffle'"
                            ).fetchone()[0] == 10
    # a new 70 goes below the three earlier 70s; a score equal to the 10th does not enter
    assert store.high_score_rank("neon-shuffle", 70) == 8
    assert store.high_score_rank("neon-shuffle", 40) is None
    assert store.add_high_score("neon-shuffle", "LATE", 40, at[15]) is None
    assert store.add_high_score("neon-shuffle", "NEW", 70, at[16]) == 8
    table = store.high_scores("neon-shuffle")
    assert [entry.name for entry in table][4:8] == ["P1", "P3", "P8", "NEW"]
    assert table[-1].name == "P0"  # the 40 of P6 fell off
    assert store.high_scores("first-steps")[0].when == at[0]


def test_an_empty_list_takes_any_score_first(store):
    assert store.high_score_rank("thunder-stomp", 0.0) == 1
    assert store.add_high_score("thunder-stomp", "ME", 0.0, EVENING) == 1


# -- bookkeeping -----------------------------------------------------------------------------

def coin_at(store: Store, *times: datetime) -> None:
    for when in times:
        store.record_coin(when, one_more)


def test_coins_by_local_day_week_weekday_and_hour(store):
    coin_at(store, OPEN, OPEN, EVENING, LATE, AFTER_MIDNIGHT, NEXT_WEEK)
    # 23:59 counts on Wednesday and 00:01 on Thursday, in the venue's own time
    assert store.coins_by_day(AFTER_MIDNIGHT, days=3) == [
        (date(2026, 12, 15), 0), (date(2026, 12, 16), 4), (date(2026, 12, 17), 1)]
    assert store.coins_by_week(NEXT_WEEK, weeks=3) == [
        ("2026-W50", 0), ("2026-W51", 5), ("2026-W52", 1)]
    weekdays = store.coins_by_weekday()
    assert weekdays == [0, 0, 5, 1, 0, 0, 0]  # Wednesday 4 + next Wednesday 1; Thursday 1
    hours = store.coins_by_hour()
    assert len(hours) == 24 and hours[18] == 3 and hours[21] == 1 and hours[23] == 1 \
        and hours[0] == 1 and sum(hours) == 6
    assert store.coins_total() == 6


def test_the_day_is_the_venues_even_read_in_another_timezone(store):
    store.record_coin(LATE, one_more)  # 23:59 in the venue is 22:59 UTC, the same day
    tokyo = LATE.astimezone(timezone(timedelta(hours=9)))  # 07:59 Thursday in Tokyo
    assert store.coins_by_day(tokyo, days=2) == [(date(2026, 12, 16), 1),
                                                 (date(2026, 12, 17), 0)]


def test_the_week_list_crosses_the_new_year(store):
    new_year = datetime(2027, 1, 4, 12, 0, tzinfo=CET)  # Monday of 2027-W01
    coin_at(store, datetime(2026, 12, 31, 12, 0, tzinfo=CET), new_year)
    assert store.coins_by_week(new_year, weeks=2) == [("2026-W53", 1), ("2027-W01", 1)]


def test_plays_per_song(store):
    for song, score, stages in [("first-steps", 60.0, 1), ("neon-shuffle", 80.0, 2),
                                ("first-steps", 90.0, 1), ("first-steps", 75.0, 1)]:
        store.record_play(EVENING, song, score=score, grade="B", moment_score=score,
                          stages=stages, play_folder=f"20261216-213000-{song}")
    rows = store.plays_per_song()
    assert [(row.song, row.plays, row.stages, row.best_score) for row in rows] == [
        ("first-steps", 3, 3, 90.0), ("neon-shuffle", 1, 2, 80.0)]
    assert rows[0].mean_score == pytest.approx(75.0)
    with pytest.raises(StoreError, match="outside 0-100"):
        store.record_play(EVENING, "first-steps", score=101.0, grade="S", moment_score=0.0,
                          stages=1)


def test_clearing_the_bookkeeping_keeps_credits_high_scores_and_the_open_game(store):
    coin_at(store, OPEN, OPEN, EVENING)
    done = store.start_game(OPEN, mode="pay", stages=3,
                            pay=lambda b: Balance(b.credits - 1, b.coins))
    play = store.record_play(EVENING, "first-steps", score=88.0, grade="A", moment_score=80.0,
                             stages=1, game_id=done.game_id)
    store.add_high_score("first-steps", "ACE", 88.0, EVENING, play_id=play)
    store.end_game(done.game_id, EVENING)
    going = store.start_game(LATE, mode="pay", stages=3,
                             pay=lambda b: Balance(b.credits - 1, b.coins))
    assert store.balance() == Balance(1, 0)
    store.clear_bookkeeping(LATE)
    assert store.balance() == Balance(1, 0)
    assert store.coins_total() == 0 and store.plays_per_song() == []
    assert store.coins_by_hour() == [0] * 24
    assert [(entry.name, entry.score, entry.play_id)
            for entry in store.high_scores("first-steps")] == [("ACE", 88.0, None)]
    assert store.open_game() == going
    assert store.bookkeeping_since() == LATE
    assert store.integrity_check() == []
    coin_at(store, AFTER_MIDNIGHT)  # the ledger goes on from the carried balance
    assert store.balance() == Balance(2, 0) and store.integrity_check() == []


def test_errors_after_close_name_the_file(tmp_path):
    store = Store(tmp_path / "cabinet.sqlite")
    store.close()
    with pytest.raises(StoreError, match="closed"):
        store.balance()


def test_a_full_disk_is_a_clear_error_and_leaves_no_half_record(store):
    store.record_coin(OPEN, one_more)
    pages = store.db.execute("PRAGMA page_count").fetchone()[0]
    store.db.execute(f"PRAGMA max_page_count = {pages}")  # the file cannot grow: a full disk
    with pytest.raises(StoreError) as caught:
        for minute in range(10_000):
            store.record_coin(OPEN + timedelta(minutes=minute), one_more)
    assert "disk is full" in str(caught.value) and str(store.path) in str(caught.value)
    coins = store.coins_total()
    assert store.balance() == Balance(coins, 0) and store.integrity_check() == []


def test_a_damaged_file_is_a_store_error_not_a_crash(tmp_path):
    path = tmp_path / "cabinet.sqlite"
    with Store(path) as store:
        for minute in range(300):
            store.record_coin(OPEN + timedelta(minutes=minute), one_more)
        store.db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    data = bytearray(path.read_bytes())
    page = 4096
    data[2 * page:len(data)] = b"\xa5" * (len(data) - 2 * page)  # every page past the second
    path.write_bytes(bytes(data))
    try:
        with Store(path) as store:
            problems = store.integrity_check()
            assert problems  # opened: the check reports the damage
    except StoreError as error:  # or refused, naming the file
        assert str(path) in str(error)
