"""Marker input: what the trackers say about the player, as :class:`MarkerFrame` objects."""

from clonemotion.tracking.frame import MarkerFrame

__all__ = ["MarkerFrame"]
