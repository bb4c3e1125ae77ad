"""What the cabinet's screens share: the settings, the songs on offer, the credits, the player
at the machine, the song being played and its result. No window, no device, no clock."""

from __future__ import annotations

import random
import warnings
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

from clonemotion.body.calibrate import BodyCalibration
from clonemotion.errors import CloneMotionError
from clonemotion.evaluate import Chart, EvaluationSettings, Result
from clonemotion.game.credits import Credits
from clonemotion.game.session import PlaySetup, Session, prepare_play
from clonemotion.motion import Motion
from clonemotion.songs import Song, SongList, load_song

NOTICE_S = 4.0  # how long something the cabinet says stays on the screen
NOTICES_SHOWN = 3


def enabled_songs(folder: Path, problems: list[str] | None = None) -> list[Song]:
    """The songs the list offers, in its order, checked with their media. A song that does not
    load is left off the wheel, and what is wrong with it added to ``problems`` (without a list
    to add it to, the error is raised)."""
    songs = []
    for song_id in SongList.load(folder).ids(enabled_only=True):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                songs.append(load_song(folder / song_id))
        except CloneMotionError as error:
            if problems is None:
                raise
            problems.append(f"{song_id} is not offered: {error}")
    return songs


def song_length_s(song: Song) -> float:
    """How long a song plays: to the end of its dance (or of its music, if longer)."""
    dance = song.offset_s + (song.motion_duration_s or 0.0)
    return max(dance, song.music_duration_s or 0.0)


class Purse:
    """The screens' view of the coins, the game and the high scores: the cabinet's
    :class:`~clonemotion.game.credits.Credits` and :class:`~clonemotion.game.store.Store`,
    with the screens' times (seconds on the host's clock) turned into the wall-clock times the
    store keeps: ``epoch`` is the wall-clock time of host time 0."""

    def __init__(self, credits: Credits, epoch: datetime) -> None:
        if epoch.tzinfo is None:
            raise ValueError("the purse's epoch must be an aware datetime (datetime.now()"
                             ".astimezone())")
        self.credits = credits
        self.store = credits.store
        self.epoch = epoch
        self.play_id: int | None = None

    def when(self, now_s: float) -> datetime:
        return self.epoch + timedelta(seconds=now_s)

    def insert_coin(self, now_s: float) -> str:
        inserted = self.credits.insert_coin(self.when(now_s))
        return inserted.state.text if inserted.banked else "coin counted (it buys nothing now)"

    def display(self) -> str:
        return self.credits.state().text

    def can_start(self) -> bool:
        return self.credits.can_start_game()

    def start_game(self, now_s: float) -> None:
        self.credits.start_game(self.when(now_s))

    def stage_cost(self, length_s: float) -> int:
        return self.credits.stage_cost(length_s)

    def can_play(self, length_s: float) -> bool:
        return self.credits.can_play(length_s)

    def play_song(self, length_s: float, now_s: float) -> None:
        self.credits.play_song(length_s, self.when(now_s))

    @property
    def stages_left(self) -> int | None:
        """Stages left (None: unlimited, event mode)."""
        return self.credits.stages_left

    def has_stages(self) -> bool:
        left = self.credits.stages_left
        return left is None or left > 0

    def end_game(self, now_s: float) -> None:
        self.credits.end_game(self.when(now_s))

    def record_play(self, song_id: str, result: Result, stages: int, folder: str | None,
                    now_s: float) -> None:
        game = self.credits.game
        self.play_id = self.store.record_play(
            self.when(now_s), song_id, score=result.score, grade=result.grade,
            moment_score=result.moment_score, stages=stages, play_folder=folder,
            game_id=game.game_id if game is not None else None)

    def high_score_rank(self, song_id: str, score: float) -> int | None:
        return self.store.high_score_rank(song_id, score)

    def top_scores(self, song_id: str, count: int) -> list[tuple[str, float]]:
        """The song's best ``count`` (name, score), best first."""
        return [(entry.name, entry.score) for entry in self.store.high_scores(song_id)[:count]]

    def add_high_score(self, song_id: str, name: str, score: float, now_s: float) -> None:
        self.store.add_high_score(song_id, name, score, self.when(now_s), play_id=self.play_id)


@dataclass
class Cabinet:
    """The shared state of the screens. ``credits`` keeps the coins, credits and stages and
    the high scores (a :class:`Purse`); ``record_play`` is called with each finished play (the
    host records it). ``messages`` is everything the cabinet said, in order; what the screens
    say with :meth:`say` is also shown for ``NOTICE_S`` (:meth:`notices`)."""

    config: Any
    songs_folder: Path
    songs: list[Song]
    credits: Any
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
    _said: list[tuple[float, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)

    def say(self, text: str, now_s: float) -> None:
        """Tell the player (or the operator) something, on the screen for a while (said again,
        it stays on for longer rather than twice)."""
        if not text:
            return
        self.messages.append(text)
        self._said = [(t_s, said) for t_s, said in self._said
                      if now_s - t_s < NOTICE_S and said != text]
        self._said.append((now_s, text))

    def notices(self, now_s: float) -> list[str]:
        """What was said in the last ``NOTICE_S``, the newest last."""
        return [text for t_s, text in self._said if 0.0 <= now_s - t_s < NOTICE_S][
            -NOTICES_SHOWN:]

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
        """Read the song list again; a broken song is left off and said so in ``messages``."""
        self.songs = enabled_songs(self.songs_folder, self.messages)
