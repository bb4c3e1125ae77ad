"""Replaying a marker recording (C3D) as a marker source: at the recorded pace, or as fast as
the game can take it (headless replay, CI).

A recording's sample ``k`` carries its recording time ``t_s[k]`` (from 0). Paced, it is due
``t_s[k]`` seconds after :meth:`ReplaySource.open` on the injected clock, and each poll returns
the samples that have come due; not paced, each poll returns every remaining sample, or up to
``chunk`` of them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from clonemotion.errors import MarkerFileError, TrackerError
from clonemotion.tracking.c3d import MarkerMap, MarkerRecording, read_marker_c3d
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import StatusEvent


class ReplaySource:
    """A :class:`~clonemotion.tracking.source.MarkerSource` over a :class:`MarkerRecording` or
    a C3D file (read at :meth:`open` with ``marker_map`` and ``up``, see
    :func:`~clonemotion.tracking.c3d.read_marker_c3d`). ``paced`` (the default) stands in for
    a live tracker; not paced is for headless replay."""

    def __init__(self, recording_or_path: MarkerRecording | str | Path, *, paced: bool = True,
                 clock: Callable[[], float] = time.monotonic, chunk: int | None = None,
                 marker_map: MarkerMap | None = None, up: str | None = None,
                 name: str | None = None) -> None:
        if chunk is not None and chunk < 1:
            raise ValueError(f"chunk must be at least 1, got {chunk}")
        self._recording = (recording_or_path if isinstance(recording_or_path, MarkerRecording)
                           else None)
        self._path = None if self._recording is not None else Path(recording_or_path)
        self._marker_map = marker_map
        self._up = up
        self.paced = paced
        self._clock = clock
        self._chunk = chunk
        where = self._path or (self._recording.path if self._recording else None)
        self.name = name or f"replay of {where.name if where else 'a recording'}"
        self._next = 0
        self._opened_at: float | None = None

    @property
    def recording(self) -> MarkerRecording | None:
        """The recording played (None until a file has been opened)."""
        return self._recording

    @property
    def finished(self) -> bool:
        """True once every sample has been delivered."""
        return self._recording is not None and self._next >= self._recording.frame_count

    def open(self) -> None:
        """Start playing from the first sample; a file that cannot be used raises
        :class:`TrackerError` naming it."""
        if self._recording is None:
            assert self._path is not None
            try:
                self._recording = read_marker_c3d(self._path, self._marker_map,
                                                  self._up)  # type: ignore[arg-type]
            except MarkerFileError as error:
                raise TrackerError(f"cannot replay: {error}") from error
        self._next = 0
        self._opened_at = self._clock()

    def poll(self) -> list[MarkerFrame | StatusEvent]:
        recording = self._recording
        if self._opened_at is None or recording is None:
            return []
        if self.finished:
            return []
        if self.paced:
            elapsed = self._clock() - self._opened_at
            stop = int(np.searchsorted(recording.t_s, elapsed + 1e-9, side="right"))
        else:
            stop = recording.frame_count
        if self._chunk is not None:
            stop = min(stop, self._next + self._chunk)
        start, self._next = self._next, max(self._next, stop)
        return [recording.frame(k) for k in range(start, self._next)]

    def close(self) -> None:
        self._opened_at = None
