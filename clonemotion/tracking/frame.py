"""One tracker sample of the five markers, the unit everything above the trackers consumes.

Positions are metres in the world frame (Y up, floor at Y = 0, the player facing -Z), in the
order of :data:`clonemotion.kinematics.markers.MARKERS`. A marker the tracker did not see has
``visible`` false and its position is NaN: nothing may use it as if it were measured. A marker
filled in by prediction (a short occlusion) is visible, finite and flagged ``estimated``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from clonemotion.kinematics.markers import MARKERS


def _no_estimates() -> np.ndarray:
    return np.zeros(len(MARKERS), dtype=bool)


@dataclass(frozen=True)
class MarkerFrame:
    """``t_s`` is the game's time of the sample (host clock or recording time); ``source_t_s``
    and ``sequence`` are what the source itself stamped, kept for diagnosis and drop counts."""

    t_s: float
    positions_m: np.ndarray
    visible: np.ndarray
    source_t_s: float = float("nan")
    sequence: int = -1
    estimated: np.ndarray = field(default_factory=_no_estimates)

    def __post_init__(self) -> None:
        positions = np.array(self.positions_m, dtype=float).reshape(len(MARKERS), 3)
        visible = np.array(self.visible, dtype=bool).reshape(len(MARKERS))
        visible &= np.isfinite(positions).all(axis=1)
        positions[~visible] = np.nan
        positions.setflags(write=False)
        visible.setflags(write=False)
        estimated = np.array(self.estimated, dtype=bool).reshape(len(MARKERS)) & visible
        estimated.setflags(write=False)
        object.__setattr__(self, "positions_m", positions)
        object.__setattr__(self, "visible", visible)
        object.__setattr__(self, "estimated", estimated)
