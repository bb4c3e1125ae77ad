"""Moment-by-moment judgement (section 5.1): a tier and a word for each judged joint.

At each key posture of the chart, each judged marker's body-frame position is compared with
the reference's, over a timing window of ``WINDOW_S`` either side of the key time; the closest
moment counts. The window is one human reaction time to a visual cue (180-200 ms, paper section
5.2.1): a player who copies the character rather than reading the sliding ghosts is about that
late, one who reads the ghosts may be that early, and neither should be called wrong for it;
beyond it the move is no longer the same moment.

Distances are fractions of the player's stature (``TIER_LIMITS``). A marker the tracker never
saw during the window is ``UNSEEN``: it is reported, and it never counts against the player.

The live path (:class:`MomentJudge`, one frame at a time) and the batch path
(:func:`judge_take`, for replays and tests) give the same flashes, number for number.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from clonemotion.evaluate.bodyframe import OriginFollower, body_origins_m, to_body_frame
from clonemotion.evaluate.chart import Chart, KeyPosture
from clonemotion.kinematics.markers import MARKER_WORDS, MARKERS

WINDOW_S = 0.2
# A dominant direction needs this share of the error's length along one axis.
DOMINANT_SHARE = 0.7


class Tier(enum.Enum):
    """A judgement; ``points`` feed the moment score, ``colour`` is the flash's RGB."""

    PERFECT = ("Perfect", 100, (255, 214, 64))
    GOOD = ("Good", 75, (80, 220, 120))
    OK = ("OK", 40, (80, 160, 255))
    MISS = ("Miss", 0, (240, 70, 70))
    UNSEEN = ("Unseen", 0, (150, 150, 150))

    def __init__(self, title: str, points: int, colour: tuple[int, int, int]) -> None:
        self.title = title
        self.points = points
        self.colour = colour


# Upper limits of the normalised distance (fraction of stature) for each tier.
TIER_LIMITS: tuple[tuple[Tier, float], ...] = (
    (Tier.PERFECT, 0.05), (Tier.GOOD, 0.09), (Tier.OK, 0.14))


@dataclass(frozen=True)
class Flash:
    """The judgement of one marker at one key posture.

    ``error_m`` is the player's position minus the target at the best moment (NaN when
    unseen); ``offset_s`` is when that moment was relative to the key time.
    """

    t_s: float
    joint: str
    tier: Tier
    text: str
    distance: float
    error_m: np.ndarray
    offset_s: float
    label: str | None = None


def tier_of(distance: float) -> Tier:
    for tier, limit in TIER_LIMITS:
        if distance <= limit:
            return tier
    return Tier.MISS


def _direction(error_m: np.ndarray) -> str | None:
    """What a player would call the error: "too low", "too far left", or None if mixed."""
    axis = int(np.argmax(np.abs(error_m)))
    length = float(np.sqrt((error_m ** 2).sum()))
    if length == 0 or abs(error_m[axis]) < DOMINANT_SHARE * length:
        return None
    # The player faces -Z with their right at +X.
    words = {0: ("far left", "far right"), 1: ("low", "high"), 2: ("far forward", "far back")}
    return words[axis][int(error_m[axis] > 0)]


def flash_text(joint: str, tier: Tier, error_m: np.ndarray) -> str:
    """The short text shown with a flash ("Perfect", "left hand is off", "right foot too low")."""
    word = MARKER_WORDS[joint]
    if tier in (Tier.PERFECT, Tier.GOOD):
        return tier.title
    if tier is Tier.UNSEEN:
        return f"{word} not seen"
    direction = _direction(error_m)
    if tier is Tier.OK:
        return f"{word} a little {direction.removeprefix('far ')}" if direction \
            else f"{word} is a little off"
    return f"{word} too {direction}" if direction else f"{word} is off"


def _distances(body_m: np.ndarray, targets_m: np.ndarray) -> np.ndarray:
    return np.sqrt(((body_m - targets_m) ** 2).sum(axis=-1))


def _flashes(key: KeyPosture, best: np.ndarray, best_error: np.ndarray, best_offset: np.ndarray,
             stature_m: float) -> list[Flash]:
    flashes = []
    for slot, joint in enumerate(key.markers):
        if np.isfinite(best[slot]):
            distance = float(best[slot]) / stature_m
            tier = tier_of(distance)
            error = best_error[slot].copy()
        else:
            distance, tier, error = float("nan"), Tier.UNSEEN, np.full(3, np.nan)
        flashes.append(Flash(key.t_s, joint, tier, flash_text(joint, tier, error), distance,
                             error, float(best_offset[slot]), key.label))
    return flashes


def _nothing_yet(count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A key's best distances, errors and offsets before any frame of its window."""
    return np.full(count, np.nan), np.full((count, 3), np.nan), np.zeros(count)


def moment_score(flashes: list[Flash]) -> float:
    """Mean points of the seen judgements so far, 0-100 (100 before any is made)."""
    seen = [flash.tier.points for flash in flashes if flash.tier is not Tier.UNSEEN]
    return float(np.mean(seen)) if seen else 100.0


class MomentJudge:
    """Judges key postures as tracker frames arrive; a key is decided when its window closes."""

    def __init__(self, chart: Chart, window_s: float = WINDOW_S) -> None:
        self.chart = chart
        self.stature_m = chart.stature_m
        self.window_s = float(window_s)
        self.flashes: list[Flash] = []
        self._origin = OriginFollower()
        self._next = 0  # first key not yet decided
        self._columns = [np.array([MARKERS.index(name) for name in key.markers])
                         for key in chart.keys]
        self._best: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @property
    def moment_score(self) -> float:
        return moment_score(self.flashes)

    def feed(self, t_s: float, markers_m: np.ndarray, visible: np.ndarray) -> list[Flash]:
        """Take one frame (times increasing); return the flashes of keys decided by it."""
        markers_m = np.asarray(markers_m, float)
        visible = np.asarray(visible, bool)
        self._origin.hold(markers_m, visible)
        decided = self._decide(t_s)
        keys = self.chart.keys
        index = self._next
        body = None  # the body frame, worked out only while some key's window is open
        while index < len(keys) and keys[index].t_s - self.window_s <= t_s:
            key = keys[index]
            if t_s <= key.t_s + self.window_s:
                if body is None:
                    body = markers_m - self._origin.origin_m
                columns = self._columns[index]
                distance = np.where(visible[columns],
                                    _distances(body[columns], key.targets_m), np.nan)
                if index not in self._best:
                    self._best[index] = _nothing_yet(len(columns))
                best, error, offset = self._best[index]
                better = np.isfinite(distance) & ~(distance >= best)
                best[better] = distance[better]
                error[better] = (body[columns] - key.targets_m)[better]
                offset[better] = t_s - key.t_s
            index += 1
        return decided

    def _decide(self, t_s: float) -> list[Flash]:
        decided = []
        keys = self.chart.keys
        while self._next < len(keys) and keys[self._next].t_s + self.window_s < t_s:
            decided += self._close(self._next)
            self._next += 1
        return decided

    def _close(self, index: int) -> list[Flash]:
        key = self.chart.keys[index]
        count = len(key.markers)
        best, error, offset = self._best.pop(index, None) or _nothing_yet(count)
        flashes = _flashes(key, best, error, offset, self.stature_m)
        self.flashes += flashes
        return flashes

    def finish(self) -> list[Flash]:
        """Decide every key still open (the song ended): keys never reached are unseen."""
        return self._decide(float("inf"))


def judge_take(chart: Chart, t_s: np.ndarray, markers_m: np.ndarray, visible: np.ndarray,
               window_s: float = WINDOW_S) -> list[Flash]:
    """Every flash of a whole recorded take ``(F,)``, ``(F, 5, 3)``, ``(F, 5)``, vectorised."""
    t_s = np.asarray(t_s, float)
    markers_m = np.asarray(markers_m, float)
    visible = np.asarray(visible, bool)
    body = to_body_frame(markers_m, body_origins_m(markers_m, visible))
    flashes: list[Flash] = []
    for key in chart.keys:
        start = int(np.searchsorted(t_s, key.t_s - window_s, side="left"))
        stop = int(np.searchsorted(t_s, key.t_s + window_s, side="right"))
        columns = [MARKERS.index(name) for name in key.markers]
        count = len(columns)
        best, error, offset = _nothing_yet(count)
        if stop > start:
            window = body[start:stop][:, columns]
            distance = np.where(visible[start:stop][:, columns],
                                _distances(window, key.targets_m), np.inf)
            first_best = np.argmin(distance, axis=0)
            found = np.isfinite(distance[first_best, np.arange(count)])
            best[found] = distance[first_best, np.arange(count)][found]
            error[found] = (window[first_best, np.arange(count)] - key.targets_m)[found]
            offset[found] = (t_s[start:stop][first_best] - key.t_s)[found]
        flashes += _flashes(key, best, error, offset, chart.stature_m)
    return flashes
