"""Access and content (issue 12, item 5): the operator menu opens only through the service key
(and its PIN when one is set), song import refuses what could reach outside the library or is
not what it claims to be, and nothing from a song package or a recording is ever executed or
unpickled."""

from __future__ import annotations

import os
import random
import re
from datetime import UTC, datetime
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from clonemotion.config import defaults, with_overrides
from clonemotion.errors import SongError
from clonemotion.game.cabinet import Cabinet, Purse
from clonemotion.game.credits import CreditRules, Credits
from clonemotion.game.headless import Dancer, DancerAtTheCabinet, Script
from clonemotion.game.machine import Action, Machine
from clonemotion.game.operator import PIN_TIMEOUT_S, Operator
from clonemotion.game.states import FLOW, NO_NAME, SCREENS
from clonemotion.game.store import Store
from clonemotion.songs import SongList
from clonemotion.songs.operator import add_song
from tests.songs_fixtures import SONG_TOML, make_song

ROOT = Path(__file__).resolve().parents[1]
EVENING = datetime(2026, 12, 16, 21, 0, tzinfo=UTC)
PLAYER_ACTIONS = tuple(action for action in Action if action is not Action.SERVICE)
TICK_S = 0.1  # the cabinet's clock in these runs: coarse, the flow does not need 60 Hz


def cabinet_machine(tmp_path: Path, **cabinet_settings) -> Machine:
    """A real Machine over two short songs, a real store, with the given [cabinet] settings."""
    library = tmp_path / "songs"
    library.mkdir()
    songs = SongList.load(library)
    for song_id in ("alpha", "bravo"):
        make_song(library, song_id)
        songs.add(song_id)
    songs.save()
    config = with_overrides(defaults(), {"cabinet": cabinet_settings}, "the test")
    store = Store(tmp_path / "cabinet.sqlite")
    purse = Purse(Credits(store, CreditRules.from_config(config)), epoch=EVENING)
    cabinet = Cabinet(config, library, [], purse)
    cabinet.reload_songs()
    assert len(cabinet.songs) == 2, cabinet.messages
    return Machine(cabinet, {**SCREENS, "operator": lambda: Operator(diagnose=lambda c: [])},
                   FLOW)


def press_at_random(machine: Machine, presses: int, seed: int) -> set[str]:
    """``presses`` random player buttons, random times apart, through the machine, with a
    dancer in front of the screens that watch; the screens seen. Fails at the first moment the
    operator menu is up."""
    rng = random.Random(seed)
    dancer = DancerAtTheCabinet(Script((), (Dancer(noise_m=0.0),), seed=seed))
    now = 0.0
    machine.begin(now)
    seen = {machine.state.name}
    for number in range(presses):
        action = rng.choice(PLAYER_ACTIONS)
        machine.action(action, now)
        assert machine.state.name != "operator", (number, action, machine.transitions[-3:])
        machine.view(now)  # every screen's view is made from what the press left
        for _ in range(rng.choice((1, 1, 2, 5, 30))):  # mostly quick presses, now and then a wait
            now += TICK_S
            machine.tick(now)
            if machine.watching:
                frame = dancer.frame(machine, now)
                if frame is not None:
                    machine.frame(frame, now)
            seen.add(machine.state.name)
            assert machine.state.name != "operator", (number, machine.transitions[-3:])
        if machine.transitions and machine.transitions[-1].target == "calibration":
            dancer.new_game()
    assert not any(t.target == "operator" for t in machine.transitions)
    return seen


@pytest.mark.parametrize("mode", ["pay", "free"])
def test_no_sequence_of_player_buttons_reaches_the_operator_menu(tmp_path, mode):
    machine = cabinet_machine(tmp_path, coin_mode=mode)
    seen = press_at_random(machine, 800, seed={"pay": 1, "free": 2}[mode])
    # The presses went through the whole game, not round one screen.
    assert {"attract", "calibration", "select", "play", "results", "game_over"} <= seen, seen
    machine.cabinet.credits.store.close()


def test_with_a_pin_the_service_key_alone_never_unlocks_the_menu(tmp_path):
    machine = cabinet_machine(tmp_path, service_pin="2580")
    machine.begin(0.0)
    now = 0.0
    for _ in range(200):
        now += 0.2
        machine.action(Action.SERVICE, now)
        machine.tick(now)
        assert machine.state.name == "operator"
        assert machine.view(now)["page"] == "pin"
    machine.tick(now + PIN_TIMEOUT_S)
    assert machine.state.name == "attract"
    machine.cabinet.credits.store.close()


def test_with_a_pin_random_buttons_after_the_service_key_never_unlock_it(tmp_path):
    """Every PIN entry a random hand makes is wrong (the PIN is chosen off the digits it can
    reach first), and each wrong one goes back to the attract loop."""
    machine = cabinet_machine(tmp_path, service_pin="9999")
    rng = random.Random(3)
    machine.begin(0.0)
    now = 0.0
    wrong = 0
    for _ in range(3000):
        now += 0.1
        if machine.state.name != "operator":
            machine.action(Action.SERVICE, now)
            continue
        operator = machine.state
        # The random hand never steps left and at most 8 times right per digit: not 9.
        if operator.pin_digit < 8 and rng.random() < 0.5:
            action = Action.RIGHT
        else:
            action = rng.choice((Action.SELECT, Action.START, Action.TEST, Action.BACK,
                                 Action.COIN))
        machine.action(action, now)
        if machine.state.name == "attract":
            wrong += 1
        else:
            assert machine.view(now)["page"] == "pin"
    assert wrong > 100
    machine.cabinet.credits.store.close()


def test_a_name_of_spaces_only_is_kept_as_a_name_the_store_takes(tmp_path):
    """Found by the random presses: a name entered as spaces was saved as "?", which the store
    refuses, and the cabinet crashed on the name entry screen."""
    machine = cabinet_machine(tmp_path)
    cabinet = machine.cabinet
    cabinet.song, cabinet.result = cabinet.songs[0], SimpleNamespace(score=42.0)
    entry = SCREENS["name_entry"]()
    entry.enter(cabinet, 0.0)
    entry.action(cabinet, Action.LEFT, 0.1)  # A -> the space at the alphabet's end
    assert entry.text == " "
    assert entry.action(cabinet, Action.START, 0.2) == "done"
    assert [e.name for e in cabinet.credits.store.high_scores(cabinet.song.id)] == [NO_NAME]
    cabinet.credits.store.close()


# --- song import ------------------------------------------------------------------------------

@pytest.fixture()
def library(tmp_path):
    folder = tmp_path / "songs"
    folder.mkdir()
    return folder


def untouched(library: Path) -> bool:
    return sorted(p.name for p in library.iterdir()) in ([], ["songlist.toml"])


@pytest.mark.parametrize("key, value", [
    ("music", "../../outside.wav"), ("music", "/etc/passwd.wav"), ("motion", "../motion.bvh"),
    ("motion", "sub/../../motion.bvh")])
def test_import_refuses_files_named_outside_the_song_folder(library, tmp_path, key, value):
    usb = tmp_path / "usb"
    shipped = f'{key} = "{key}.{"wav" if key == "music" else "bvh"}"'
    song = make_song(usb, toml=SONG_TOML.replace(shipped, f'{key} = "{value}"'))
    assert value in (song / "song.toml").read_text()
    # the file it names exists out there: only the path's place refuses it
    for outside in (usb / "motion.bvh", tmp_path / "outside.wav"):
        outside.write_bytes((song / ("music.wav" if outside.suffix == ".wav" else
                                     "motion.bvh")).read_bytes())
    with pytest.raises(SongError, match="inside the song's folder"):
        add_song(song, library, max_file_mb=5)
    assert untouched(library)


def test_import_refuses_a_linked_folder_pointing_outside(library, tmp_path):
    song = make_song(tmp_path / "usb")
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "key.txt").write_text("secret")
    (song / "extras").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    with pytest.raises(SongError, match="link that points outside"):
        add_song(song, library, max_file_mb=5)
    assert untouched(library)


def test_import_copies_a_link_inside_the_folder_as_a_file(library, tmp_path):
    song = make_song(tmp_path / "usb")
    (song / "music.wav").rename(song / "real.wav")
    (song / "music.wav").symlink_to("real.wav")
    add_song(song, library, max_file_mb=5)
    copied = library / "test-song" / "music.wav"
    assert copied.is_file() and not copied.is_symlink()


def test_import_refuses_an_oversize_music_file_before_copying_anything(library, tmp_path):
    song = make_song(tmp_path / "usb")
    with open(song / "music.wav", "ab") as music:
        music.truncate(3 * 1024 * 1024)
    with pytest.raises(SongError, match="more than the 2 MB"):
        add_song(song, library, max_file_mb=2)
    assert untouched(library)


@pytest.mark.parametrize("payload", [
    b"\x89PNG\r\n\x1a\n" + bytes(200),  # a picture
    b"#!/bin/sh\nrm -rf /\n",  # a script
    b"\x80\x04\x95" + bytes(64) + b".",  # a pickle
    b"OggS" + os.urandom(300),  # the right magic, nothing behind it
])
def test_import_refuses_music_that_is_not_audio(library, tmp_path, payload):
    song = make_song(tmp_path / "usb", toml=SONG_TOML.replace('"music.wav"', '"music.ogg"'))
    (song / "music.wav").unlink()
    (song / "music.ogg").write_bytes(payload)
    with pytest.raises(SongError, match="music"):
        add_song(song, library, max_file_mb=5)
    assert untouched(library)


# --- nothing executed, nothing unpickled ------------------------------------------------------

DANGEROUS = [
    (re.compile(r"\bimport\s+(c?pickle|dill|shelve|marshal|joblib)\b|\bfrom\s+(c?pickle|dill|"
                r"shelve|marshal|joblib)\s+import\b"), "a deserialiser that runs code"),
    (re.compile(r"(?<![\w.])(eval|exec)\s*\("), "eval/exec"),
    (re.compile(r"\byaml\.(unsafe_)?load\s*\("), "yaml.load (use yaml.safe_load)"),
    (re.compile(r"allow_pickle\s*=\s*True"), "np.load with allow_pickle=True"),
    (re.compile(r"\bpickle\.loads?\s*\("), "pickle.load"),
    (re.compile(r"\b(pd|pandas)\.read_pickle\s*\("), "read_pickle"),
    (re.compile(r"\bsubprocess\.[a-z_]+\([^)]*shell\s*=\s*True"), "a shell command"),
    (re.compile(r"\bos\.system\s*\("), "os.system"),
]


def dangerous_lines(text: str) -> list[str]:
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        code = line.split("#", 1)[0]
        for pattern, what in DANGEROUS:
            if pattern.search(code):
                found.append(f"{number}: {what}: {line.strip()}")
    return found


def test_the_check_finds_what_it_looks_for():
    samples = ["import pickle", "from pickle import loads", "x = eval(text)", "exec(code)",
               "yaml.load(f)", "np.load(path, allow_pickle=True)",
               "subprocess.run(cmd, shell=True)", "os.system(line)", "import marshal"]
    assert all(dangerous_lines(sample) for sample in samples)
    assert not dangerous_lines("np.load(path, allow_pickle=False)  # eval(x) in a comment")
    assert not dangerous_lines("self.evaluate(x); retrieval(y); model.eval_score(z)")


def test_nothing_in_the_game_executes_or_unpickles_what_it_reads():
    problems = []
    for path in sorted((ROOT / "clonemotion").rglob("*.py")):
        for line in dangerous_lines(path.read_text(encoding="utf-8")):
            problems.append(f"{path.relative_to(ROOT)}:{line}")
    assert problems == []


def test_the_song_cache_reads_arrays_without_pickles(tmp_path):
    """The one np.load in the game (the song cache) refuses an object array: a pickle in a
    cache file is never run."""
    cache = (ROOT / "clonemotion" / "songs" / "cache.py").read_text()
    assert "allow_pickle=False" in cache
    path = tmp_path / "evil.npz"
    np.savez(path, payload=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match="allow_pickle"), np.load(path, allow_pickle=False) as z:
        z["payload"]
