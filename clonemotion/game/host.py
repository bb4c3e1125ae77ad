"""Putting a cabinet together from its settings: the songs, the purse on its database, the
screens and their flow, and the recording of every play. The window host and the headless host
both start here."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

from clonemotion.atomicfile import remove_leftovers
from clonemotion.game.cabinet import Cabinet, Purse, enabled_songs, song_length_s
from clonemotion.game.credits import Credits
from clonemotion.game.gestures import Gestures
from clonemotion.game.machine import Machine
from clonemotion.game.playlog import write_play
from clonemotion.game.states import FLOW, SCREENS
from clonemotion.songs.library import SONG_LIST_FILE


def record_play(cabinet: Cabinet, now_s: float) -> None:
    """Keep a finished play: its folder in ``plays.folder`` (unless ``plays.record`` is off)
    and its line in the cabinet's database."""
    purse: Purse = cabinet.credits
    folder = None
    if cabinet.config["plays.record"]:
        folder = write_play(cabinet.config.path("plays.folder"), cabinet.song, cabinet.setup,
                            cabinet.session, purse.when(now_s)).name
    practice = cabinet.setup.start_s is not None or cabinet.setup.end_s is not None
    stages = 0 if practice else purse.stage_cost(song_length_s(cabinet.song))
    purse.record_play(cabinet.song.id, cabinet.session.finish(), stages, folder, now_s)


def open_cabinet(config, epoch: datetime, *, seed: int = 0, operator=None) -> Machine:
    """The cabinet the settings describe, ready to :meth:`~Machine.begin`. ``epoch`` is the
    wall-clock time of host time 0 (now, live; a script's start, headless); ``operator`` the
    operator menu's screen (the cabinet's own by default)."""
    if operator is None:
        from clonemotion.game.operator import Operator as operator
    folder = config.path("songs.folder")
    # what writes cut off by a power cut left beside the files the cabinet rewrites
    settings_file = Path(config.source) if getattr(config, "source", None) else None
    for written in (settings_file, folder / SONG_LIST_FILE):
        if written is not None and written.is_file():
            remove_leftovers(written)
    purse = Purse(Credits.open(config), epoch)
    problems: list[str] = []
    cabinet = Cabinet(config, folder, enabled_songs(folder, problems), purse, seed=seed,
                      record_play=record_play, messages=problems)
    machine = Machine(cabinet, {**SCREENS, "operator": operator}, FLOW)
    if config["input.gestures"]:
        machine.gestures = Gestures()
    return machine
