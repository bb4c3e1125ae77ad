"""What every marker source looks like to the game: open, poll what has arrived, close.

A source never raises into the game once it is open: a device that disappears, a corrupt
report or a lost packet becomes a :class:`StatusEvent` (or a counted drop), and the source
keeps trying. Only :meth:`MarkerSource.open` may raise, with a
:class:`~clonemotion.errors.TrackerError` that tells the operator what to check.

Sources that see unlabelled points (passive blobs) deliver :class:`PointCloud` samples to the
labeling, which turns them into :class:`~clonemotion.tracking.frame.MarkerFrame` objects; sources
that know marker identities deliver ``MarkerFrame`` objects directly.
"""

from __future__ import annotations

import enum
import queue
import threading
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from clonemotion.tracking.frame import MarkerFrame


class SourceStatus(enum.Enum):
    CONNECTED = "connected"
    LOST = "lost"
    RECONNECTING = "reconnecting"
    CLOSED = "closed"


@dataclass(frozen=True)
class StatusEvent:
    """A change in a source's connection; ``detail`` is a line an operator can act on."""

    t_s: float
    status: SourceStatus
    detail: str = ""


@dataclass(frozen=True)
class PointCloud:
    """Unlabelled 3D points of one sample, metres in the world frame, ``(n, 3)``.

    ``marker_ids`` holds the device's own id for each point, or -1 where it has none.
    """

    t_s: float
    points_m: np.ndarray
    marker_ids: np.ndarray
    source_t_s: float = float("nan")
    sequence: int = -1


@runtime_checkable
class MarkerSource(Protocol):
    """A live or recorded stream of marker samples, polled by the game once per step."""

    name: str

    def open(self) -> None: ...

    def poll(self) -> list[MarkerFrame | StatusEvent]:
        """Everything that arrived since the last poll, in time order; never blocks long."""
        ...

    def close(self) -> None: ...


class Mailbox:
    """What a device's reader thread hands to the game's ``poll()``: first in, first out,
    bounded (when the game stops polling, the oldest samples go first: ``limit``), with an
    event for callers that wait."""

    def __init__(self, limit: int = 4096) -> None:
        self.limit = limit
        self._queue: queue.Queue = queue.Queue()
        self._arrived = threading.Event()

    def put(self, item) -> None:
        if self._queue.qsize() >= self.limit:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                pass
        self._queue.put(item)
        self._arrived.set()

    def drain(self) -> list:
        """Everything waiting, in order."""
        self._arrived.clear()
        items = []
        while True:
            try:
                items.append(self._queue.get_nowait())
            except queue.Empty:
                return items

    def wait(self, timeout_s: float) -> bool:
        """Block until something arrived (or ``timeout_s`` passed); True when it did."""
        return self._arrived.wait(timeout_s) or not self._queue.empty()
