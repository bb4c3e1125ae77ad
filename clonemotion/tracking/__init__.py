"""Marker input: what the trackers say about the player, as :class:`MarkerFrame` objects."""

from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.registry import SOURCE_NAMES, make_source, open_source

__all__ = ["MarkerFrame", "SOURCE_NAMES", "make_source", "open_source"]
