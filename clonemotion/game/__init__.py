"""The game: the play itself (:class:`Session`), its recording and replay, and the cabinet."""

from clonemotion.game.session import PlaySetup, Session, SessionEvent, prepare_chart

__all__ = ["PlaySetup", "Session", "SessionEvent", "prepare_chart"]
