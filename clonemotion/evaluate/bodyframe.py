"""The horizontal origin that moves with the body, from the five markers alone.

The same rule serves the reference (its markers come from the motion) and the player (from the
tracker), live and in batch, so that both are measured from the same kind of point. The origin is
a weighted mean of the head's and the feet's horizontal positions: the head alone sways with the
trunk, the feet alone jump with every kick, and half of each is steadier than either. A marker
not seen counts where it was last seen (dropping it from the mean instead would make the origin,
and every position measured from it, jump whenever one marker blinks); a marker not yet seen
drops out, and before any was seen the origin is the cabinet's spot, the world origin. The
origin's height is always the floor.
"""

from __future__ import annotations

import numpy as np

from clonemotion.kinematics.markers import MARKERS

ORIGIN_WEIGHTS = np.array([0.5 if name == "head" else 0.25 if name.endswith("foot") else 0.0
                           for name in MARKERS])
_WEIGHTS = ORIGIN_WEIGHTS.tolist()


def _weighted_origin(markers_m: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Origins ``(..., 3)`` of the markers' (last known) positions; zeros where none is known."""
    weights = np.where(known, ORIGIN_WEIGHTS, 0.0)
    total = weights.sum(axis=-1)
    safe = np.where(known[..., None], markers_m, 0.0)
    origin = (safe * weights[..., None]).sum(axis=-2) / np.where(total > 0, total, 1.0)[..., None]
    origin[..., 1] = 0.0
    return origin


def last_seen_m(markers_m: np.ndarray, visible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each marker's position ``(F, 5, 3)`` where last seen up to each frame, and whether it has
    been seen by then ``(F, 5)``."""
    frames = np.arange(len(visible))[:, None]
    latest = np.maximum.accumulate(np.where(visible, frames, -1), axis=0)
    known = latest >= 0
    held = markers_m[np.maximum(latest, 0), np.arange(visible.shape[1])[None, :]]
    return np.where(known[..., None], held, 0.0), known


def body_origins_m(markers_m: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """``(F, 3)`` origins of ``(F, 5, 3)`` markers seen as ``visible`` ``(F, 5)``."""
    held, known = last_seen_m(np.asarray(markers_m, float), np.asarray(visible, bool))
    return _weighted_origin(held, known)


def to_body_frame(markers_m: np.ndarray, origins_m: np.ndarray) -> np.ndarray:
    """Markers ``(F, 5, 3)`` relative to their frames' origins ``(F, 3)``."""
    return np.asarray(markers_m, float) - np.asarray(origins_m, float)[..., None, :]


class OriginFollower:
    """The live version of :func:`body_origins_m`: one frame at a time, the same numbers.

    Plain Python floats: for five markers numpy's cost per call outweighs the arithmetic. The
    sums run over the markers in order, as numpy's do, so the numbers are the batch's bit for
    bit (a test holds them equal).
    """

    def __init__(self) -> None:
        self._held: list[list[float]] = [[0.0, 0.0, 0.0] for _ in MARKERS]
        self._known = [False] * len(MARKERS)

    def hold(self, markers_m: np.ndarray, visible: np.ndarray) -> None:
        """Take a frame's markers (cheap: the origin is worked out only when asked for)."""
        seen = np.asarray(visible, bool).tolist()
        if not any(seen):
            return
        rows = np.asarray(markers_m, float).tolist()
        for index, on in enumerate(seen):
            if on:
                self._held[index] = rows[index]
                self._known[index] = True

    @property
    def origin_m(self) -> np.ndarray:
        total = x = z = 0.0
        for index, weight in enumerate(_WEIGHTS):
            if self._known[index]:
                total += weight
                x += self._held[index][0] * weight
                z += self._held[index][2] * weight
            else:
                total += 0.0
        if total <= 0:
            return np.zeros(3)
        return np.array([x / total, 0.0, z / total])

    def update(self, markers_m: np.ndarray, visible: np.ndarray) -> np.ndarray:
        """Take a frame and give the origin after it."""
        self.hold(markers_m, visible)
        return self.origin_m
