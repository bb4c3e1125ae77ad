"""Marker input: what the trackers say about the player, as :class:`MarkerFrame` objects."""

from clonemotion.tracking.c3d import (
    MarkerRecording,
    read_c3d_points,
    read_marker_c3d,
    write_marker_c3d,
)
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.gapfill import fill_gaps
from clonemotion.tracking.labeling import LabeledSource, Labeler, LabelingOptions
from clonemotion.tracking.registry import SOURCE_NAMES, make_source, open_source
from clonemotion.tracking.replay import ReplaySource
from clonemotion.tracking.synthetic import SyntheticSource, perform

__all__ = ["MarkerFrame", "SOURCE_NAMES", "make_source", "open_source",
           "LabeledSource", "Labeler", "LabelingOptions", "MarkerRecording", "ReplaySource",
           "SyntheticSource", "fill_gaps", "perform", "read_c3d_points", "read_marker_c3d",
           "write_marker_c3d"]
