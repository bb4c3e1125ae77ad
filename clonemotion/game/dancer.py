"""A dance's five markers computed once and sampled at any time: what the attract demo and the
headless players dance (the synthetic dancer of :mod:`clonemotion.tracking.synthetic`, made
cheap for one frame at a time)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from clonemotion.motion import Motion
from clonemotion.tracking.synthetic import perform


class DanceMarkers:
    """The markers of ``motion`` (with per-marker amplitudes, as :func:`perform` makes them),
    at motion times; held at the first and last frame outside the motion."""

    def __init__(self, motion: Motion, amplitude: Mapping[str, float] | None = None) -> None:
        self.fps = motion.fps
        self.markers, _ = perform(motion, motion.times_s, amplitude=dict(amplitude or {}))

    def at(self, t_s: np.ndarray | float) -> np.ndarray:
        """Markers ``(..., 5, 3)`` at motion times ``t_s``."""
        position = np.clip(np.asarray(t_s, dtype=float) * self.fps, 0, len(self.markers) - 1)
        lower = np.floor(position).astype(int)
        upper = np.minimum(lower + 1, len(self.markers) - 1)
        weight = (position - lower)[..., None, None]
        return self.markers[lower] * (1 - weight) + self.markers[upper] * weight
