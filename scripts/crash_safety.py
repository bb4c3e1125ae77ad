"""Crash safety of everything the cabinet writes: a writer process records coins and games
(the credits), plays (the bookkeeping) and high scores in the SQLite store, edits the song list
(:class:`clonemotion.songs.SongList`, as the operator's song commands do) and changes settings
(:func:`clonemotion.game.operator.change_settings`, as the operator menu does), in a random
mix, printing one flushed line after each write returns; it is killed with SIGKILL at random
moments (``scripts/power_cut.py``'s :func:`kill_at_random`) and started again on the same
files. After each kill:

- ``songs/songlist.toml`` and ``config.toml`` are exactly the version of the last write that
  returned, or the version the write under way would have made — byte for byte: the versions
  are worked out here by making the same edits to a copy (the edits are a function of the
  run's seed and their number only), and each file is a valid song list / settings file;

and at the end (and every ``--check-every`` kills):

- SQLite's integrity check, the foreign keys and the ledger's sums are ok, no coin, game or
  play whose call returned is missing, and no credit exists without its coins
  (power_cut.check);
- every high score whose call returned is on its song's list, or ten scores at least as good
  are.

The writers are forked from one process that imported the game once (a fresh interpreter a
run would spend seconds importing scipy for the settings code); each is killed as a whole
process, mid-instruction. Run, for the long version::

    .venv/bin/python scripts/crash_safety.py --kills 200 --seed 7

It prints ``name: value unit`` lines and exits 1 on any problem. The tests run 20 kills.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from datetime import datetime, timedelta, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SONG_IDS = ("alpha", "bravo", "charlie", "delta", "echo", "foxtrot")
START = datetime(2026, 12, 16, 18, 0, tzinfo=timezone(timedelta(hours=1)))
WRITES = ("coin", "coin", "game", "play", "score", "songlist", "settings")
SONGLIST_HEADER = "# The venue's song list: this comment must survive every edit.\n"


def _power_cut():
    spec = importlib.util.spec_from_file_location("power_cut", ROOT / "scripts" / "power_cut.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("power_cut", module)
    spec.loader.exec_module(module)
    return module


POWER_CUT = _power_cut()


# --- the edits, the same in the writer and in the check ---------------------------------------

def songlist_edit(seed: int, number: int):
    """The ``number``-th song-list edit of the run ``seed``: a function of a SongList (any
    state of the list takes it: the ids are always all there)."""
    rng = random.Random(seed * 7919 + number)
    song_id = rng.choice(SONG_IDS)
    if rng.random() < 0.5:
        position = rng.randint(1, len(SONG_IDS))
        return lambda songs: songs.move(song_id, position)
    enabled = rng.random() < 0.6
    return lambda songs: songs.set_enabled(song_id, enabled)


def settings_change(seed: int, number: int) -> dict:
    """The ``number``-th settings change of the run ``seed`` (values the menu itself sets)."""
    rng = random.Random(seed * 104729 + number)
    return rng.choice([
        {"plays.offset_ms": rng.randrange(-300, 301, 5)},
        {"cabinet.coin_mode": rng.choice(["pay", "free", "home"])},
        {"cabinet.coins_per_credit": rng.randint(1, 16)},
        {"evaluation.judge_window_s": rng.choice([0.15, 0.2, 0.25])},
        {"cabinet.songs_per_credit": rng.randint(1, 5), "cabinet.event_mode":
         rng.random() < 0.3},
    ])


def _settings_api():
    from clonemotion.config import load_config
    from clonemotion.game.operator import change_settings

    return load_config, change_settings


def _songlist_api():
    from clonemotion.songs import SongList

    return SongList


# --- the writer ------------------------------------------------------------------------------

def write_forever(folder: Path, seed: int) -> None:
    """The writer (never returns; it is killed): one line after each write has returned."""
    Store, Credits, rules = POWER_CUT._light_imports()
    load_config, change_settings = _settings_api()
    SongList = _songlist_api()
    rng = random.Random(seed)
    store = Store(folder / "cabinet.sqlite")
    credits = Credits(store, rules)
    config = load_config(folder / "config.toml")
    now = START + timedelta(minutes=seed % 100_000)
    list_edits = settings_changes = 0
    play_id = None
    parent = os.getppid()
    POWER_CUT.say("ready")
    for _ in range(100_000):  # a writer whose killer went away stops by itself
        if os.getppid() != parent:
            break
        now += timedelta(seconds=1)
        write = rng.choice(WRITES)
        if write == "coin":
            POWER_CUT.say(f"coin {credits.insert_coin(now).coin_id}")
        elif write == "game" and credits.can_start_game():
            POWER_CUT.say(f"game {credits.start_game(now).game_id}")
        elif write == "play":
            song = rng.choice(SONG_IDS)
            score = round(rng.uniform(0.0, 100.0), 1)
            play_id = store.record_play(now, song, score=score, grade="B", moment_score=score,
                                        stages=1)
            POWER_CUT.say(f"play {play_id}")
        elif write == "score":
            song = rng.choice(SONG_IDS)
            score = round(rng.uniform(0.0, 100.0), 1)
            name = rng.choice(["ACE", "BO", "ZED", "K 9", "ANON"])
            place = store.add_high_score(song, name, score, now, play_id=play_id)
            POWER_CUT.say(f"score {song} {score!r} {name.replace(' ', '_')} {place}")
        elif write == "songlist":
            songs = SongList.load(folder / "songs")
            songlist_edit(seed, list_edits)(songs)
            songs.save()
            POWER_CUT.say(f"songlist {list_edits}")
            list_edits += 1
        elif write == "settings":
            config = change_settings(config, settings_change(seed, settings_changes))
            POWER_CUT.say(f"settings {settings_changes}")
            settings_changes += 1
    os._exit(0)


class ForkedWriter:
    """A writer forked from the :func:`zygote` (see :class:`power_cut.Writer`)."""

    def __init__(self, zygote, seed: int) -> None:
        self.zygote = zygote
        zygote.stdin.write(f"{seed}\n")
        zygote.stdin.flush()
        answer = zygote.stdout.readline()
        if not answer.startswith("pid "):
            raise RuntimeError(f"the writers' parent answered {answer!r}")
        self.pid = int(answer.split()[1])

    def readline(self) -> str:
        return self.zygote.stdout.readline()

    def kill(self) -> None:
        os.kill(self.pid, signal.SIGKILL)

    def rest(self) -> str:
        lines = []
        while True:
            line = self.zygote.stdout.readline()
            if not line:
                raise RuntimeError("the writers' parent died")
            if line.startswith("ended "):
                status = int(line.split()[1])
                if status != -signal.SIGKILL:
                    raise RuntimeError(f"the writer ended by itself ({status})")
                return "".join(lines)
            lines.append(line)

    def startup_failed(self) -> str:
        self.kill()
        self.rest()
        return "(see the writers' parent's stderr)"


def zygote(folder: Path) -> None:
    """Import once, then fork a writer for each seed read from stdin; after each writer dies
    say how (``ended -9``). Stdout is the writers' and this process's, one line at a time."""
    POWER_CUT._light_imports()
    _settings_api()
    _songlist_api()
    for line in sys.stdin:
        seed = int(line)
        sys.stdout.flush()
        pid = os.fork()
        if pid == 0:
            try:
                write_forever(folder, seed)
            except BaseException:
                traceback.print_exc()
            finally:
                os._exit(1)
        POWER_CUT.say(f"pid {pid}")
        _, status = os.waitpid(pid, 0)
        code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
        POWER_CUT.say(f"ended {code}")


# --- the check -------------------------------------------------------------------------------

def prepare(folder: Path) -> None:
    """The files the writers work on: a song library of six songs with a commented list, the
    project's commented config.toml, a fresh store."""
    songs = folder / "songs"
    for song_id in SONG_IDS:
        (songs / song_id).mkdir(parents=True, exist_ok=True)
        (songs / song_id / "song.toml").write_text(f'title = "{song_id}"\n')
    (songs / "songlist.toml").write_text(SONGLIST_HEADER + "".join(
        f'\n[[song]]\nid = "{song_id}"\nenabled = true\n' for song_id in SONG_IDS))
    shutil.copy(ROOT / "config.toml", folder / "config.toml")


class Versions:
    """The versions a file goes through in one run: ``version(k)`` is the text after the
    run's first ``k`` edits, made by the same code on a copy."""

    def __init__(self, first: str, apply, scratch: Path) -> None:
        self.texts = [first]
        self.apply, self.scratch = apply, scratch

    def version(self, count: int) -> str:
        while len(self.texts) <= count:
            self.texts.append(self.apply(self.texts[-1], len(self.texts) - 1))
        return self.texts[count]


def check_run(folder: Path, seed: int, lines: list[str], scratch: Path,
              first_list: str, first_settings: str) -> list[str]:
    """The song list and the settings after a killed run are the old or the new version."""
    SongList = _songlist_api()
    load_config, change_settings = _settings_api()
    problems = []

    def edit_list(text: str, number: int) -> str:
        (scratch / "songs" / "songlist.toml").write_text(text)
        songs = SongList.load(scratch / "songs")
        songlist_edit(seed, number)(songs)
        return songs.text()

    def edit_settings(text: str, number: int) -> str:
        path = scratch / "config.toml"
        path.write_text(text)
        change_settings(load_config(path), settings_change(seed, number))
        return path.read_text()

    for name, path, first, apply in (
            ("songlist", folder / "songs" / "songlist.toml", first_list, edit_list),
            ("settings", folder / "config.toml", first_settings, edit_settings)):
        done = sum(1 for line in lines if line.startswith(f"{name} "))
        versions = Versions(first, apply, scratch)
        text = path.read_text(encoding="utf-8")
        if text not in (versions.version(done), versions.version(done + 1)):
            problems.append(f"{path.name} after run {seed} is neither version {done} (the last "
                            f"write that returned) nor {done + 1}")
    try:
        load_config(folder / "config.toml")
        SongList.load(folder / "songs").ids()
    except Exception as error:  # a torn file: say what
        problems.append(f"run {seed}: {error}")
    if not (folder / "songs" / "songlist.toml").read_text().startswith(SONGLIST_HEADER):
        problems.append(f"run {seed}: the song list lost its comment")
    return problems


def check_scores(path: Path, scores: list[tuple[str, float]]) -> list[str]:
    """Every high score whose call returned with a place is still on its song's list, or ten
    at least as good are."""
    Store, _, _ = POWER_CUT._light_imports()
    problems = []
    with Store(path) as store:
        tables = {song: [(e.name, e.score) for e in store.high_scores(song)] for song in SONG_IDS}
    for song, score, name in scores:
        table = tables[song]
        if (name, score) not in table and sum(s >= score for _, s in table) < 10:
            problems.append(f"high score {name} {score} of {song} returned but is missing")
    return problems


def soak(folder: Path, kills: int, seed: int, *, max_delay_s: float = 0.08,
         check_every: int = 50) -> dict:
    """Kill ``kills`` writers at random moments; what was checked (``problems`` empty if
    ok) and how much was written."""
    folder = Path(folder)
    prepare(folder)
    scratch = folder / "scratch"
    prepare(scratch)
    environment = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    parent = subprocess.Popen(
        [sys.executable, __file__, "--zygote", str(folder)], stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, text=True, env=environment)
    coins: set[int] = set()
    games: set[int] = set()
    plays: set[int] = set()
    scores: list[tuple[str, float, str]] = []
    problems: list[str] = []
    counts = dict.fromkeys(("coin", "game", "play", "score", "songlist", "settings"), 0)
    seeds = [seed * 1_000_003 + kill for kill in range(kills)]
    firsts: list[tuple[str, str]] = []

    def start(kill: int) -> ForkedWriter:
        firsts.append(((folder / "songs" / "songlist.toml").read_text(),
                       (folder / "config.toml").read_text()))
        return ForkedWriter(parent, seeds[kill])

    def each_run(kill: int, lines: list[str]) -> None:
        for line in lines:
            kind, *words = line.split()
            counts[kind] += 1
            if kind == "coin":
                coins.add(int(words[0]))
            elif kind == "game":
                games.add(int(words[0]))
            elif kind == "play":
                plays.add(int(words[0]))
            elif kind == "score" and words[3] != "None":
                scores.append((words[0], float(words[1]), words[2].replace("_", " ")))
        problems.extend(check_run(folder, seeds[kill], lines, scratch, *firsts[kill]))
        if (kill + 1) % check_every == 0 or kill + 1 == kills:
            problems.extend(database_problems())

    def database_problems() -> list[str]:
        found = POWER_CUT.check(folder / "cabinet.sqlite", coins, games)["problems"]
        Store, _, _ = POWER_CUT._light_imports()
        with Store(folder / "cabinet.sqlite") as store:
            stored = {row[0] for row in store.db.execute("SELECT id FROM plays")}
        lost = sorted(plays - stored)
        if lost:
            found.append(f"{len(lost)} play(s) returned but missing: {lost[:10]}")
        return found + check_scores(folder / "cabinet.sqlite", scores)

    try:
        runs = POWER_CUT.kill_at_random(start, kills, seed, max_delay_s=max_delay_s,
                                        lines_before=8, on_run=each_run)
    finally:
        parent.stdin.close()
        parent.wait(timeout=30)
    leftovers = [p.name for p in list(folder.glob(".*.tmp")) + list(
        (folder / "songs").glob(".*.tmp"))]
    return {"kills": len(runs), "writes": counts, "leftover_temporary_files": len(leftovers),
            "problems": list(dict.fromkeys(problems))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--folder", type=Path, help="work here (default: a temporary folder)")
    parser.add_argument("--zygote", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.zygote is not None:
        zygote(args.zygote)
        return 0
    with tempfile.TemporaryDirectory() as temporary:
        folder = args.folder or Path(temporary)
        started = time.perf_counter()
        report = soak(folder, args.kills, args.seed)
        elapsed = time.perf_counter() - started
    print(f"crash_kills: {report['kills']} x")
    for kind, count in report["writes"].items():
        print(f"crash_writes_{kind}: {count} x")
    print(f"crash_leftover_temporary_files: {report['leftover_temporary_files']} x")
    print(f"crash_problems: {len(report['problems'])} x")
    print(f"crash_wall_time: {elapsed:.1f} s")
    for problem in report["problems"]:
        print(f"  {problem}")
    return 1 if report["problems"] else 0


if __name__ == "__main__":
    sys.exit(main())
