"""Power cuts on the coin box: a child process inserts coins (and starts games when it has a
credit) in a loop, printing one flushed line after each call returns; this process kills it
with SIGKILL at random moments, starts it again on the same database, and at the end checks
that

- SQLite's integrity check, the foreign keys and the ledger's running sums are all ok,
- every coin and every game whose call had returned is in the database,
- no credit exists without its coins: banked coins = coins per credit x (credits held +
  games paid) + coins towards the next credit.

A SIGKILL stops the process at any instruction, between a coin and its credit included; it
does not cut the disk's power (the page cache survives), which ``synchronous=FULL`` is there
for. :func:`kill_at_random` is the killing itself, shared with ``scripts/crash_safety.py``
(every file the cabinet writes). ``tests/test_game_credits.py`` runs 50 kills; run more here:

    .venv/bin/python scripts/power_cut.py --kills 200 --seed 7
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
import types
from datetime import datetime, timedelta, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COINS_PER_CREDIT = 2
START = datetime(2026, 12, 16, 18, 0, tzinfo=timezone(timedelta(hours=1)))


def _light_imports():
    """The store and the credits without ``clonemotion.game``'s package init, which imports
    the Session (numpy, scipy: a second a start, fifty times)."""
    sys.path.insert(0, str(ROOT))
    import clonemotion

    if "clonemotion.game" not in sys.modules:
        package = types.ModuleType("clonemotion.game")
        package.__path__ = [str(Path(clonemotion.__file__).parent / "game")]
        sys.modules["clonemotion.game"] = package
    from clonemotion.game.credits import CoinMode, CreditRules, Credits
    from clonemotion.game.store import Store

    rules = CreditRules(CoinMode.PAY, coins_per_credit=COINS_PER_CREDIT, max_credits=100)
    return Store, Credits, rules


def say(line: str) -> None:
    """One line to the killer in one write: a SIGKILL cannot leave half of it, even with
    PYTHONUNBUFFERED set (print then writes the text and the newline apart)."""
    os.write(sys.stdout.fileno(), f"{line}\n".encode())


def child(path: Path, seed: int) -> None:
    Store, Credits, rules = _light_imports()
    rng = random.Random(seed)
    credits = Credits(Store(path), rules)
    now = START + timedelta(minutes=seed % 100_000)
    say("ready")
    while True:
        now += timedelta(seconds=1)
        inserted = credits.insert_coin(now)
        say(f"coin {inserted.coin_id}")
        if rng.random() < 0.5 and credits.can_start_game():
            game = credits.start_game(now)
            say(f"game {game.game_id}")


class Writer:
    """A writer process under test, as :func:`kill_at_random` needs it: its stdout lines, its
    pid, and what it wrote before it died. This one is ``python THIS_SCRIPT --child``."""

    def __init__(self, argv: list[str]) -> None:
        self.process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True)

    def readline(self) -> str:
        return self.process.stdout.readline()

    def kill(self) -> None:
        self.process.send_signal(signal.SIGKILL)

    def rest(self) -> str:
        """Everything it printed after what was read, once it is dead; raises if it ended by
        itself rather than by the kill."""
        output, errors = self.process.communicate()
        if self.process.returncode != -signal.SIGKILL:
            raise RuntimeError(f"the child ended by itself ({self.process.returncode}): "
                               f"{errors}")
        return output

    def startup_failed(self) -> str:
        self.process.kill()
        return self.process.stderr.read()


def kill_at_random(start, kills: int, seed: int, *, max_delay_s: float = 0.04,
                   lines_before: int = 0, on_run=None) -> list[list[str]]:
    """Start a writer ``kills`` times (``start(kill)`` gives a :class:`Writer`-like object that
    prints ``ready`` and then one flushed line per committed write), SIGKILL it at a random
    moment — one run in ten while it starts up and opens its files, the others up to
    ``max_delay_s`` after ``ready`` (and after up to ``lines_before`` lines, so that each run
    writes something however slow the machine) — and return each run's complete lines (a line
    cut off by the kill is not one: that write's call had not returned). ``on_run(kill, lines)`` is
    called after each run, before the next starts (to check the files the kill left)."""
    rng = random.Random(seed)
    runs = []
    for kill in range(kills):
        writer = start(kill)
        lines = []
        if kill % 10 == 9:  # now and then while it starts up and opens the database
            time.sleep(rng.uniform(0.0, 0.15))
        else:
            ready = writer.readline()
            if ready != "ready\n":
                raise RuntimeError(f"the child did not start: {ready!r} "
                                   f"{writer.startup_failed()}")
            lines += [writer.readline()[:-1] for _ in range(rng.randint(0, lines_before))]
            time.sleep(rng.uniform(0.0, max_delay_s))
        writer.kill()
        output = writer.rest()
        lines += [line[:-1] for line in output.splitlines(keepends=True) if line.endswith("\n")]
        runs.append([line for line in lines if line != "ready"])
        if on_run is not None:
            on_run(kill, runs[-1])
    return runs


def soak(folder: Path, kills: int, seed: int, *, max_delay_s: float = 0.04) -> dict:
    """Kill the child ``kills`` times; returns what was checked (``problems`` empty if ok)."""
    path = Path(folder) / "cabinet.sqlite"
    coins: set[int] = set()
    games: set[int] = set()

    def start(kill: int) -> Writer:
        return Writer([sys.executable, __file__, "--child", str(path),
                       "--seed", str(seed * 1_000_003 + kill)])

    for lines in kill_at_random(start, kills, seed, max_delay_s=max_delay_s):
        for line in lines:
            kind, _, number = line.partition(" ")
            if kind == "coin":
                coins.add(int(number))
            elif kind == "game":
                games.add(int(number))
    return check(path, coins, games) | {"kills": kills}


def check(path: Path, coins: set[int], games: set[int]) -> dict:
    Store, _, _ = _light_imports()
    with Store(path) as store:
        problems = store.integrity_check()
        db = store.db
        stored_coins = {row[0] for row in db.execute("SELECT id FROM coins")}
        banked = db.execute("SELECT count(*) FROM coins WHERE banked = 1").fetchone()[0]
        stored_games = {row[0] for row in db.execute("SELECT id FROM games")}
        paid = db.execute("SELECT count(*) FROM ledger WHERE kind = 'start'").fetchone()[0]
        unpaid = db.execute("SELECT count(*) FROM games LEFT JOIN ledger ON ledger.game_id = "
                            "games.id WHERE ledger.id IS NULL").fetchone()[0]
        balance = store.balance()
    lost_coins = sorted(coins - stored_coins)
    lost_games = sorted(games - stored_games)
    if lost_coins:
        problems.append(f"{len(lost_coins)} coin(s) returned but missing: {lost_coins[:10]}")
    if lost_games:
        problems.append(f"{len(lost_games)} game(s) returned but missing: {lost_games[:10]}")
    if unpaid:
        problems.append(f"{unpaid} game(s) without their credit taken")
    held = COINS_PER_CREDIT * (balance.credits + paid) + balance.coins
    if held != banked:
        problems.append(f"{banked} banked coins but the credits account for {held}")
    return {"coins_returned": len(coins), "coins_stored": len(stored_coins),
            "games_returned": len(games), "games_stored": len(stored_games),
            "banked_coins": banked, "credits": balance.credits, "coins": balance.coins,
            "problems": problems}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--folder", type=Path, help="keep the database here (default: a "
                                                    "temporary folder)")
    parser.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.child, args.seed)
        return 0
    with tempfile.TemporaryDirectory() as temporary:
        folder = args.folder or Path(temporary)
        started = time.perf_counter()
        report = soak(folder, args.kills, args.seed)
        report["elapsed_s"] = round(time.perf_counter() - started, 1)
    print(json.dumps(report, indent=2))
    return 1 if report["problems"] else 0


if __name__ == "__main__":
    sys.exit(main())
