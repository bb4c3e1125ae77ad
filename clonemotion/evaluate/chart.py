"""Important joints and key postures of a dance (section 5.1): the song's chart.

*Important joints* are the markers' joints that move most in the body frame: their positional
variance (the mean squared distance from their mean position) is at least
``IMPORTANCE_SHARE`` of the largest, or their spread (its square root) is at least
``MOVING_SPREAD`` of the body's stature. The second rule is ours: arms swing much further than
feet step, so by the share alone a dance game would never judge the feet of a stomp.

*Key postures* are the turning points of the joint angles
that move an important joint — for a hand the shoulder and the elbow, for a foot the hip and the
knee, for the head the spine and the neck (the same limb only, as the paper limits it): a local
extreme of a rotation-vector component of those joints, after a low-pass filter, that stands out
by at least ``MIN_TURN_RAD``. Extremes of several limbs close in time make one key posture that
judges all of those limbs; key postures are at least ``MIN_GAP_S`` apart, the stronger kept.

At a turning point the limb is momentarily still, which is what makes it fair to judge: a small
timing error changes little there. The chart is data; the judge and the renderer's sliding
ghosts read the same one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from scipy.signal import find_peaks
from scipy.spatial.transform import Rotation

from clonemotion.errors import EvaluationError
from clonemotion.evaluate.bodyframe import body_origins_m, to_body_frame
from clonemotion.evaluate.curvefit import ReferenceCurves, lowpass, reference_curves
from clonemotion.kinematics.body import skeleton_stature_m
from clonemotion.kinematics.markers import MARKERS, markers_from_positions
from clonemotion.motion.motion import Motion

IMPORTANCE_SHARE = 0.2
MOVING_SPREAD = 0.06
MIN_TURN_RAD = np.radians(12.0)
CLUSTER_S = 0.15
MIN_GAP_S = 0.4
ANGLE_CUTOFF_HZ = 4.0
# The joints whose rotations move each marker's joint, within its own limb.
LIMB_JOINTS: dict[str, tuple[str, str]] = {
    "head": ("spine", "neck"),
    "left_hand": ("left_shoulder", "left_elbow"),
    "right_hand": ("right_shoulder", "right_elbow"),
    "left_foot": ("left_hip", "left_knee"),
    "right_foot": ("right_hip", "right_knee"),
}


class LabelLike(Protocol):
    """A named time range of the song (``songs.Label`` is one)."""

    name: str
    start_s: float
    end_s: float


@dataclass(frozen=True)
class KeyPosture:
    """One judged moment: the reference's frame, the markers judged, where they should be.

    ``targets_m`` ``(len(markers), 3)`` are body-frame positions in metres on the body the
    chart was built for.
    """

    t_s: float
    frame: int
    markers: tuple[str, ...]
    targets_m: np.ndarray
    label: str | None = None


@dataclass(frozen=True)
class Chart:
    """The key postures of a song for one body, in time order, and what made them.

    ``stature_m`` is the body's (the motion the chart was built from is on it): judging and
    scoring normalise by it. ``reference`` holds the reference's curves for the curve fitting
    and the results screen.
    """

    keys: tuple[KeyPosture, ...]
    important: tuple[str, ...]
    variances_m2: dict[str, float]
    labels: tuple[tuple[str, float, float], ...]
    offset_s: float
    fps: float
    stature_m: float
    reference: ReferenceCurves

    def upcoming(self, t_s: float, count: int = 4) -> tuple[KeyPosture, ...]:
        """The next ``count`` key postures at or after ``t_s`` (the sliding ghosts)."""
        times = np.array([key.t_s for key in self.keys])
        first = int(np.searchsorted(times, t_s, side="left"))
        return self.keys[first:first + count]

    def label_at(self, t_s: float) -> str | None:
        """The name of the labelled range holding ``t_s``, if any."""
        for name, start_s, end_s in self.labels:
            if start_s <= t_s < end_s:
                return name
        return None


def marker_variances_m2(markers_body_m: np.ndarray) -> np.ndarray:
    """Mean squared distance of each marker ``(5,)`` from its mean body-frame position."""
    deviation = markers_body_m - markers_body_m.mean(axis=0)
    return (deviation ** 2).sum(axis=-1).mean(axis=0)


def _turning_points(angles: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frames and prominences of the local extremes of the columns of ``angles`` ``(F, C)``."""
    frames, strengths = [], []
    distance = max(1, int(round(MIN_GAP_S * fps / 2)))
    for column in angles.T:
        for signed in (column, -column):
            peaks, properties = find_peaks(signed, prominence=MIN_TURN_RAD, distance=distance)
            frames.append(peaks)
            strengths.append(properties["prominences"])
    return np.concatenate(frames), np.concatenate(strengths)


def build_chart(motion: Motion, *, offset_s: float = 0.0, labels: Sequence[LabelLike] = (),
                markers_m: np.ndarray | None = None) -> Chart:
    """The chart of a (retargeted) game-skeleton motion whose frame 0 is at music ``offset_s``.

    ``markers_m`` ``(F, 5, 3)``: where the player's markers would be on the motion, when they
    are not worn exactly on their joints (:func:`clonemotion.body.placement.place_markers`).
    """
    if motion.frame_count < 2:
        raise EvaluationError("a chart needs a motion of at least two frames")
    for joints in LIMB_JOINTS.values():
        for joint in joints:
            if joint not in motion.skeleton.names:
                raise EvaluationError(f"a chart needs a game-skeleton motion; it has no {joint}"
                                      " joint (map the motion onto the game skeleton first)")
    if markers_m is None:
        markers = markers_from_positions(motion.skeleton, motion.positions_m)
    else:
        markers = np.asarray(markers_m, dtype=float)
        if markers.shape != (motion.frame_count, len(MARKERS), 3):
            raise EvaluationError(f"the reference's markers must be ({motion.frame_count}, 5, "
                                  f"3), one set a frame; got {markers.shape}")
    visible = np.ones(markers.shape[:2], dtype=bool)
    body = to_body_frame(markers, body_origins_m(markers, visible))
    variances = marker_variances_m2(body)
    stature_m = skeleton_stature_m(motion.skeleton)
    important = tuple(name for name, variance in zip(MARKERS, variances) if variance > 0 and (
        variance >= IMPORTANCE_SHARE * variances.max()
        or np.sqrt(variance) >= MOVING_SPREAD * stature_m))

    events: list[tuple[int, float, str]] = []
    for name in important:
        columns = [motion.skeleton.index(joint) for joint in LIMB_JOINTS[name]]
        rotvecs = Rotation.from_quat(motion.local_quats[:, columns].reshape(-1, 4)).as_rotvec()
        angles = lowpass(rotvecs.reshape(motion.frame_count, -1), motion.fps, ANGLE_CUTOFF_HZ)
        for frame, strength in zip(*_turning_points(angles, motion.fps)):
            events.append((int(frame), float(strength), name))
    events.sort()

    clusters: list[list[tuple[int, float, str]]] = []
    for event in events:
        if clusters and (event[0] - clusters[-1][0][0]) / motion.fps <= CLUSTER_S:
            clusters[-1].append(event)
        else:
            clusters.append([event])
    candidates = []
    for cluster in clusters:
        strongest = max(cluster, key=lambda event: event[1])
        strength = sum(event[1] for event in cluster)
        names = tuple(name for name in MARKERS if any(event[2] == name for event in cluster))
        candidates.append((strength, strongest[0], names))
    kept: list[tuple[float, int, tuple[str, ...]]] = []
    min_gap = MIN_GAP_S * motion.fps
    for candidate in sorted(candidates, key=lambda c: -c[0]):
        if all(abs(candidate[1] - other[1]) >= min_gap for other in kept):
            kept.append(candidate)
    kept.sort(key=lambda c: c[1])

    label_ranges = tuple((label.name, float(label.start_s), float(label.end_s))
                         for label in labels)
    chart = Chart((), important, dict(zip(MARKERS, map(float, variances))), label_ranges,
                  float(offset_s), float(motion.fps), stature_m,
                  reference_curves(body, motion.fps, float(offset_s), stature_m))
    keys = []
    for _, frame, names in kept:
        t_s = offset_s + frame / motion.fps
        indices = [MARKERS.index(name) for name in names]
        targets = body[frame, indices].copy()
        targets.setflags(write=False)
        keys.append(KeyPosture(t_s, frame, names, targets, chart.label_at(t_s)))
    return replace(chart, keys=tuple(keys))
