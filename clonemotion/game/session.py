"""One play of a song: tracker frames in, flashes and warnings out, a Result at the end.

The :class:`Session` is the one object live play and replay both drive (DESIGN, "The core is
pure"): it reads no clock, opens no device and draws nothing. Its time is the music time each
:class:`~clonemotion.tracking.frame.MarkerFrame` carries (the host has already applied the clock
and the latency offset). It never raises on what a tracker does: a frame older than the last
one is dropped and counted, a marker not seen (or only predicted by the labeling:
``estimated``) is unseen, and a marker lost for ``LOST_AFTER_S`` gives a warning once (and
another when it is back).

What the Session takes in is rounded to what a recording keeps (positions and times as 32-bit
floats, as C3D stores them), so that replaying the recording of a play gives the same Result,
bit for bit.

A session may cover only part of the song (practice: ``start_s``..``end_s``); its key postures
and its evaluation are then those of that part (the rest of the song is simply not seen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from clonemotion.body.bodyfile import as_recorded
from clonemotion.body.calibrate import BodyCalibration
from clonemotion.body.placement import place_markers
from clonemotion.errors import EvaluationError
from clonemotion.evaluate import (
    Advice,
    Chart,
    EvaluationSettings,
    MomentJudge,
    Result,
    build_chart,
    evaluate_performance,
)
from clonemotion.evaluate.score import Curves
from clonemotion.kinematics.markers import MARKER_WORDS, MARKERS
from clonemotion.motion import Motion
from clonemotion.retarget import retarget
from clonemotion.songs import Song
from clonemotion.songs.derived import reference_motion, song_contacts
from clonemotion.tracking.frame import MarkerFrame

LOST_AFTER_S = 0.5


@dataclass(frozen=True)
class PlaySetup:
    """Everything besides the frames that shapes a play's result; recorded with every play."""

    song_id: str
    calibration: BodyCalibration
    settings: EvaluationSettings = EvaluationSettings()
    start_s: float | None = None
    end_s: float | None = None
    speed: float = 1.0
    offset_ms: float = 0.0

    def __post_init__(self) -> None:
        # The play uses the calibration as its recording will keep it (see as_recorded).
        object.__setattr__(self, "calibration", as_recorded(self.calibration))


@dataclass(frozen=True)
class SessionEvent:
    """Something to show: ``kind`` is "flash" (a judged marker at a key posture: ``joint``,
    ``tier`` name, ``text``), "key" (a key posture's time was reached: ``key_index``), "lost"
    or "found" (a marker the tracker stopped or started seeing again: ``joint``, ``text``)."""

    kind: str
    t_s: float
    joint: str | None = None
    tier: str | None = None
    text: str = ""
    key_index: int = -1


def prepare_play(song: Song, calibration: BodyCalibration) -> tuple[Motion, Chart]:
    """The song's dance retargeted onto this player's body, and its chart with the player's
    markers where they wear them."""
    reference = reference_motion(song)
    motion = retarget(reference, calibration.body, song_contacts(song, reference)).motion
    markers = place_markers(motion.skeleton, motion.positions_m, calibration.offsets)
    chart = build_chart(motion, offset_s=song.offset_s, labels=song.labels, markers_m=markers)
    return motion, chart


def prepare_chart(song: Song, calibration: BodyCalibration) -> Chart:
    """The song's chart for this player (see :func:`prepare_play`)."""
    return prepare_play(song, calibration)[1]


class Session:
    """A play in progress. ``feed`` frames in time order; ``finish`` once, at the end."""

    def __init__(self, chart: Chart, *, settings: EvaluationSettings | None = None,
                 start_s: float | None = None, end_s: float | None = None) -> None:
        self.settings = settings or EvaluationSettings()
        self.start_s = -np.inf if start_s is None else float(start_s)
        self.end_s = np.inf if end_s is None else float(end_s)
        if self.end_s <= self.start_s:
            raise EvaluationError(f"a session from {start_s} s to {end_s} s covers no time")
        keys = tuple(key for key in chart.keys if self.start_s <= key.t_s <= self.end_s)
        self.chart = replace(chart, keys=keys)
        self._judge = MomentJudge(self.chart, self.settings.judge_window_s)
        self._times: list[float] = []
        self._positions: list[np.ndarray] = []
        self._visible: list[np.ndarray] = []
        self._last_t = -np.inf
        self._next_key = 0
        self._last_seen: list[float | None] = [None] * len(MARKERS)
        self._lost = [False] * len(MARKERS)
        self.late_frames = 0
        self.result: Result | None = None

    @property
    def frames(self) -> int:
        return len(self._times)

    @property
    def moment_score(self) -> float:
        return self._judge.moment_score

    @property
    def flashes(self) -> tuple:
        """The judgements made so far, in time order (each key's once its window has closed)."""
        return tuple(self._judge.flashes)

    def latest(self) -> MarkerFrame | None:
        """The last frame taken (music time; NaN where not seen), or None before the first."""
        if not self._times:
            return None
        return MarkerFrame(self._times[-1], self._positions[-1], self._visible[-1])

    def recorded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The frames the session took, as it took them: times ``(F,)``, markers ``(F, 5, 3)``
        (NaN where not seen), visibility ``(F, 5)``."""
        if not self._times:
            return np.empty(0), np.empty((0, len(MARKERS), 3)), np.empty((0, len(MARKERS)), bool)
        return np.array(self._times), np.stack(self._positions), np.stack(self._visible)

    def feed(self, frame: MarkerFrame) -> list[SessionEvent]:
        """Take one tracker frame; return what happened at its time."""
        t_s = float(np.float32(frame.t_s))  # as a recording keeps it
        if not math.isfinite(t_s) or t_s <= self._last_t or self.result is not None:
            self.late_frames += 1
            return []
        self._last_t = t_s
        if not self.start_s <= t_s <= self.end_s:
            return []
        positions = np.asarray(frame.positions_m).astype(np.float32).astype(np.float64)
        # A marker the tracker only predicted (``estimated``) was not seen: it is not judged.
        visible = np.asarray(frame.visible, dtype=bool) & ~np.asarray(frame.estimated, bool) \
            & np.isfinite(positions).all(axis=1)
        positions[~visible] = np.nan
        self._times.append(t_s)
        self._positions.append(positions)
        self._visible.append(visible)
        events = [SessionEvent("flash", flash.t_s, flash.joint, flash.tier.title, flash.text)
                  for flash in self._judge.feed(t_s, positions, visible)]
        keys = self.chart.keys
        while self._next_key < len(keys) and keys[self._next_key].t_s <= t_s:
            events.append(SessionEvent("key", keys[self._next_key].t_s,
                                       key_index=self._next_key))
            self._next_key += 1
        events += self._watch_markers(t_s, visible.tolist())
        return events

    def _watch_markers(self, t_s: float, visible: list[bool]) -> list[SessionEvent]:
        # Plain Python: for five markers numpy's cost per call outweighs the work.
        lost, found = [], []
        first_s = self._times[0]
        for index, seen in enumerate(visible):
            name = MARKERS[index]
            if seen:
                self._last_seen[index] = t_s
                if self._lost[index]:
                    self._lost[index] = False
                    found.append(SessionEvent("found", t_s, name,
                                              text=f"{MARKER_WORDS[name]} seen again"))
            elif not self._lost[index]:
                last_s = self._last_seen[index]
                if t_s - (first_s if last_s is None else last_s) >= LOST_AFTER_S:
                    self._lost[index] = True
                    lost.append(SessionEvent(
                        "lost", t_s, name, text=f"{MARKER_WORDS[name]} not seen: check the "
                        "marker"))
        return lost + found

    def finish(self) -> Result:
        """The evaluation of the play (the same Result however often it is asked for)."""
        if self.result is not None:
            return self.result
        self._judge.finish()
        flashes = list(self._judge.flashes)
        t_s, positions, visible = self.recorded()
        try:
            if len(t_s) < 2:
                raise EvaluationError("the session saw fewer than two frames")
            self.result = evaluate_performance(self.chart, t_s, positions, visible,
                                               flashes=flashes, settings=self.settings)
        except EvaluationError:
            self.result = self._unseen(flashes)
        return self.result

    def _unseen(self, flashes) -> Result:
        """The result of a play the tracker did not see: no score, and advice to check it."""
        frames = len(self.chart.reference.t_s)
        empty = np.full((frames, len(MARKERS), 3), np.nan)
        nowhere = np.zeros((frames, len(MARKERS)), dtype=bool)
        curves = Curves(self.chart.reference.t_s, self.chart.reference.curves, empty, empty,
                        empty, nowhere, np.full(nowhere.shape, np.nan))
        advice = Advice("tracker", "", float(self._times[0]) if self._times else 0.0, "",
                        0.0, "The tracker did not see your markers: check that they are on "
                        "and that you stand in the play area", 0.0)
        return Result(0.0, 0.0, "E", (), tuple(flashes), (advice,), curves)
