"""What the cabinet's screens share: the settings, the songs on offer, the credits, the player
at the machine, the song being played and its result. No window, no device, no clock."""

from __future__ import annotations

import random
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from clonemotion.body.calibrate import BodyCalibration
from clonemotion.evaluate import Chart, EvaluationSettings, Result
from clonemotion.game.session import PlaySetup, Session, prepare_play
from clonemotion.motion import Motion
from clonemotion.songs import Song, SongList, load_song


def enabled_songs(folder: Path) -> list[Song]:
    """The songs the list offers, in its order, checked with their media."""
    songs = []
    for song_id in SongList.load(folder).ids(enabled_only=True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            songs.append(load_song(folder / song_id))
    return songs


def song_length_s(song: Song) -> float:
    """How long a song plays: to the end of its dance (or of its music, if longer)."""
    dance = song.offset_s + (song.motion_duration_s or 0.0)
    return max(dance, song.music_duration_s or 0.0)


@dataclass
class Cabinet:
    """The shared state of the screens. ``credits`` keeps the coins, credits and stages and
    ``scores`` the high scores (:mod:`clonemotion.game.credits`, :mod:`clonemotion.game.store`);
    ``record_play`` is called with each finished play (the host records it)."""

    config: Any
    songs_folder: Path
    songs: list[Song]
    credits: Any
    scores: Any
    seed: int = 0
    record_play: Any = None
    rng: random.Random = field(init=False)
    player: BodyCalibration | None = None
    song: Song | None = None
    setup: PlaySetup | None = None
    session: Session | None = None
    result: Result | None = None
    high_score_rank: int | None = None
    names: list[str] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    _charts: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)

    @property
    def settings(self) -> EvaluationSettings:
        return EvaluationSettings.from_config(self.config)

    def prepared(self, song: Song, calibration: BodyCalibration) -> tuple[Motion, Chart]:
        """The song's dance on this player and its chart, made once per song and player."""
        key = (song.id, calibration)
        if key not in self._charts:
            self._charts = {k: v for k, v in self._charts.items() if k[1] == calibration}
            self._charts[key] = prepare_play(song, calibration)
        return self._charts[key]

    def reload_songs(self) -> None:
        self.songs = enabled_songs(self.songs_folder)
