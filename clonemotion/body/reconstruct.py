"""A full game-skeleton pose from the five markers and the calibrated body, every frame.

Two paths give the same result: :class:`Reconstructor` takes one
:class:`~clonemotion.tracking.frame.MarkerFrame` at a time (live play), :func:`reconstruct`
takes a whole recording at once, vectorised over frames (replays, evaluation). The batch path
runs numpy stage functions over all frames; the live path runs the same stages in plain floats
(numpy's per-call overhead on 3-vectors would cost it about 0.7 ms a frame instead of well under
0.1 ms). A test holds the two paths equal to 1e-9, held markers and smoothing included.

The stages, per frame:

1. **Hold.** A marker the tracker lost keeps its last seen position (before it was ever seen:
   where the calibration pose had it), and everything that hangs on it gets a low confidence.
   Nothing NaN goes further.
2. **Heading.** The body's right axis is the horizontal sum of the feet line, the hands line
   (``HANDS_IN_HEADING`` of its weight) and the calibrated facing (a prior of weight
   ``FACING_PRIOR``, as if the feet were that many metres apart along it: a tennis serve
   stands side-on, a dancer faces the screen), smoothed by an exponential filter
   whose lag is at most one frame (``SMOOTHING`` is the new frame's weight; the lag at low
   frequencies is ``(1 - a) / a`` frames). Forward is ``up x right``.
3. **Joints of the markers.** Head joint and ankles are the markers less their calibrated
   offsets (body frame); a hand marker stays a target at ``hand_along_m`` beyond the wrist.
4. **Root and trunk.** The pelvis is one straight trunk (spine + neck + head) from the head
   joint. Across, it stands the posture's ``pelvis_forward_m`` in front of the head joint and
   moves toward the supporting feet (the lower one weighs more) by ``BALANCE`` of the head's
   offset from them forward and ``BALANCE_SIDE`` sideways; its height follows from the trunk
   length; it is then lowered where a standing leg could not reach its ankle. Chest, neck,
   head and head top lie along the pelvis -> head line.
5. **Shoulders and hips** at half their widths either side of the chest and pelvis, along the
   heading's right axis (the shoulders turned toward the hands line: the upper body twists,
   and each shoulder bone turned forward by the posture's protraction).
6. **Limbs** by analytic two-bone IK (:func:`clonemotion.kinematics.ik.two_bone_ik`) with poles
   measured on the tennis serve with the songs held: elbows bend out, back and down (the pole
   is outward, as much backward and half as much down the trunk), knees forward along the
   heading, a little out and down. Hands continue the forearm; feet point forward along the
   heading.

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
# The constants below were measured: fitted (Nelder-Mead) on the first half of the corpus tennis
# serve against joint centres, with the bundled songs held under 3 cm over all joints, and
# checked on the second half (see benchmarks/body.py).
HANDS_IN_HEADING = 0.44
FACING_PRIOR = 0.39
# The pelvis moves across toward the supporting feet by these shares of the head's offset from
# them, forward and sideways (more than all of it forward: the hips swing back past the feet
# as the head leans over them).
BALANCE = 1.32
BALANCE_SIDE = 0.74
MAX_TRUNK_ACROSS = 0.8
STANDING_LIFT_M = 0.05
# A foot this far above the other carries half the weight it would on the floor.
SUPPORT_SOFTNESS_M = 0.05
SHOULDERS_TO_HANDS = 0.35
LEG_REACH = 1.0  # of thigh + shin: a standing leg may be straight
# Poles in the body frame (up, forward, outward).
ELBOW_POLE = (-0.5, -1.0, 1.0)
KNEE_POLE = (-0.6, 1.0, 0.3)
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


@dataclass(frozen=True, eq=False)
class _Setup:
    """What the stages need from the calibration, computed once."""

    calibration: BodyCalibration
    skeleton: Skeleton
    rest_markers_m: np.ndarray  # (5, 3) where the calibration pose had the markers
    facing_right: np.ndarray  # (3,)
    upper_m: np.ndarray  # (4,) upper bone of left arm, right arm, left leg, right leg
    lower_m: np.ndarray  # (4,) lower bone, the arms' to their marker

    @cached_property
    def facing_right_tuple(self) -> tuple[float, float, float]:
        return tuple(float(v) for v in self.facing_right)  # type: ignore[return-value]

    @cached_property
    def upper_m_tuple(self) -> tuple[float, ...]:
        return tuple(float(v) for v in self.upper_m)

    @cached_property
    def lower_m_tuple(self) -> tuple[float, ...]:
        return tuple(float(v) for v in self.lower_m)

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

_SIDES = np.array([-1.0, 1.0])[None, :, None]  # left, right


def _solve(setup: _Setup, markers: np.ndarray, right_smoothed: np.ndarray) -> np.ndarray:
    """Joint positions ``(F, 22, 3)`` from held markers ``(F, 5, 3)`` and the smoothed right
    axis ``(F, 3)``."""
    right = _unit(right_smoothed, setup.facing_right)
    head, ankles = _marker_joints(setup, markers, right)
    return _skeleton(setup, markers, right, head, ankles, _pelvis(setup, head, ankles, right))


def _marker_joints(setup: _Setup, markers: np.ndarray, right: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Stage 3: the head joint ``(F, 3)`` and the ankles ``(F, 2, 3)`` (left, right), the
    markers less their offsets in the body frame of the unit right axis ``(F, 3)``."""
    offsets = setup.calibration.offsets
    forward = np.cross(UP, right)
    head = markers[:, HEAD] - offsets.head_up_m * UP - offsets.head_forward_m * forward
    foot_offset = (offsets.foot_up_m * UP + offsets.foot_forward_m * forward)[:, None] \
        + offsets.foot_out_m * _SIDES * right[:, None]
    return head, markers[:, [LEFT_FOOT, RIGHT_FOOT]] - foot_offset


def _pelvis(setup: _Setup, head: np.ndarray, ankles: np.ndarray, right: np.ndarray
            ) -> np.ndarray:
    """Stage 4: the pelvis ``(F, 3)`` from the head joint, the ankles and the right axis."""
    body, posture = setup.calibration.body, setup.calibration.posture
    forward = np.cross(UP, right)
    side = _SIDES
    # Pelvis: one trunk length (spine + neck + head) from the head joint. Across: in front of
    # the head by the standing posture's plumb offset, and drawn toward the supporting feet
    # (``BALANCE`` of the head's offset from them); its height then follows from the trunk
    # length, lowered where a standing leg could not reach its ankle.
    heights = ankles[..., 1]
    standing = heights - heights.min(axis=1, keepdims=True) < STANDING_LIFT_M
    weight = 1.0 / (SUPPORT_SOFTNESS_M + heights - heights.min(axis=1, keepdims=True))
    # Each foot holds up its own hip: the pelvis it supports is half a hip width inward.
    supported = ankles - (0.5 * body.hip_width_m) * side * right[:, None]
    support = np.einsum("fs,fsi->fi", weight, supported) / weight.sum(axis=1)[:, None]
    trunk_m = body.spine_m + body.neck_m + body.head_m
    reach_m = LEG_REACH * (body.thigh_m + body.shin_m)
    away = support - head
    away_forward = np.einsum("fi,fi->f", away, forward)[:, None] * forward
    across = (posture.pelvis_forward_m * forward + BALANCE * away_forward
              + BALANCE_SIDE * (away - away_forward))
    across[:, 1] = 0.0
    across_m = np.sqrt(np.einsum("fi,fi->f", across, across))
    limit_m = MAX_TRUNK_ACROSS * trunk_m
    across *= (np.minimum(across_m, limit_m) / np.maximum(across_m, 1e-9))[:, None]
    across_m = np.minimum(across_m, limit_m)
    pelvis = head + across
    pelvis[:, 1] = head[:, 1] - np.sqrt(trunk_m ** 2 - across_m ** 2)
    # Lower the pelvis where a standing leg could not reach its ankle from it.
    hips = pelvis[:, None] + (0.5 * body.hip_width_m) * side * right[:, None]
    to_ankle = ankles - hips
    flat_sq = to_ankle[..., 0] ** 2 + to_ankle[..., 2] ** 2
    drop = -to_ankle[..., 1] - np.sqrt(np.maximum(reach_m ** 2 - flat_sq, 0.0))
    drop = np.maximum(np.where(standing, drop, 0.0).max(axis=1), 0.0)
    pelvis[:, 1] -= drop
    return pelvis


def _skeleton(setup: _Setup, markers: np.ndarray, right: np.ndarray, head: np.ndarray,
              ankles: np.ndarray, pelvis: np.ndarray) -> np.ndarray:
    """Stages 5 and 6: joint positions ``(F, 22, 3)`` hung from the pelvis ``(F, 3)``, given
    the held markers, the unit right axis and the marker joints. (The benchmark also hangs
    them from the true pelvis and heading, to measure what the limbs alone cost.)"""
    body, posture = setup.calibration.body, setup.calibration.posture
    frames = len(markers)
    forward = np.cross(UP, right)
    side = _SIDES
    out = np.empty((frames, len(GAME_JOINTS), 3))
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
    # The glenohumeral joints lie in front of the spine: each shoulder bone turns forward by
    # the posture's protraction from the shoulder line.
    shoulder_forward = np.cross(up_trunk, shoulder_right)
    turn = posture.shoulder_protraction_rad
    shoulders = chest[:, None] + (0.5 * body.shoulder_width_m) * (
        math.cos(turn) * side * shoulder_right[:, None]
        + math.sin(turn) * shoulder_forward[:, None])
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


def _confidence_sources() -> np.ndarray:
    """For each joint, the marker it hangs on (5 = the trunk: the head and a foot)."""
    source = np.full(len(GAME_JOINTS), len(MARKERS))
    source[[J["head"], J["head_end"]]] = HEAD
    for side, hand, foot in (("left", LEFT_HAND, LEFT_FOOT), ("right", RIGHT_HAND, RIGHT_FOOT)):
        for name in _ARM_JOINTS:
            source[J[f"{side}_{name}"]] = hand
        for name in _LEG_JOINTS:
            source[J[f"{side}_{name}"]] = foot
    return source


_CONFIDENCE_SOURCE = _confidence_sources()
_HANGS_ON_TRUNK = ~np.isin(_CONFIDENCE_SOURCE, (HEAD,))


def _confidence(marker_confidence: np.ndarray) -> np.ndarray:
    """Per-joint confidence ``(F, 22)`` from the markers' ``(F, 5)``: a limb is as sure as its
    marker and the trunk it hangs from; the trunk as the head and the surer foot."""
    c = marker_confidence
    trunk = np.minimum(c[:, HEAD], np.maximum(c[:, LEFT_FOOT], c[:, RIGHT_FOOT]))
    both = np.concatenate((c, trunk[:, None]), axis=1)[:, _CONFIDENCE_SOURCE]
    return np.where(_HANGS_ON_TRUNK, np.minimum(both, trunk[:, None]), both)


def _marker_confidence(seen: np.ndarray, estimated: np.ndarray) -> np.ndarray:
    return np.where(seen, np.where(estimated, ESTIMATED, SEEN), HELD)


# --- the live path: the same stages for one frame, in plain floats -------------------------
# numpy's per-call overhead (a microsecond or more per operation on 3-vectors) would cost the
# live path about 0.7 ms a frame; these mirror _raw_right and _solve operation by operation
# (a test holds the two paths equal to 1e-9).

def _unit3(x: float, y: float, z: float, fallback: tuple[float, float, float]
           ) -> tuple[float, float, float]:
    length = math.sqrt(x * x + y * y + z * z)
    if length > 1e-9:
        return x / length, y / length, z / length
    return fallback


def _raw_right_one(setup: _Setup, m: list[list[float]]) -> tuple[float, float, float]:
    fx, _, fz = setup.facing_right_tuple
    x = m[RIGHT_FOOT][0] - m[LEFT_FOOT][0] + HANDS_IN_HEADING * (m[RIGHT_HAND][0]
                                                                 - m[LEFT_HAND][0])
    z = m[RIGHT_FOOT][2] - m[LEFT_FOOT][2] + HANDS_IN_HEADING * (m[RIGHT_HAND][2]
                                                                 - m[LEFT_HAND][2])
    return _unit3(x + FACING_PRIOR * fx, 0.0, z + FACING_PRIOR * fz, setup.facing_right_tuple)


def _two_bone_one(root, target, upper, lower, pole):
    """:func:`clonemotion.kinematics.ik.two_bone_ik` for one limb starting straight down."""
    rx, ry, rz = root
    dx, dy, dz = target[0] - rx, target[1] - ry, target[2] - rz
    distance = math.sqrt(dx * dx + dy * dy + dz * dz)
    if math.isfinite(distance) and distance > 1e-12:
        dx, dy, dz = dx / distance, dy / distance, dz / distance
    else:
        dx, dy, dz = 0.0, -1.0, 0.0
        distance = upper + lower if not math.isfinite(distance) else distance
    reach = min(max(distance, abs(upper - lower)), upper + lower)
    # Bend toward the pole's part across the line; failing that, the rest bend's (straight
    # down), then a fixed perpendicular (as _any_perpendicular).
    bend = None
    for vx, vy, vz in (pole, (0.0, -upper, 0.0)):
        along = vx * dx + vy * dy + vz * dz
        px, py, pz = vx - along * dx, vy - along * dy, vz - along * dz
        length = math.sqrt(px * px + py * py + pz * pz)
        if math.isfinite(length) and length > 1e-12:
            bend = (px / length, py / length, pz / length)
            break
    if bend is None:
        hx, hy, hz = (0.0, 1.0, 0.0) if abs(dy) < 0.9 else (0.0, 0.0, 1.0)
        bx, by, bz = dy * hz - dz * hy, dz * hx - dx * hz, dx * hy - dy * hx
        length = math.sqrt(bx * bx + by * by + bz * bz)
        bend = (bx / length, by / length, bz / length) if length > 1e-12 else (1.0, 0.0, 0.0)
    along = (upper * upper - lower * lower + reach * reach) / (2.0 * reach) \
        if reach > 1e-12 else 0.0
    along = min(max(along, -upper), upper)
    height = math.sqrt(max(upper * upper - along * along, 0.0))
    mid = (rx + along * dx + height * bend[0], ry + along * dy + height * bend[1],
           rz + along * dz + height * bend[2])
    end = (rx + reach * dx, ry + reach * dy, rz + reach * dz)
    return mid, end


def _solve_one(setup: _Setup, m: list[list[float]], right: tuple[float, float, float]
               ) -> list[float]:
    """:func:`_solve` for one frame: joint positions as 66 floats, joint by joint."""
    body, offsets = setup.calibration.body, setup.calibration.offsets
    rx, ry, rz = _unit3(*right, setup.facing_right_tuple)
    fx, fy, fz = rz, 0.0, -rx  # up x right
    hu, hf = offsets.head_up_m, offsets.head_forward_m
    head = (m[HEAD][0] - hf * fx, m[HEAD][1] - hu - hf * fy, m[HEAD][2] - hf * fz)
    ankles = []
    for marker, sign in ((LEFT_FOOT, -1.0), (RIGHT_FOOT, 1.0)):
        out_m = offsets.foot_out_m * sign
        ankles.append((
            m[marker][0] - (offsets.foot_forward_m * fx + out_m * rx),
            m[marker][1] - (offsets.foot_up_m + offsets.foot_forward_m * fy + out_m * ry),
            m[marker][2] - (offsets.foot_forward_m * fz + out_m * rz)))
    lowest = min(ankles[0][1], ankles[1][1])
    weights = [1.0 / (SUPPORT_SOFTNESS_M + a[1] - lowest) for a in ankles]
    total = weights[0] + weights[1]
    half_hips = 0.5 * body.hip_width_m
    inward = (half_hips * rx, half_hips * ry, half_hips * rz)  # the left hip's way to the pelvis
    (a0x, a0y, a0z), (a1x, a1y, a1z) = ankles
    w0, w1 = weights[0] / total, weights[1] / total
    support = (w0 * (a0x + inward[0]) + w1 * (a1x - inward[0]),
               w0 * (a0y + inward[1]) + w1 * (a1y - inward[1]),
               w0 * (a0z + inward[2]) + w1 * (a1z - inward[2]))
    trunk_m = body.spine_m + body.neck_m + body.head_m
    reach_m = LEG_REACH * (body.thigh_m + body.shin_m)
    ax, az = support[0] - head[0], support[2] - head[2]
    along = ax * fx + az * fz
    ahead = setup.calibration.posture.pelvis_forward_m
    sx_ = ahead * fx + BALANCE * along * fx + BALANCE_SIDE * (ax - along * fx)
    sz_ = ahead * fz + BALANCE * along * fz + BALANCE_SIDE * (az - along * fz)
    across_m = math.sqrt(sx_ * sx_ + sz_ * sz_)
    limit_m = MAX_TRUNK_ACROSS * trunk_m
    shrink = min(across_m, limit_m) / max(across_m, 1e-9)
    across_m = min(across_m, limit_m)
    pelvis = [head[0] + sx_ * shrink, head[1] - math.sqrt(trunk_m ** 2 - across_m ** 2),
              head[2] + sz_ * shrink]
    drop = 0.0
    for ankle, sign in zip(ankles, (-1.0, 1.0)):
        if ankle[1] - lowest < STANDING_LIFT_M:
            tx = ankle[0] - (pelvis[0] + half_hips * sign * rx)
            ty = ankle[1] - (pelvis[1] + half_hips * sign * ry)
            tz = ankle[2] - (pelvis[2] + half_hips * sign * rz)
            drop = max(drop, -ty - math.sqrt(max(reach_m ** 2 - (tx * tx + tz * tz), 0.0)))
    pelvis[1] -= drop
    px, py, pz = pelvis
    up = _unit3(head[0] - px, head[1] - py, head[2] - pz, (0.0, 1.0, 0.0))
    out = [0.0] * (3 * len(GAME_JOINTS))  # flat: np.array of floats is twice as fast
    pelvis_t = (px, py, pz)
    spine_m, neck_m = body.spine_m, body.neck_m
    chest = (px + spine_m * up[0], py + spine_m * up[1], pz + spine_m * up[2])
    cx, cy, cz = chest
    neck_to_head = neck_m + body.head_m
    to_top = neck_to_head + body.head_top_m
    out[0:3] = out[3:6] = pelvis_t
    out[6:9] = chest
    out[9:12] = (cx + neck_m * up[0], cy + neck_m * up[1], cz + neck_m * up[2])
    out[12:15] = (cx + neck_to_head * up[0], cy + neck_to_head * up[1],
                  cz + neck_to_head * up[2])
    out[15:18] = (cx + to_top * up[0], cy + to_top * up[1], cz + to_top * up[2])

    lh, rh = m[LEFT_HAND], m[RIGHT_HAND]
    hands = _unit3(rh[0] - lh[0], rh[1] - lh[1], rh[2] - lh[2], (rx, ry, rz))
    sx, sy, sz = (rx + SHOULDERS_TO_HANDS * hands[0], ry + SHOULDERS_TO_HANDS * hands[1],
                  rz + SHOULDERS_TO_HANDS * hands[2])
    dot = sx * up[0] + sy * up[1] + sz * up[2]
    srx, sry, srz = _unit3(sx - dot * up[0], sy - dot * up[1], sz - dot * up[2], (rx, ry, rz))
    dot = rx * up[0] + ry * up[1] + rz * up[2]
    prx, pry, prz = _unit3(rx - dot * up[0], ry - dot * up[1], rz - dot * up[2], (rx, ry, rz))
    half_shoulders = 0.5 * body.shoulder_width_m
    turn = setup.calibration.posture.shoulder_protraction_rad
    cos_turn, ahead_shoulder = math.cos(turn), half_shoulders * math.sin(turn)
    sfx, sfy, sfz = (up[1] * srz - up[2] * sry, up[2] * srx - up[0] * srz,
                     up[0] * sry - up[1] * srx)  # up x shoulder right: the chest's forward
    forearm_m, hand_m, foot_m = body.forearm_m, body.hand_m, body.foot_m
    fdx, fdy, fdz = foot_m * _COS_30 * fx, foot_m * (_COS_30 * fy - 0.5), foot_m * _COS_30 * fz
    e0, e1, e2 = ELBOW_POLE
    k0, k1, k2 = KNEE_POLE
    arm_pole = (e0 * up[0] + e1 * fx, e0 * up[1] + e1 * fy, e0 * up[2] + e1 * fz)
    leg_pole = (k1 * fx, k0 + k1 * fy, k1 * fz)
    uppers, lowers = setup.upper_m_tuple, setup.lower_m_tuple
    for limb, sign, joints in ((0, -1.0, _LEFT_LIMB), (1, 1.0, _RIGHT_LIMB)):
        (shoulder_at, elbow_at, hand_at, hand_end_at, hip_at, knee_at, foot_at,
         foot_end_at) = joints
        hs = half_shoulders * sign * cos_turn
        shoulder = (cx + hs * srx + ahead_shoulder * sfx, cy + hs * sry + ahead_shoulder * sfy,
                    cz + hs * srz + ahead_shoulder * sfz)
        es = e2 * sign
        pole = (arm_pole[0] + es * srx, arm_pole[1] + es * sry, arm_pole[2] + es * srz)
        elbow, end = _two_bone_one(shoulder, rh if limb else lh, uppers[limb], lowers[limb],
                                   pole)
        lx_, ly_, lz_ = _unit3(end[0] - elbow[0], end[1] - elbow[1], end[2] - elbow[2],
                               (0.0, -1.0, 0.0))
        wx, wy, wz = (elbow[0] + forearm_m * lx_, elbow[1] + forearm_m * ly_,
                      elbow[2] + forearm_m * lz_)
        out[shoulder_at:shoulder_at + 3] = shoulder
        out[elbow_at:elbow_at + 3] = elbow
        out[hand_at:hand_at + 3] = (wx, wy, wz)
        out[hand_end_at:hand_end_at + 3] = (wx + hand_m * lx_, wy + hand_m * ly_,
                                            wz + hand_m * lz_)
        hh = half_hips * sign
        hip = (px + hh * prx, py + hh * pry, pz + hh * prz)
        ks = k2 * sign
        pole = (leg_pole[0] + ks * prx, leg_pole[1] + ks * pry, leg_pole[2] + ks * prz)
        knee, ankle = _two_bone_one(hip, ankles[limb], uppers[2 + limb], lowers[2 + limb],
                                    pole)
        out[hip_at:hip_at + 3] = hip
        out[knee_at:knee_at + 3] = knee
        out[foot_at:foot_at + 3] = ankle
        out[foot_end_at:foot_end_at + 3] = (ankle[0] + fdx, ankle[1] + fdy,
                                            ankle[2] + fdz)
    return out


def _limb_joints(side: str) -> tuple[int, ...]:
    """Where each joint of a side's arm and leg starts in the flat output."""
    return tuple(3 * J[f"{side}_{name}"] for name in (
        "shoulder", "elbow", "hand", "hand_end", "hip", "knee", "foot", "foot_end"))


_LEFT_LIMB, _RIGHT_LIMB = _limb_joints("left"), _limb_joints("right")
assert GAME_JOINTS[:6] == ("pelvis", "spine", "chest", "neck", "head", "head_end")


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
        self._right: tuple[float, float, float] | None = None
        self._confidences: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def calibration(self) -> BodyCalibration:
        return self._setup.calibration

    def update(self, frame: MarkerFrame) -> Pose:
        seen = frame.visible
        last = self._last
        last[seen] = frame.positions_m[seen]
        markers = last.tolist()
        raw = _raw_right_one(self._setup, markers)
        previous = self._right
        if previous is None:
            right = raw
        else:
            a, keep = SMOOTHING, 1.0 - SMOOTHING
            right = (a * raw[0] + keep * previous[0], a * raw[1] + keep * previous[1],
                     a * raw[2] + keep * previous[2])
        self._right = right
        joints = np.array(_solve_one(self._setup, markers, right)).reshape(-1, 3)
        key = seen.tobytes() + frame.estimated.tobytes()
        confidences = self._confidences.get(key)
        if confidences is None:  # a few hundred patterns at most: computed once each
            marker_confidence = _marker_confidence(seen, frame.estimated)
            joint_confidence = _confidence(marker_confidence[None])[0]
            marker_confidence.setflags(write=False)
            joint_confidence.setflags(write=False)
            confidences = self._confidences[key] = (joint_confidence, marker_confidence)
        return Pose(frame.t_s, joints, confidences[0], confidences[1], self._setup.skeleton)
