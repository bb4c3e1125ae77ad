"""The game: the play itself (:class:`Session`), its recording and replay, and the cabinet."""

from clonemotion.game.clock import FixedStepper, MusicClock
from clonemotion.game.session import PlaySetup, Session, SessionEvent, prepare_chart, prepare_play

__all__ = ["FixedStepper", "MusicClock", "PlaySetup", "Session", "SessionEvent",
           "prepare_chart", "prepare_play"]
