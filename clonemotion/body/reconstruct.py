"""A full game-skeleton pose from the five markers and the calibrated body, every frame.

Two paths give the same result: :class:`Reconstructor` takes one
:class:`~clonemotion.tracking.frame.MarkerFrame` at a time (live play), :func:`reconstruct`
takes a whole recording at once, vectorised over frames (replays, evaluation). Both run the same
stage functions; only the two stateful stages differ in how they loop, and a test holds them
equal to 1e-9.

The stages, per frame:

1. **Hold.** A marker the tracker lost keeps its last seen position (before it was ever seen:
   where the calibration pose had it), and everything that hangs on it gets a low confidence.
   Nothing NaN goes further.
2. **Heading.** The body's right axis is the horizontal sum of the feet line, the hands line
   (half weight) and the calibrated facing (a small prior), smoothed by an exponential filter
   whose lag is at most one frame (``SMOOTHING`` is the new frame's weight; the lag at low
   frequencies is ``(1 - a) / a`` frames). Forward is ``up x right``.
3. **Joints of the markers.** Head joint and ankles are the markers less their calibrated
   offsets (body frame); a hand marker stays a target at ``hand_along_m`` beyond the wrist.
4. **Root and trunk.** The pelvis stands between the feet and the head, more under the head
   than over the feet (``PELVIS_UNDER_HEAD``), the weight on the lower foot; its height puts the
   head joint one straight trunk (spine + neck + head) above it, lowered where a leg could not
   otherwise reach its ankle. Chest, neck, head and head top lie along the pelvis → head line.
5. **Shoulders and hips** at half their widths either side of the chest and pelvis, along the
   heading's right axis (the shoulders turned toward the hands line: the upper body twists).
6. **Limbs** by analytic two-bone IK (:func:`clonemotion.kinematics.ik.two_bone_ik`) with poles
   chosen for dance: elbows bend down and back and a little out, knees forward along the
   heading and a little out. Hands continue the forearm; feet point forward along the heading.

Output shapes: positions ``(22, 3)`` (``(F, 22, 3)`` for a batch) in :data:`GAME_JOINTS` order;
confidence ``(22,)`` from 0 to 1; local rotations ``(22, 4)`` xyzw and joint angles ``(K,)``
(:data:`JOINT_ANGLES`) are computed when asked for (display and evaluation only), from the
positions by :func:`clonemotion.kinematics.game.pose_from_positions` and :func:`joint_angles`.

**Joint angles** (radians), defined on any game-skeleton positions so the player's and the
reference's curves mean the same:

- ``*_elbow_flexion``, ``*_knee_flexion``: pi minus the angle at the joint (0 = straight).
- ``*_shoulder_elevation``: angle between the upper arm and the trunk's down direction (chest
  → pelvis): 0 hanging, pi/2 raised to the side or front, pi overhead. ``*_hip_elevation``: the
  same for the thigh.
- ``*_shoulder_swing``, ``*_hip_swing``: the limb's azimuth about the trunk axis, from the
  body's forward toward its own side (``atan2(outward, forward)``): 0 forward, pi/2 to the side,
  pi behind. Meaningless (but finite) while the limb lies along the trunk.
- ``trunk_lean``: angle of the pelvis → chest line from vertical.
- ``trunk_twist``: signed yaw of the shoulder line against the hip line about the trunk
  (positive: shoulders turned to the player's left, counter-clockwise seen from above).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.signal import lfilter

from clonemotion.body.calibrate import (
    HEAD,
    LEFT_FOOT,
    LEFT_HAND,
    RIGHT_FOOT,
    RIGHT_HAND,
    BodyCalibration,
    calibration_pose,
)
from clonemotion.kinematics.game import GAME_JOINTS, pose_from_positions
from clonemotion.kinematics.ik import two_bone_ik
from clonemotion.kinematics.markers import MARKERS
from clonemotion.kinematics.skeleton import Skeleton
from clonemotion.tracking.frame import MarkerFrame

J = {name: i for i, name in enumerate(GAME_JOINTS)}
UP = np.array([0.0, 1.0, 0.0])
_COS_30 = math.cos(math.radians(30.0))

# Weight of the newest frame in the heading filter: 0.5 lags one frame at low frequencies.
SMOOTHING = 0.5
HANDS_IN_HEADING = 0.5
FACING_PRIOR = 0.1
LEG_STRAIGHTNESS = 0.5
LEAN_FORWARD_M = 0.1
MIN_TRUNK_RISE = 0.3
STANDING_LIFT_M = 0.05
SHOULDERS_TO_HANDS = 0.3
LEG_REACH = 1.0  # of thigh + shin: a standing leg may be straight
# Poles in the body frame (up, forward, outward).
ELBOW_POLE = (-1.0, 0.0, 1.0)
KNEE_POLE = (0.3, 1.0, 0.5)
# Confidence of a joint hanging on a marker that is seen, filled in by the tracker's
# prediction, or held from its last sighting.
SEEN, ESTIMATED, HELD = 1.0, 0.6, 0.1

JOINT_ANGLES: tuple[str, ...] = (
    "left_elbow_flexion", "right_elbow_flexion", "left_knee_flexion", "right_knee_flexion",
    "left_shoulder_elevation", "right_shoulder_elevation", "left_shoulder_swing",
    "right_shoulder_swing", "left_hip_elevation", "right_hip_elevation", "left_hip_swing",
    "right_hip_swing", "trunk_lean", "trunk_twist")

# Which marker each joint hangs on for its confidence; the trunk hangs on the head and feet.
_ARM_JOINTS = ("elbow", "hand", "hand_end")
_LEG_JOINTS = ("knee", "foot", "foot_end")
_TRUNK_JOINTS = ("pelvis", "spine", "chest", "neck", "left_shoulder", "right_shoulder",
                 "left_hip", "right_hip")


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    length = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    ok = length > 1e-9
    return np.where(ok, v / np.where(ok, length, 1.0), fallback)


@dataclass(frozen=True)
class _Setup:
    """What the stages need from the calibration, computed once."""

    calibration: BodyCalibration
    skeleton: Skeleton
    rest_markers_m: np.ndarray  # (5, 3) where the calibration pose had the markers
    facing_right: np.ndarray  # (3,)
    upper_m: np.ndarray  # (4,) upper bone of left arm, right arm, left leg, right leg
    lower_m: np.ndarray  # (4,) lower bone, the arms' to their marker

    @classmethod
    def of(cls, calibration: BodyCalibration) -> _Setup:
        body, offsets = calibration.body, calibration.offsets
        _, rest = calibration_pose(body, facing_rad=calibration.facing_rad,
                                   origin_m=calibration.origin_m, offsets=offsets)
        forward = calibration.forward
        arm_lower = body.forearm_m + offsets.hand_along_m
        return cls(calibration, body.skeleton(), rest, np.cross(forward, UP),
                   np.array([body.upper_arm_m, body.upper_arm_m, body.thigh_m, body.thigh_m]),
                   np.array([arm_lower, arm_lower, body.shin_m, body.shin_m]))


# --- stage 1: hold lost markers ---------------------------------------------------------------

def _hold_batch(positions: np.ndarray, seen: np.ndarray, last: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Lost markers take their last seen position (``last`` before the first sighting).
    Returns the filled positions ``(F, 5, 3)`` and the new ``last`` ``(5, 3)``."""
    frames = len(positions)
    index = np.where(seen, np.arange(frames)[:, None], -1)
    np.maximum.accumulate(index, axis=0, out=index)
    columns = np.arange(len(MARKERS))
    filled = positions[np.maximum(index, 0), columns]
    filled = np.where((index >= 0)[..., None], filled, last)
    return filled, filled[-1].copy()


# --- stage 2: heading -------------------------------------------------------------------------

def _raw_right(setup: _Setup, markers: np.ndarray) -> np.ndarray:
    """The right axis (unit, horizontal) each frame says, before smoothing."""
    right = (markers[:, RIGHT_FOOT] - markers[:, LEFT_FOOT]
             + HANDS_IN_HEADING * (markers[:, RIGHT_HAND] - markers[:, LEFT_HAND]))
    right[:, 1] = 0.0
    right += FACING_PRIOR * setup.facing_right
    return _unit(right, setup.facing_right)


def _smooth_batch(raw: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """Exponential smoothing along the frames; ``previous`` is the last smoothed value."""
    start = raw[0] if previous is None else previous
    initial = (1.0 - SMOOTHING) * start
    smoothed, _ = lfilter([SMOOTHING], [1.0, SMOOTHING - 1.0], raw, axis=0, zi=initial[None])
    return smoothed


# --- stages 3-6: the skeleton -----------------------------------------------------------------

def _solve(setup: _Setup, markers: np.ndarray, right_smoothed: np.ndarray) -> np.ndarray:
    """Joint positions ``(F, 22, 3)`` from held markers ``(F, 5, 3)`` and the smoothed right
    axis ``(F, 3)``."""
    body, offsets = setup.calibration.body, setup.calibration.offsets
    frames = len(markers)
    right = _unit(right_smoothed, setup.facing_right)
    forward = np.cross(UP, right)
    out = np.empty((frames, len(GAME_JOINTS), 3))

    head = markers[:, HEAD] - offsets.head_up_m * UP - offsets.head_forward_m * forward
    side = np.array([-1.0, 1.0])[None, :, None]  # left, right
    foot_offset = (offsets.foot_up_m * UP + offsets.foot_forward_m * forward)[:, None] \
        + offsets.foot_out_m * side * right[:, None]
    ankles = markers[:, [LEFT_FOOT, RIGHT_FOOT]] - foot_offset  # (F, 2, 3)

    # Pelvis: one trunk length from the head joint. Its height lies between an upright trunk
    # over bent knees and a standing leg as straight as it goes (LEG_STRAIGHTNESS of the way);
    # the trunk leans toward the supporting foot (or forward, when the head is over it).
    heights = ankles[..., 1]
    standing = heights - heights.min(axis=1, keepdims=True) < STANDING_LIFT_M
    weight = 1.0 / (0.03 + heights - heights.min(axis=1, keepdims=True))
    support = np.einsum("fs,fsi->fi", weight, ankles) / weight.sum(axis=1)[:, None]
    trunk_m = body.spine_m + body.neck_m + body.head_m
    reach_m = LEG_REACH * (body.thigh_m + body.shin_m)
    upright_y = head[:, 1] - trunk_m
    straight_y = support[:, 1] + reach_m
    pelvis_y = upright_y + LEG_STRAIGHTNESS * np.maximum(straight_y - upright_y, 0.0)
    pelvis_y = np.minimum(pelvis_y, head[:, 1] - MIN_TRUNK_RISE * trunk_m)
    across_m = np.sqrt(np.maximum(trunk_m ** 2 - (head[:, 1] - pelvis_y) ** 2, 0.0))
    lean = support - head - LEAN_FORWARD_M * forward
    lean[:, 1] = 0.0
    pelvis = head + across_m[:, None] * _unit(lean, -forward)
    pelvis[:, 1] = pelvis_y
    # Lower the pelvis where a standing leg could not reach its ankle from it.
    hips = pelvis[:, None] + (0.5 * body.hip_width_m) * side * right[:, None]
    to_ankle = ankles - hips
    flat_sq = to_ankle[..., 0] ** 2 + to_ankle[..., 2] ** 2
    drop = -to_ankle[..., 1] - np.sqrt(np.maximum(reach_m ** 2 - flat_sq, 0.0))
    drop = np.maximum(np.where(standing, drop, 0.0).max(axis=1), 0.0)
    pelvis[:, 1] -= drop

    up_trunk = _unit(head - pelvis, UP)
    out[:, J["pelvis"]] = pelvis
    out[:, J["spine"]] = pelvis
    chest = pelvis + body.spine_m * up_trunk
    out[:, J["chest"]] = chest
    out[:, J["neck"]] = chest + body.neck_m * up_trunk
    out[:, J["head"]] = chest + (body.neck_m + body.head_m) * up_trunk
    out[:, J["head_end"]] = chest + (body.neck_m + body.head_m + body.head_top_m) * up_trunk

    hands_line = markers[:, RIGHT_HAND] - markers[:, LEFT_HAND]
    shoulder_right = right + SHOULDERS_TO_HANDS * _unit(hands_line, right)
    shoulder_right -= np.einsum("fi,fi->f", shoulder_right, up_trunk)[:, None] * up_trunk
    shoulder_right = _unit(shoulder_right, right)
    shoulders = chest[:, None] + (0.5 * body.shoulder_width_m) * side * shoulder_right[:, None]
    pelvis_right = right - np.einsum("fi,fi->f", right, up_trunk)[:, None] * up_trunk
    pelvis_right = _unit(pelvis_right, right)
    hips = pelvis[:, None] + (0.5 * body.hip_width_m) * side * pelvis_right[:, None]

    # The four limbs in one IK solve: left arm, right arm, left leg, right leg.
    roots = np.concatenate((shoulders, hips), axis=1)
    targets = np.concatenate((markers[:, [LEFT_HAND, RIGHT_HAND]], ankles), axis=1)
    poles = np.empty((frames, 4, 3))
    poles[:, :2] = (ELBOW_POLE[0] * up_trunk + ELBOW_POLE[1] * forward)[:, None] \
        + ELBOW_POLE[2] * side * shoulder_right[:, None]
    poles[:, 2:] = (KNEE_POLE[0] * UP + KNEE_POLE[1] * forward)[:, None] \
        + KNEE_POLE[2] * side * pelvis_right[:, None]
    rest_mid = roots + setup.upper_m[:, None] * np.array([0.0, -1.0, 0.0])
    mids, ends = two_bone_ik(roots, rest_mid, rest_mid, targets, poles,
                             lengths_m=(setup.upper_m, setup.lower_m))
    lower_dir = _unit(ends - mids, -UP)
    for limb, side_name in enumerate(("left", "right")):
        out[:, J[f"{side_name}_shoulder"]] = shoulders[:, limb]
        out[:, J[f"{side_name}_elbow"]] = mids[:, limb]
        wrist = mids[:, limb] + body.forearm_m * lower_dir[:, limb]
        out[:, J[f"{side_name}_hand"]] = wrist
        out[:, J[f"{side_name}_hand_end"]] = wrist + body.hand_m * lower_dir[:, limb]
        out[:, J[f"{side_name}_hip"]] = hips[:, limb]
        out[:, J[f"{side_name}_knee"]] = mids[:, 2 + limb]
        out[:, J[f"{side_name}_foot"]] = ends[:, 2 + limb]
        out[:, J[f"{side_name}_foot_end"]] = ends[:, 2 + limb] + body.foot_m * (
            _COS_30 * forward - 0.5 * UP)
    return out


def _confidence(marker_confidence: np.ndarray) -> np.ndarray:
    """Per-joint confidence ``(F, 22)`` from the markers' ``(F, 5)``."""
    c = marker_confidence
    out = np.empty((len(c), len(GAME_JOINTS)))
    trunk = np.minimum(c[:, HEAD], np.maximum(c[:, LEFT_FOOT], c[:, RIGHT_FOOT]))
    for name in _TRUNK_JOINTS:
        out[:, J[name]] = trunk
    out[:, J["head"]] = out[:, J["head_end"]] = c[:, HEAD]
    for side, hand, foot in (("left", LEFT_HAND, LEFT_FOOT), ("right", RIGHT_HAND, RIGHT_FOOT)):
        for name in _ARM_JOINTS:
            out[:, J[f"{side}_{name}"]] = np.minimum(c[:, hand], trunk)
        for name in _LEG_JOINTS:
            out[:, J[f"{side}_{name}"]] = np.minimum(c[:, foot], trunk)
    return out


def _marker_confidence(seen: np.ndarray, estimated: np.ndarray) -> np.ndarray:
    return np.where(seen, np.where(estimated, ESTIMATED, SEEN), HELD)


# --- joint angles -----------------------------------------------------------------------------

def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between vectors ``(..., 3)``, 0 where either has no length."""
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.arctan2(cross, np.einsum("...i,...i->...", a, b))


def joint_angles(positions_m: np.ndarray) -> np.ndarray:
    """The :data:`JOINT_ANGLES` ``(F, K)`` of game-skeleton positions ``(F, 22, 3)`` (defined
    in the module docstring)."""
    p = np.asarray(positions_m, dtype=np.float64)
    angles = np.empty((len(p), len(JOINT_ANGLES)))
    column = {name: k for k, name in enumerate(JOINT_ANGLES)}

    def at(name: str) -> np.ndarray:
        return p[:, J[name]]

    trunk_up = _unit(at("chest") - at("pelvis"), UP)
    shoulder_line = at("right_shoulder") - at("left_shoulder")
    hip_line = at("right_hip") - at("left_hip")
    frames_right = {"shoulder": _unit(shoulder_line, np.array([1.0, 0.0, 0.0])),
                    "hip": _unit(hip_line, np.array([1.0, 0.0, 0.0]))}
    for side, sign in (("left", -1.0), ("right", 1.0)):
        for joint, (root, mid, end) in (("elbow", ("shoulder", "elbow", "hand")),
                                        ("knee", ("hip", "knee", "foot"))):
            upper = at(f"{side}_{mid}") - at(f"{side}_{root}")
            lower = at(f"{side}_{end}") - at(f"{side}_{mid}")
            angles[:, column[f"{side}_{joint}_flexion"]] = _angle(upper, lower)
        for joint, child in (("shoulder", "elbow"), ("hip", "knee")):
            limb = at(f"{side}_{child}") - at(f"{side}_{joint}")
            angles[:, column[f"{side}_{joint}_elevation"]] = _angle(limb, -trunk_up)
            lateral = frames_right[joint] - np.einsum(
                "fi,fi->f", frames_right[joint], trunk_up)[:, None] * trunk_up
            lateral = _unit(lateral, np.array([1.0, 0.0, 0.0]))
            forward = np.cross(trunk_up, lateral)
            angles[:, column[f"{side}_{joint}_swing"]] = np.arctan2(
                sign * np.einsum("fi,fi->f", limb, lateral), np.einsum("fi,fi->f", limb, forward))
    angles[:, column["trunk_lean"]] = _angle(trunk_up, np.broadcast_to(UP, trunk_up.shape))
    flat_shoulders = shoulder_line * [1.0, 0.0, 1.0]
    flat_hips = hip_line * [1.0, 0.0, 1.0]
    twist_sin = np.cross(flat_hips, flat_shoulders)[:, 1]
    angles[:, column["trunk_twist"]] = np.arctan2(
        twist_sin, np.einsum("fi,fi->f", flat_hips, flat_shoulders))
    return angles


# --- results ----------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Pose:
    """The player's pose at ``t_s``: joint positions ``(22, 3)`` and confidence ``(22,)``;
    local rotations and joint angles are computed when first asked for."""

    t_s: float
    positions_m: np.ndarray
    confidence: np.ndarray
    marker_confidence: np.ndarray
    skeleton: Skeleton = field(repr=False)

    @cached_property
    def local_quats(self) -> np.ndarray:
        """Local rotations ``(22, 4)`` xyzw of the game skeleton (root rotation first)."""
        return pose_from_positions(self.skeleton, self.positions_m[None])[1][0]

    @property
    def root_position_m(self) -> np.ndarray:
        return self.positions_m[0]

    @cached_property
    def joint_angles(self) -> np.ndarray:
        """:data:`JOINT_ANGLES` ``(K,)`` in radians."""
        return joint_angles(self.positions_m[None])[0]


@dataclass(frozen=True, eq=False)
class PoseBatch:
    """Poses of a whole recording: ``t_s`` ``(F,)``, positions ``(F, 22, 3)``, confidence
    ``(F, 22)``, marker confidence ``(F, 5)``; rotations and angles on demand."""

    t_s: np.ndarray
    positions_m: np.ndarray
    confidence: np.ndarray
    marker_confidence: np.ndarray
    skeleton: Skeleton = field(repr=False)

    @cached_property
    def local_quats(self) -> np.ndarray:
        """Local rotations ``(F, 22, 4)``."""
        return pose_from_positions(self.skeleton, self.positions_m)[1]

    @cached_property
    def joint_angles(self) -> np.ndarray:
        """:data:`JOINT_ANGLES` ``(F, K)``."""
        return joint_angles(self.positions_m)

    def __len__(self) -> int:
        return len(self.t_s)

    def __getitem__(self, frame: int) -> Pose:
        return Pose(float(self.t_s[frame]), self.positions_m[frame], self.confidence[frame],
                    self.marker_confidence[frame], self.skeleton)


def reconstruct(calibration: BodyCalibration, t_s: np.ndarray, positions_m: np.ndarray,
                visible: np.ndarray | None = None, estimated: np.ndarray | None = None
                ) -> PoseBatch:
    """Poses of a whole recording ``(F, 5, 3)``, as :class:`Reconstructor` would give them one
    frame at a time."""
    positions = np.asarray(positions_m, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64).reshape(-1)
    if positions.shape != (len(t), len(MARKERS), 3):
        raise ValueError(f"positions must be ({len(t)}, 5, 3), got {positions.shape}")
    seen = np.isfinite(positions).all(axis=2)
    if visible is not None:
        seen &= np.asarray(visible, dtype=bool).reshape(seen.shape)
    flagged = (np.zeros_like(seen) if estimated is None
               else np.asarray(estimated, dtype=bool).reshape(seen.shape))
    setup = _Setup.of(calibration)
    if len(t) == 0:
        empty = np.empty((0, len(GAME_JOINTS)))
        return PoseBatch(t, np.empty((0, len(GAME_JOINTS), 3)), empty,
                         np.empty((0, len(MARKERS))), setup.skeleton)
    markers, _ = _hold_batch(positions, seen, setup.rest_markers_m)
    right = _smooth_batch(_raw_right(setup, markers), None)
    joints = _solve(setup, markers, right)
    marker_confidence = _marker_confidence(seen, flagged & seen)
    return PoseBatch(t, joints, _confidence(marker_confidence), marker_confidence,
                     setup.skeleton)


class Reconstructor:
    """The live path: one :class:`MarkerFrame` in, one :class:`Pose` out, in time order.

    State: the last seen position of each marker and the smoothed heading.
    """

    def __init__(self, calibration: BodyCalibration) -> None:
        self._setup = _Setup.of(calibration)
        self._last = self._setup.rest_markers_m.copy()
        self._right: np.ndarray | None = None

    @property
    def calibration(self) -> BodyCalibration:
        return self._setup.calibration

    def update(self, frame: MarkerFrame) -> Pose:
        seen = frame.visible
        positions = frame.positions_m
        last = self._last
        last[seen] = positions[seen]
        markers = last[None]
        raw = _raw_right(self._setup, markers)[0]
        right = raw if self._right is None else SMOOTHING * raw + (1.0 - SMOOTHING) * self._right
        self._right = right
        joints = _solve(self._setup, markers, right[None])[0]
        marker_confidence = _marker_confidence(seen, frame.estimated)[None]
        return Pose(frame.t_s, joints, _confidence(marker_confidence)[0], marker_confidence[0],
                    self._setup.skeleton)
