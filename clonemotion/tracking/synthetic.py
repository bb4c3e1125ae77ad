"""The synthetic dancer: a virtual player who follows a motion, for attract-mode demo play and
for tests of everything above the trackers.

:func:`perform` gives the five markers (``clonemotion.kinematics.markers.MARKERS`` order) of a
motion as a player would produce them: late by a delay, with a wrong amplitude per limb, noisy,
and with markers the tracker lost. :func:`scramble` turns such markers into what a passive
tracker sees — unlabelled, shuffled points with ghost points among them — together with the
truth, so labeling can be scored. :class:`SyntheticSource` is a
:class:`~clonemotion.tracking.source.MarkerSource` over a performance.

Shapes: ``t_s`` ``(F,)``; positions ``(F, 5, 3)`` metres in the world frame (Y up, floor at
Y = 0, facing -Z); ``visible`` ``(F, 5)``, with NaN positions wherever it is false.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from clonemotion.kinematics.markers import MARKERS, markers_from_positions
from clonemotion.motion import Motion
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.source import PointCloud, StatusEvent

Delay = float | Callable[[np.ndarray], np.ndarray]


def _marker_index(names: Sequence[str] | Mapping[str, float], what: str) -> list[int]:
    unknown = [name for name in names if name not in MARKERS]
    if unknown:
        raise ValueError(f"{what}: unknown marker(s) {', '.join(map(repr, unknown))}; the "
                         f"markers are {', '.join(MARKERS)}")
    return [MARKERS.index(name) for name in names]


def sample_markers(motion: Motion, t_s: np.ndarray) -> np.ndarray:
    """The motion's five markers at times ``t_s`` ``(F,)``: linear between frames, held at the
    first and last frame outside the take. Returns ``(F, 5, 3)``."""
    markers = markers_from_positions(motion.skeleton, motion.positions_m)
    return _interpolate(markers, motion.fps, np.asarray(t_s, dtype=float))


def _interpolate(values: np.ndarray, fps: float, t_s: np.ndarray) -> np.ndarray:
    position = np.clip(t_s * fps, 0.0, len(values) - 1)
    lower = np.minimum(np.floor(position).astype(np.intp), len(values) - 1)
    upper = np.minimum(lower + 1, len(values) - 1)
    weight = (position - lower).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[lower] * (1.0 - weight) + values[upper] * weight


def perform(motion: Motion, t_s: np.ndarray, *, delay_s: Delay = 0.0, noise_m: float = 0.0,
            amplitude: Mapping[str, float] | None = None, dropout: float = 0.0,
            dropout_markers: Sequence[str] | None = None, dropout_run_frames: int = 1,
            seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The five markers of a player dancing ``motion``, sampled at ``t_s`` ``(F,)``.

    - ``delay_s``: the player is late by this much (seconds, or a function of ``t_s`` giving one
      delay per sample): the marker at ``t`` is the motion's at ``t - delay``, clamped at the ends.
    - ``amplitude``: per-marker scale of the movement (``{"right_hand": 0.7}``: a swing 30 %
      too small). Each marker's offset from the pelvis's floor point (x, z of the pelvis, y = 0)
      becomes ``mean + scale * (offset - mean)``, the mean taken over the whole take; the
      pelvis is added back. Markers not named keep scale 1.
    - ``noise_m``: standard deviation of Gaussian noise on each coordinate.
    - ``dropout``: the fraction of marker samples the tracker loses, independently per marker
      and frame, or in runs of ``dropout_run_frames`` frames (the start rate is chosen so the
      expected fraction stays ``dropout``); only ``dropout_markers`` when given.

    Returns ``positions_m (F, 5, 3)`` (NaN where lost) and ``visible (F, 5)``. The same
    ``seed`` gives the same performance.
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    delays = delay_s(t_s) if callable(delay_s) else np.full(t_s.shape, float(delay_s))
    delays = np.broadcast_to(np.asarray(delays, dtype=float), t_s.shape)

    markers = markers_from_positions(motion.skeleton, motion.positions_m)
    if amplitude:
        scale = np.ones(len(MARKERS))
        scale[_marker_index(list(amplitude), "amplitude")] = list(amplitude.values())
        floor_point = motion.positions_m[:, :1, :].copy()  # the pelvis is the root, joint 0
        floor_point[..., 1] = 0.0
        offsets = markers - floor_point
        mean = offsets.mean(axis=0, keepdims=True)
        markers = floor_point + mean + scale[None, :, None] * (offsets - mean)
    positions = _interpolate(markers, motion.fps, t_s - delays)
    return degrade(positions, noise_m=noise_m, dropout=dropout,
                   dropout_markers=dropout_markers, dropout_run_frames=dropout_run_frames,
                   seed=seed)


def degrade(positions_m: np.ndarray, *, noise_m: float = 0.0, dropout: float = 0.0,
            dropout_markers: Sequence[str] | None = None, dropout_run_frames: int = 1,
            seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Noise and dropouts (as in :func:`perform`) on clean ``(F, 5, 3)`` marker positions.

    Returns new ``positions_m`` (NaN where lost) and ``visible`` ``(F, 5)``.
    """
    if not 0.0 <= dropout < 1.0:
        raise ValueError(f"dropout is a fraction from 0 up to 1, got {dropout}")
    if noise_m < 0 or not np.isfinite(noise_m):
        raise ValueError(f"noise_m must be a finite distance ≥ 0, got {noise_m}")
    if dropout_run_frames < 1:
        raise ValueError(f"dropout_run_frames must be at least 1, got {dropout_run_frames}")
    positions = np.array(positions_m, dtype=float)
    rng = np.random.default_rng(seed)
    if noise_m > 0:
        positions = positions + rng.normal(0.0, noise_m, positions.shape)
    visible = np.isfinite(positions).all(axis=-1)
    if dropout > 0:
        start_rate = 1.0 - (1.0 - dropout) ** (1.0 / dropout_run_frames)
        starts = rng.random(visible.shape) < start_rate
        lost = starts.copy()
        for shift in range(1, dropout_run_frames):
            lost[shift:] |= starts[:-shift]
        if dropout_markers is not None:
            keep = np.ones(len(MARKERS), dtype=bool)
            keep[_marker_index(list(dropout_markers), "dropout_markers")] = False
            lost[:, keep] = False
        visible &= ~lost
    positions[~visible] = np.nan
    return positions, visible


@dataclass(frozen=True)
class Scrambled:
    """What a passive tracker would report for a performance, with the truth beside it.

    ``clouds[k]`` holds frame ``k``'s points in random order; ``truth[k]`` gives, for each of
    its points, the index of the marker it is (``MARKERS`` order) or -1 for a ghost point.
    """

    clouds: tuple[PointCloud, ...]
    truth: tuple[np.ndarray, ...]


def scramble(t_s: np.ndarray, positions_m: np.ndarray, visible: np.ndarray, *,
             ghosts_per_frame: int = 0, ghost_margin_m: float = 0.25, seed: int = 0
             ) -> Scrambled:
    """Shuffle each frame's visible markers and add ``ghosts_per_frame`` ghost points.

    Ghosts (reflections, a second person's marker) are drawn anew each frame, uniformly in the
    box around that frame's visible markers grown by ``ghost_margin_m`` on every side (floor
    clamped at 0): near the body, where a gate alone cannot tell them from markers.
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    rng = np.random.default_rng(seed)
    clouds, truth = [], []
    for k in range(len(t_s)):
        seen = np.flatnonzero(visible[k])
        points = positions_m[k, seen]
        labels = seen.astype(np.intp)
        if ghosts_per_frame > 0:
            if len(points):
                low = points.min(axis=0) - ghost_margin_m
                high = points.max(axis=0) + ghost_margin_m
            else:
                low, high = np.array([-1.0, 0.0, -1.0]), np.array([1.0, 2.0, 1.0])
            low[1] = max(low[1], 0.0)
            ghosts = rng.uniform(low, high, (ghosts_per_frame, 3))
            points = np.vstack([points, ghosts])
            labels = np.concatenate([labels, np.full(ghosts_per_frame, -1, dtype=np.intp)])
        order = rng.permutation(len(points))
        clouds.append(PointCloud(float(t_s[k]), points[order], np.full(len(points), -1),
                                 source_t_s=float(t_s[k]), sequence=k))
        truth.append(labels[order])
    return Scrambled(tuple(clouds), tuple(truth))


def labeling_trial(t_s: np.ndarray, positions_m: np.ndarray, *, noise_m: float = 0.003,
                   dropout: float = 0.1, ghosts_per_frame: int = 2, seed: int = 0) -> Scrambled:
    """The labeling test of the tests and the benchmark, built one way for both: clean markers
    ``(F, 5, 3)`` with Gaussian noise, random dropouts per marker and frame, shuffled, and
    ghost points added (:func:`scramble`)."""
    noisy, visible = degrade(positions_m, noise_m=noise_m, dropout=dropout, seed=seed)
    return scramble(t_s, noisy, visible, ghosts_per_frame=ghosts_per_frame, seed=seed + 1)


class SyntheticSource:
    """A :class:`~clonemotion.tracking.source.MarkerSource` playing a synthetic performance.

    ``paced`` plays in real time on the injected ``clock`` (seconds; sample ``k`` is due
    ``k / rate_hz`` after :meth:`open`); otherwise each poll returns up to ``chunk`` samples at
    once. ``point_clouds`` delivers :class:`PointCloud` samples (shuffled, with
    ``ghosts_per_frame`` ghosts) for the labeling instead of labelled frames. Other keyword
    options go to :func:`perform`.
    """

    def __init__(self, motion: Motion, *, rate_hz: float = 60.0, paced: bool = True,
                 clock: Callable[[], float] = time.monotonic, chunk: int | None = None,
                 point_clouds: bool = False, ghosts_per_frame: int = 0,
                 name: str = "synthetic", **performance: object) -> None:
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.name = name
        self.rate_hz = float(rate_hz)
        self.paced = paced
        self._clock = clock
        self._chunk = chunk
        count = int(np.floor(motion.duration_s * rate_hz + 1e-9)) + 1
        self.t_s = np.arange(count) / rate_hz
        self.positions_m, self.visible = perform(motion, self.t_s, **performance)
        seed = int(performance.get("seed", 0))  # type: ignore[call-overload]
        self._clouds = (scramble(self.t_s, self.positions_m, self.visible,
                                 ghosts_per_frame=ghosts_per_frame, seed=seed + 1).clouds
                        if point_clouds else None)
        self._next = 0
        self._opened_at: float | None = None

    @property
    def finished(self) -> bool:
        """True once every sample has been delivered."""
        return self._next >= len(self.t_s)

    def open(self) -> None:
        self._opened_at = self._clock()
        self._next = 0

    def poll(self) -> list[MarkerFrame | PointCloud | StatusEvent]:
        if self._opened_at is None or self.finished:
            return []
        if self.paced:
            elapsed = self._clock() - self._opened_at
            stop = int(np.searchsorted(self.t_s, elapsed + 1e-9, side="right"))
        else:
            stop = len(self.t_s)
        if self._chunk is not None:
            stop = min(stop, self._next + self._chunk)
        start, self._next = self._next, max(self._next, stop)
        if self._clouds is not None:
            return list(self._clouds[start:self._next])
        return [MarkerFrame(float(self.t_s[k]), self.positions_m[k], self.visible[k],
                            source_t_s=float(self.t_s[k]), sequence=k)
                for k in range(start, self._next)]

    def close(self) -> None:
        self._opened_at = None
