"""The cabinet's memory: coins, credits, games, plays, high scores and bookkeeping, in one SQLite
file that survives a restart or a power cut.

Durability. The file is in WAL mode with ``synchronous=FULL``: when a method that writes
returns, its record is on disk (the WAL is flushed on every commit), so a coin whose
:meth:`Store.record_coin` returned is never lost, not even to a power cut. Every record is one
transaction (``BEGIN IMMEDIATE`` ... ``COMMIT``): a coin and the credit it buys are written
together or not at all.

Money is an append-only **ledger**. Each row is one event (a coin banked, a service credit, a
game paid for, a carried balance after the bookkeeping was cleared) with its change and the
balance after it: ``credits`` (whole credits) and ``coins`` (coins towards the next credit).
The balance is the last row's. A coin row points at its coin, a start row at its game, so
every credit can be traced to the coins that bought it (:meth:`Store.integrity_check` checks
that the running sums add up).

Time is an argument: every method that records something takes ``now``, a timezone-aware
:class:`datetime.datetime` (the live host passes ``datetime.now().astimezone()``, the headless
host its simulated evening). A record keeps its POSIX time and its local wall-clock day, ISO
week, weekday and hour as they were where it happened, so the bookkeeping by day and hour
does not depend on the timezone of whoever reads it later. The store reads no clock.

The schema has a version; opening an older file migrates it in order (each step one
transaction), a newer file is refused. Every error a person can cause (a missing or read-only
folder, a file that is not a database, a database another program holds locked, a full disk)
is a :class:`~clonemotion.errors.StoreError` that names the file and says what to do.
"""

from __future__ import annotations

import functools
import re
import sqlite3
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, date, datetime, timedelta
from pathlib import Path
from typing import Any

from clonemotion.errors import StoreError

TOP_SCORES = 10
"""High scores the machine keeps per song."""

NAME_CHARACTERS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 "
"""What a high-score name is made of (the name entry's alphabet); 1 to 4 of them."""
NAME_LENGTH = 4

_NAME = re.compile(r"[A-Z0-9 ]{1,4}")

_WHEN = ("t_s REAL NOT NULL, local TEXT NOT NULL, day TEXT NOT NULL, week TEXT NOT NULL, "
         "weekday INTEGER NOT NULL CHECK (weekday BETWEEN 1 AND 7), "
         "hour INTEGER NOT NULL CHECK (hour BETWEEN 0 AND 23)")

# Each migration is a list of statements run in one transaction with its version bump; the
# list only ever grows (never edit a step that has shipped: add one).
MIGRATIONS: tuple[tuple[str, ...], ...] = (
    # 1: the coin box
    (
        "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
        f"CREATE TABLE coins (id INTEGER PRIMARY KEY, {_WHEN}, source TEXT NOT NULL, "
        "banked INTEGER NOT NULL CHECK (banked IN (0, 1)))",
        "CREATE TABLE games (id INTEGER PRIMARY KEY, t_s REAL NOT NULL, mode TEXT NOT NULL, "
        "stages INTEGER CHECK (stages IS NULL OR stages > 0), "
        "stages_used INTEGER NOT NULL DEFAULT 0 CHECK (stages_used >= 0), "
        "songs INTEGER NOT NULL DEFAULT 0 CHECK (songs >= 0), ended_t_s REAL)",
        "CREATE TABLE ledger (id INTEGER PRIMARY KEY, t_s REAL NOT NULL, "
        "kind TEXT NOT NULL CHECK (kind IN ('coin', 'service', 'start', 'carry')), "
        "coin_id INTEGER UNIQUE REFERENCES coins(id), "
        "game_id INTEGER UNIQUE REFERENCES games(id), "
        "credits_delta INTEGER NOT NULL, coins_delta INTEGER NOT NULL, "
        "credits INTEGER NOT NULL CHECK (credits >= 0), "
        "coins INTEGER NOT NULL CHECK (coins >= 0), "
        "CHECK ((kind = 'coin') = (coin_id IS NOT NULL)), "
        "CHECK ((kind = 'start') = (game_id IS NOT NULL)))",
        "CREATE INDEX coins_day ON coins(day)",
    ),
    # 2: plays and the machine's high scores
    (
        f"CREATE TABLE plays (id INTEGER PRIMARY KEY, {_WHEN}, "
        "game_id INTEGER REFERENCES games(id) ON DELETE SET NULL, song TEXT NOT NULL, "
        "score REAL NOT NULL CHECK (score BETWEEN 0 AND 100), grade TEXT NOT NULL, "
        "moment_score REAL NOT NULL, stages INTEGER NOT NULL CHECK (stages >= 0), "
        "play_folder TEXT)",
        "CREATE INDEX plays_song ON plays(song)",
        "CREATE TABLE high_scores (id INTEGER PRIMARY KEY, song TEXT NOT NULL, "
        "name TEXT NOT NULL CHECK (length(name) BETWEEN 1 AND 4), "
        "score REAL NOT NULL, t_s REAL NOT NULL, local TEXT NOT NULL, "
        "play_id INTEGER REFERENCES plays(id) ON DELETE SET NULL)",
        "CREATE INDEX high_scores_rank ON high_scores(song, score DESC, t_s, id)",
    ),
)
SCHEMA_VERSION = len(MIGRATIONS)


@dataclass(frozen=True)
class Balance:
    """Money held: whole ``credits`` and ``coins`` towards the next one."""

    credits: int = 0
    coins: int = 0


@dataclass(frozen=True)
class CoinRecord:
    """A coin written: its row, whether it bought anything (``banked``) and the balance after."""

    coin_id: int
    banked: bool
    balance: Balance


@dataclass(frozen=True)
class GameRecord:
    """A game: ``stages`` None is unlimited (event mode); ``ended`` None while it goes on."""

    game_id: int
    started: datetime
    mode: str
    stages: int | None
    stages_used: int
    songs: int
    ended: datetime | None = None

    @property
    def stages_left(self) -> int | None:
        return None if self.stages is None else max(0, self.stages - self.stages_used)


@dataclass(frozen=True)
class HighScore:
    rank: int
    song: str
    name: str
    score: float
    when: datetime
    play_id: int | None


@dataclass(frozen=True)
class SongPlays:
    song: str
    plays: int
    stages: int
    best_score: float
    mean_score: float


def check_name(name: str) -> str:
    """A high-score name as kept: 1 to 4 of A-Z, 0-9 and space, trailing spaces (unused slots
    of the name entry) dropped. Anything else is a :class:`StoreError`."""
    if not isinstance(name, str):
        raise StoreError(None, f"a high-score name must be text, not {name!r}")
    kept = name.rstrip(" ")
    if not _NAME.fullmatch(kept) or not kept.strip():
        raise StoreError(None, f"high-score name {name!r} is not allowed",
                         hint="1 to 4 characters from A-Z, 0-9 and space, not all spaces")
    return kept


def _moment(now: datetime) -> tuple[float, str, str, str, int, int]:
    """POSIX seconds and the local calendar fields of an aware datetime."""
    if not isinstance(now, datetime) or now.utcoffset() is None:
        raise TypeError(f"now must be a timezone-aware datetime, not {now!r} "
                        "(pass datetime.now().astimezone())")
    year, week, weekday = now.isocalendar()
    return (now.timestamp(), now.isoformat(), now.date().isoformat(), f"{year}-W{week:02d}",
            weekday, now.hour)


def _when(t_s: float, local: str | None = None) -> datetime:
    if local is not None:
        return datetime.fromisoformat(local)
    return datetime.fromtimestamp(t_s, UTC)


def _week_label(day: date) -> str:
    year, week, _ = day.isocalendar()
    return f"{year}-W{week:02d}"


def _explain(path: Path, error: sqlite3.Error) -> StoreError:
    text = str(error)
    lowered = text.lower()
    if "locked" in lowered or "busy" in lowered:
        return StoreError(path, f"the database is locked by another program ({text})",
                          hint="close the other clonemotion or sqlite3 that has it open, "
                               "then try again")
    if "not a database" in lowered or "malformed" in lowered or "encrypted" in lowered:
        return StoreError(path, f"is not a cabinet database or is damaged ({text})",
                          hint="point [cabinet] database at another file, or move this one "
                               "away; a new one is made on the next start")
    if "readonly" in lowered or "read-only" in lowered or "unable to open" in lowered \
            or "permission" in lowered:
        return StoreError(path, f"cannot be opened for writing ({text})",
                          hint="the file and its folder must be writable by the game (the "
                               "database keeps -wal and -shm files beside it)")
    if "full" in lowered:
        return StoreError(path, f"the disk is full ({text})",
                          hint="free some space (old plays can go: clonemotion plays clear)")
    if "i/o" in lowered:
        return StoreError(path, f"the disk failed to read or write ({text})",
                          hint="check the disk; keep the database on a local disk")
    return StoreError(path, f"database error: {text}")


def _guarded(method: Callable) -> Callable:
    """Turn sqlite3's errors into StoreErrors that name the file."""

    @functools.wraps(method)
    def wrapper(self: Store, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except sqlite3.Error as error:
            raise _explain(self.path, error) from error

    return wrapper


class Store:
    """The cabinet's SQLite database. One instance per process; not shared between threads.

    ``timeout_s`` is how long a write waits for another program's lock before it is refused.
    """

    def __init__(self, path: str | Path, *, timeout_s: float = 5.0) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise StoreError(self.path, "is a folder", hint="name a file, such as "
                                                            "cabinet.sqlite")
        if not self.path.parent.is_dir():
            raise StoreError(self.path, f"the folder {self.path.parent} does not exist",
                             hint="create it, or set [cabinet] database to a file in an "
                                  "existing folder")
        self._db: sqlite3.Connection | None = None
        try:
            self._db = sqlite3.connect(self.path, timeout=timeout_s, isolation_level=None)
            self._db.execute("PRAGMA foreign_keys = ON")
            mode = self._db.execute("PRAGMA journal_mode = WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise StoreError(self.path, f"cannot use a write-ahead log (journal {mode})",
                                 hint="keep the database on a local disk")
            self._db.execute("PRAGMA synchronous = FULL")
            self._migrate()
        except sqlite3.Error as error:
            self.close()
            raise _explain(self.path, error) from error
        except StoreError:
            self.close()
            raise

    # -- lifetime ----------------------------------------------------------------------------

    def close(self) -> None:
        if self._db is not None:
            self._db.close()
            self._db = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def db(self) -> sqlite3.Connection:
        if self._db is None:
            raise StoreError(self.path, "the database is closed")
        return self._db

    def _transaction(self) -> _Transaction:
        return _Transaction(self.db)

    # -- schema ------------------------------------------------------------------------------

    def _version(self) -> int:
        tables = {row[0] for row in self.db.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "schema_version" not in tables:
            if tables:
                raise StoreError(self.path, "holds tables that are not the cabinet's "
                                            f"({', '.join(sorted(tables))})",
                                 hint="it belongs to another program: set [cabinet] database "
                                      "to a file of its own")
            return 0
        row = self.db.execute("SELECT version FROM schema_version").fetchone()
        if row is None or not isinstance(row[0], int):
            raise StoreError(self.path, "has no readable schema version",
                             hint="move the file away; a new one is made on the next start")
        return row[0]

    def _migrate(self) -> None:
        version = self._version()
        if version > SCHEMA_VERSION:
            raise StoreError(self.path, f"was written by a newer CloneMotion (schema version "
                                        f"{version}; this one knows up to {SCHEMA_VERSION})",
                             hint="update CloneMotion, or point [cabinet] database at "
                                  "another file")
        for target in range(version + 1, SCHEMA_VERSION + 1):
            with self._transaction() as db:
                if target == 1:
                    db.execute("CREATE TABLE schema_version (version INTEGER NOT NULL)")
                    db.execute("INSERT INTO schema_version VALUES (0)")
                for statement in MIGRATIONS[target - 1]:
                    db.execute(statement)
                db.execute("UPDATE schema_version SET version = ?", (target,))

    @property
    @_guarded
    def schema_version(self) -> int:
        return self._version()

    @_guarded
    def integrity_check(self) -> list[str]:
        """Problems found (empty when all is well): SQLite's own page check, foreign keys, and
        the ledger's running sums against the balances it records."""
        problems = [row[0] for row in self.db.execute("PRAGMA integrity_check")
                    if row[0] != "ok"]
        for table, rowid, parent, _ in self.db.execute("PRAGMA foreign_key_check"):
            problems.append(f"{table} row {rowid} points at a missing {parent} row")
        credits = coins = 0
        for row_id, kind, d_credits, d_coins, after_credits, after_coins in self.db.execute(
                "SELECT id, kind, credits_delta, coins_delta, credits, coins FROM ledger "
                "ORDER BY id"):
            if kind == "carry":
                credits, coins = 0, 0
            credits, coins = credits + d_credits, coins + d_coins
            if (credits, coins) != (after_credits, after_coins):
                problems.append(f"ledger row {row_id} ({kind}) says {after_credits} credits "
                                f"{after_coins} coins; its changes add up to {credits} and "
                                f"{coins}")
                credits, coins = after_credits, after_coins
        unbanked = self.db.execute(
            "SELECT count(*) FROM coins JOIN ledger ON ledger.coin_id = coins.id "
            "WHERE coins.banked = 0").fetchone()[0]
        if unbanked:
            problems.append(f"{unbanked} coin(s) marked not banked have a ledger row")
        missing = self.db.execute(
            "SELECT count(*) FROM coins LEFT JOIN ledger ON ledger.coin_id = coins.id "
            "WHERE coins.banked = 1 AND ledger.id IS NULL").fetchone()[0]
        if missing:
            problems.append(f"{missing} banked coin(s) have no ledger row")
        return problems

    # -- money -------------------------------------------------------------------------------

    @_guarded
    def balance(self) -> Balance:
        return self._balance(self.db)

    @staticmethod
    def _balance(db: sqlite3.Connection) -> Balance:
        row = db.execute("SELECT credits, coins FROM ledger ORDER BY id DESC LIMIT 1"
                         ).fetchone()
        return Balance() if row is None else Balance(row[0], row[1])

    @staticmethod
    def _append(db: sqlite3.Connection, t_s: float, kind: str, old: Balance, new: Balance, *,
                coin_id: int | None = None, game_id: int | None = None) -> None:
        db.execute("INSERT INTO ledger (t_s, kind, coin_id, game_id, credits_delta, "
                   "coins_delta, credits, coins) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                   (t_s, kind, coin_id, game_id, new.credits - old.credits,
                    new.coins - old.coins, new.credits, new.coins))

    @_guarded
    def record_coin(self, now: datetime, bank: Callable[[Balance], Balance | None], *,
                    source: str = "coin") -> CoinRecord:
        """Write a coin and what it buys in one transaction; on return it is on disk.

        ``bank`` turns the balance before the coin into the balance after it, or None when
        the coin buys nothing (free play, credits at their maximum): the coin is still kept
        for the bookkeeping.
        """
        when = _moment(now)
        with self._transaction() as db:
            old = self._balance(db)
            new = bank(old)
            cursor = db.execute(
                "INSERT INTO coins (t_s, local, day, week, weekday, hour, source, banked) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?)", (*when, source, int(new is not None)))
            coin_id = cursor.lastrowid
            if new is not None:
                self._append(db, when[0], "coin", old, new, coin_id=coin_id)
        return CoinRecord(coin_id, new is not None, old if new is None else new)

    @_guarded
    def record_service_credit(self, now: datetime, change: Callable[[Balance], Balance | None]
                              ) -> Balance:
        """A credit the operator gives from the service menu (no coin; kept apart in the
        ledger). ``change`` as for :meth:`record_coin`."""
        t_s = _moment(now)[0]
        with self._transaction() as db:
            old = self._balance(db)
            new = change(old)
            if new is not None:
                self._append(db, t_s, "service", old, new)
        return old if new is None else new

    # -- games -------------------------------------------------------------------------------

    @_guarded
    def start_game(self, now: datetime, *, mode: str, stages: int | None,
                   pay: Callable[[Balance], Balance | None] | None) -> GameRecord:
        """Begin a game of ``stages`` (None: unlimited), paid by ``pay`` (the balance after the
        credit is taken, or None when there is not enough; None for a free game). A game
        still open is ended first, in the same transaction. Raises :class:`StoreError` when
        the balance does not pay for it (nothing is written then)."""
        t_s = _moment(now)[0]
        with self._transaction() as db:
            db.execute("UPDATE games SET ended_t_s = ? WHERE ended_t_s IS NULL", (t_s,))
            old = self._balance(db)
            new = pay(old) if pay is not None else old
            if new is None:
                raise StoreError(self.path, f"no credit to start a game ({old.credits} "
                                            f"credits, {old.coins} coins)",
                                 hint="insert a coin")
            game_id = db.execute("INSERT INTO games (t_s, mode, stages) VALUES (?, ?, ?)",
                                 (t_s, mode, stages)).lastrowid
            if pay is not None:
                self._append(db, t_s, "start", old, new, game_id=game_id)
        return GameRecord(game_id, _when(t_s), mode, stages, 0, 0)

    @_guarded
    def charge_stages(self, game_id: int, stages: int, now: datetime) -> GameRecord:
        """One more song in the game, costing ``stages``."""
        _moment(now)
        with self._transaction() as db:
            changed = db.execute("UPDATE games SET stages_used = stages_used + ?, "
                                 "songs = songs + 1 WHERE id = ? AND ended_t_s IS NULL",
                                 (stages, game_id)).rowcount
        if not changed:
            raise StoreError(self.path, f"game {game_id} is not open")
        return self.game(game_id)

    @_guarded
    def end_game(self, game_id: int, now: datetime) -> None:
        t_s = _moment(now)[0]
        with self._transaction() as db:
            db.execute("UPDATE games SET ended_t_s = ? WHERE id = ? AND ended_t_s IS NULL",
                       (t_s, game_id))

    @_guarded
    def game(self, game_id: int) -> GameRecord:
        row = self.db.execute("SELECT id, t_s, mode, stages, stages_used, songs, ended_t_s "
                              "FROM games WHERE id = ?", (game_id,)).fetchone()
        if row is None:
            raise StoreError(self.path, f"there is no game {game_id}")
        return _game(row)

    @_guarded
    def open_game(self) -> GameRecord | None:
        """The game going on (one that a restart or power cut interrupted), if any."""
        row = self.db.execute("SELECT id, t_s, mode, stages, stages_used, songs, ended_t_s "
                              "FROM games WHERE ended_t_s IS NULL ORDER BY id DESC LIMIT 1"
                              ).fetchone()
        return None if row is None else _game(row)

    # -- plays and high scores ---------------------------------------------------------------

    @_guarded
    def record_play(self, now: datetime, song: str, *, score: float, grade: str,
                    moment_score: float, stages: int, play_folder: str | None = None,
                    game_id: int | None = None) -> int:
        """A finished play (score 0-100); returns its id (for :meth:`add_high_score`)."""
        if not 0.0 <= score <= 100.0:
            raise StoreError(self.path, f"score {score} of {song!r} is outside 0-100")
        with self._transaction() as db:
            return db.execute(
                "INSERT INTO plays (t_s, local, day, week, weekday, hour, game_id, song, score, "
                "grade, moment_score, stages, play_folder) VALUES "
                "(?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (*_moment(now), game_id, song, float(score), grade, float(moment_score),
                 stages, play_folder)).lastrowid

    @_guarded
    def high_scores(self, song: str) -> list[HighScore]:
        """The machine's top scores of a song, best first; a tie is ordered by who was first."""
        rows = self.db.execute("SELECT song, name, score, t_s, local, play_id FROM high_scores "
                               "WHERE song = ? ORDER BY score DESC, t_s, id LIMIT ?",
                               (song, TOP_SCORES)).fetchall()
        return [HighScore(rank, song_, name, score, _when(t_s, local), play_id)
                for rank, (song_, name, score, t_s, local, play_id) in enumerate(rows, 1)]

    @_guarded
    def high_score_rank(self, song: str, score: float) -> int | None:
        """The place (1 = best) a new ``score`` would take on the song's list, or None when it
        does not make the top 10. An equal score already there keeps its place above it."""
        better = self.db.execute("SELECT count(*) FROM high_scores WHERE song = ? AND "
                                 "score >= ?", (song, float(score))).fetchone()[0]
        return better + 1 if better < TOP_SCORES else None

    @_guarded
    def add_high_score(self, song: str, name: str, score: float, now: datetime, *,
                       play_id: int | None = None) -> int | None:
        """Enter a score on the song's list; returns its place, or None when it did not make
        the top 10 (nothing is kept then). The list keeps its 10 best."""
        name = check_name(name)
        t_s, local = _moment(now)[:2]
        with self._transaction() as db:
            better = db.execute("SELECT count(*) FROM high_scores WHERE song = ? AND "
                                "score >= ?", (song, float(score))).fetchone()[0]
            if better >= TOP_SCORES:
                return None
            db.execute("INSERT INTO high_scores (song, name, score, t_s, local, play_id) "
                       "VALUES (?, ?, ?, ?, ?, ?)", (song, name, float(score), t_s, local,
                                                     play_id))
            db.execute("DELETE FROM high_scores WHERE song = ? AND id NOT IN (SELECT id FROM "
                       "high_scores WHERE song = ? ORDER BY score DESC, t_s, id LIMIT ?)",
                       (song, song, TOP_SCORES))
        return better + 1

    # -- bookkeeping -------------------------------------------------------------------------

    @_guarded
    def coins_total(self) -> int:
        return self.db.execute("SELECT count(*) FROM coins").fetchone()[0]

    @_guarded
    def coins_by_day(self, now: datetime, days: int = 7) -> list[tuple[date, int]]:
        """Coins on each of the last ``days`` local days up to ``now``'s, oldest first (days
        without coins too)."""
        last = now.date()
        wanted = [last - timedelta(days=back) for back in range(days - 1, -1, -1)]
        counts = dict(self.db.execute(
            "SELECT day, count(*) FROM coins WHERE day >= ? GROUP BY day",
            (wanted[0].isoformat(),)).fetchall()) if wanted else {}
        return [(day, counts.get(day.isoformat(), 0)) for day in wanted]

    @_guarded
    def coins_by_week(self, now: datetime, weeks: int = 8) -> list[tuple[str, int]]:
        """Coins in each of the last ``weeks`` ISO weeks up to ``now``'s ('2026-W51'), oldest
        first."""
        monday = now.date() - timedelta(days=now.date().weekday())
        wanted = [_week_label(monday - timedelta(weeks=back))
                  for back in range(weeks - 1, -1, -1)]
        counts = dict(self.db.execute("SELECT week, count(*) FROM coins GROUP BY week"
                                      ).fetchall())
        return [(week, counts.get(week, 0)) for week in wanted]

    @_guarded
    def coins_by_weekday(self) -> list[int]:
        """Coins on each weekday since the bookkeeping began, Monday first (7 numbers)."""
        counts = dict(self.db.execute("SELECT weekday, count(*) FROM coins GROUP BY weekday"
                                      ).fetchall())
        return [counts.get(day, 0) for day in range(1, 8)]

    @_guarded
    def coins_by_hour(self) -> list[int]:
        """Coins in each local hour of the day since the bookkeeping began (24 numbers)."""
        counts = dict(self.db.execute("SELECT hour, count(*) FROM coins GROUP BY hour"
                                      ).fetchall())
        return [counts.get(hour, 0) for hour in range(24)]

    @_guarded
    def plays_per_song(self) -> list[SongPlays]:
        """Plays of each song since the bookkeeping began, most played first."""
        rows = self.db.execute("SELECT song, count(*), sum(stages), max(score), avg(score) "
                               "FROM plays GROUP BY song ORDER BY count(*) DESC, song"
                               ).fetchall()
        return [SongPlays(song, plays, stages, best, mean)
                for song, plays, stages, best, mean in rows]

    @_guarded
    def bookkeeping_since(self) -> datetime | None:
        """When the bookkeeping was last cleared (None: never)."""
        row = self.db.execute("SELECT value FROM meta WHERE key = 'bookkeeping_since'"
                              ).fetchone()
        return None if row is None else datetime.fromisoformat(row[0])

    @_guarded
    def clear_bookkeeping(self, now: datetime) -> None:
        """Forget coins, plays and finished games; keep the credits held (carried over in one
        ledger row), the game going on, and the high scores."""
        t_s, local = _moment(now)[:2]
        with self._transaction() as db:
            held = self._balance(db)
            db.execute("DELETE FROM ledger")
            self._append(db, t_s, "carry", Balance(), held)
            db.execute("DELETE FROM plays")
            db.execute("DELETE FROM coins")
            db.execute("DELETE FROM games WHERE ended_t_s IS NOT NULL")
            db.execute("INSERT INTO meta (key, value) VALUES ('bookkeeping_since', ?) "
                       "ON CONFLICT (key) DO UPDATE SET value = excluded.value", (local,))


def _game(row: tuple) -> GameRecord:
    game_id, t_s, mode, stages, used, songs, ended = row
    return GameRecord(game_id, _when(t_s), mode, stages, used, songs,
                      None if ended is None else _when(ended))


class _Transaction:
    """``BEGIN IMMEDIATE`` on entry (the write lock up front, so a transaction never fails
    half-way for want of it), ``COMMIT`` on success, ``ROLLBACK`` on any error (unless SQLite
    has rolled back itself, as it does on a full disk)."""

    def __init__(self, db: sqlite3.Connection) -> None:
        self.db = db

    def __enter__(self) -> sqlite3.Connection:
        self.db.execute("BEGIN IMMEDIATE")
        return self.db

    def __exit__(self, kind: type | None, *exc: object) -> None:
        if kind is None:
            try:
                self.db.execute("COMMIT")
            except sqlite3.Error:
                self._rollback()
                raise
        else:
            self._rollback()

    def _rollback(self) -> None:
        if self.db.in_transaction:  # SQLite has already rolled back after some errors
            try:
                self.db.execute("ROLLBACK")
            except sqlite3.Error:
                pass  # the error that brought us here is the one to report
