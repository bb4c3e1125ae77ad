"""Body calibration: the player's size from a held T-pose (or A-pose) of the five markers.

The player stands facing the screen, feet on the floor, both arms raised to the sides, and holds
still for about two seconds. From the median of the five markers over the hold:

- **facing**: the body's right axis is the horizontal line from the left hand to the right hand
  (weighted with the line between the feet); forward is ``up x right``. Stored as a yaw angle
  ``facing_rad`` about +Y that turns the game's -Z onto the player's forward, so
  ``forward = (-sin yaw, 0, -cos yaw)``.
- **stature** from the height of the head joint: every segment below the skull base adds up to
  ``1 - RATIOS["head_top_m"]`` of the stature (see :mod:`clonemotion.kinematics.body`).
- **arms** are *measured*: the shoulders stand where the stature's proportions put them, and
  each wrist's distance from its shoulder is that arm's length (upper arm + forearm, split by the
  ratios). This works for any arm elevation from an A-pose (45°) to a T-pose (90°) and beyond.
- **legs, trunk and widths** follow the stature's proportions: five markers in one pose cannot
  see the hips or the knees. Leg length is reported as it follows.

**Proportions and posture** (:class:`Posture`) depend on what the markers stand for. Markers
made from a game-skeleton motion (placement ``joints``) come with the game's own proportions
(:data:`~clonemotion.kinematics.body.RATIOS`, after Drillis & Contini, whose landmarks are on
the surface: the hip at the greater trochanter, the shoulder at the acromion) and the game
skeleton's posture (pelvis under the head, shoulders level with the chest). A real player's
game skeleton stands for the *joint centres*, so worn markers (``plug-in-gait``) use
joint-centre anthropometry (de Leva 1996, Table 1, men and women averaged): the hip joint
centres 0.49 of the stature below the vertex, shoulder to wrist 0.314 of the stature split
0.511 : 0.489 between upper arm and forearm; and the standing posture of a real body, whose
hip joint centres stand in front of the skull base and whose glenohumeral joints lie in front
of the spine (these two were measured on the first half of the corpus tennis serve, see
``benchmarks/body.py``).

Marker → joint offsets (:class:`MarkerOffsets`) say where a marker sits relative to the joint
it stands for. The head and foot offsets are kept in the **body frame** (the player's heading:
up, forward, outward), because five points give no orientation for the head or the feet, while
the heading is estimated every frame from all of them. The hand offset is a length **along the
forearm**: a marker on the fingers or the back of the hand continues the forearm in the
reconstruction's IK chain, which keeps the arm exact whatever the elbow does. The offsets come
from where the markers are worn (:data:`PLACEMENTS`), scaled to the player's stature; the foot
markers' height is measured, since the ankle joint's height is known from the stature.

A hold that is shaky or that lost markers for part of its frames still gives a body, with a
lower :attr:`BodyCalibration.confidence` and notes that say why; a pose that is not a
calibration pose is refused with a :class:`~clonemotion.errors.CalibrationError` that says what
to do ("raise both arms to the sides").

Shapes: ``t_s`` ``(F,)``; ``positions_m`` ``(F, 5, 3)`` in :data:`MARKERS` order, world frame;
``visible`` ``(F, 5)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from clonemotion.errors import BodyError, CalibrationError
from clonemotion.kinematics.body import RATIOS, Body
from clonemotion.kinematics.markers import MARKERS

HEAD, LEFT_HAND, RIGHT_HAND, LEFT_FOOT, RIGHT_FOOT = range(len(MARKERS))
UP = np.array([0.0, 1.0, 0.0])

# Fractions of the stature, from the ratios of Body.
_BELOW_HEAD_JOINT = 1.0 - RATIOS["head_top_m"]  # floor to the skull base
_ANKLE = 0.5 * RATIOS["foot_m"]  # floor to the ankle joint
_CHEST_BELOW_HEAD = RATIOS["neck_m"] + RATIOS["head_m"]  # shoulder line below the skull base
_ARM = RATIOS["upper_arm_m"] + RATIOS["forearm_m"]

HOLD_S = 2.0
# Arm elevation from hanging down (0°) accepted for a calibration pose: an A-pose to a little
# above a T-pose.
MIN_ELEVATION_RAD = math.radians(35.0)
MAX_ELEVATION_RAD = math.radians(120.0)
# Spread of the markers over the hold (90th percentile of the distance from their median, so a
# stray frame does not count) that halves the confidence, and the share of a hold a marker may
# miss before the calibration is refused.
SHAKE_HALF_M = 0.05
MIN_SEEN_SHARE = 0.5


@dataclass(frozen=True)
class MarkerOffsets:
    """Where each marker sits relative to its joint, in metres.

    Head and feet in the body frame (up, forward, and outward = away from the body's midline);
    the hand as a length along the forearm beyond the wrist.
    """

    head_up_m: float = 0.0
    head_forward_m: float = 0.0
    hand_along_m: float = 0.0
    foot_up_m: float = 0.0
    foot_forward_m: float = 0.0
    foot_out_m: float = 0.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or abs(value) > 0.3:
                raise CalibrationError(f"marker offset {name.removesuffix('_m')} of {value!r} "
                                       "m is not a marker on a body; offsets are under 0.3 m")

    def scaled(self, factor: float) -> MarkerOffsets:
        return MarkerOffsets(**{name: float(getattr(self, name) * factor)
                                for name in self.__dataclass_fields__})


# Where markers are worn, as offsets for a 1.72 m player (scaled to the player's stature):
# ``joints``: markers made from a motion, exactly on the joints; ``plug-in-gait``: the centroid
# of the four head markers (about 7 cm above and 2 cm in front of the skull base), the finger
# marker about 9 cm beyond the wrist, the lateral malleolus 4 cm outside the ankle centre
# (its height is measured).
PLACEMENTS: Mapping[str, MarkerOffsets] = {
    "joints": MarkerOffsets(),
    "plug-in-gait": MarkerOffsets(head_up_m=0.07, head_forward_m=0.02, hand_along_m=0.09,
                                  foot_out_m=0.04),
}
_PLACEMENT_STATURE_M = 1.72


@dataclass(frozen=True)
class Posture:
    """How a body's joints stand relative to the line from the pelvis to the head joint.

    ``pelvis_forward_m``: how far the pelvis (the hip joint centres' midpoint) stands in front of
    the head joint when the player stands upright; ``shoulder_protraction_rad``: how far each
    shoulder bone turns forward from the shoulder line (the glenohumeral joints lie in front of
    the spine); ``joint_centres``: the segments follow joint-centre proportions (see the module
    docstring) rather than the game's ratios.
    """

    pelvis_forward_m: float = 0.0
    shoulder_protraction_rad: float = 0.0
    joint_centres: bool = False

    def __post_init__(self) -> None:
        for name, limit in (("pelvis_forward_m", 0.3), ("shoulder_protraction_rad", 1.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or abs(value) > limit:
                raise CalibrationError(f"posture {name.removesuffix('_m')} of {value!r} is not "
                                       f"a person's; it is under {limit:g}")

    def scaled(self, factor: float) -> Posture:
        return Posture(pelvis_forward_m=float(self.pelvis_forward_m * factor),
                       shoulder_protraction_rad=self.shoulder_protraction_rad,
                       joint_centres=self.joint_centres)


# The posture that goes with each placement, for a 1.72 m player (scaled to the stature).
POSTURES: Mapping[str, Posture] = {
    "joints": Posture(),
    "plug-in-gait": Posture(pelvis_forward_m=0.053, shoulder_protraction_rad=0.40,
                            joint_centres=True),
}
# Joint-centre proportions (de Leva 1996, Table 1; men and women averaged), fractions of the
# stature: vertex to the hip joint centres' midpoint, shoulder to wrist joint centre, and the
# upper arm's share of it.
JOINT_CENTRE_PELVIS_BELOW_VERTEX = 0.49
JOINT_CENTRE_ARM = 0.314
JOINT_CENTRE_UPPER_ARM_SHARE = 0.511


@dataclass(frozen=True)
class BodyCalibration:
    """A player's body, where the markers sit on it, the way they faced, and how sure it is.

    ``confidence`` is 1 for a steady, fully seen hold of a clean T-pose and falls toward 0 with
    shaking, lost markers and left/right disagreement; ``notes`` say why in the player's words.
    ``origin_m`` is the point between the ankles during the hold (the reconstruction's guess for
    markers it has never seen); ``posture`` how the joints stand on the trunk line.
    """

    body: Body
    offsets: MarkerOffsets = field(default_factory=MarkerOffsets)
    posture: Posture = field(default_factory=Posture)
    facing_rad: float = 0.0
    confidence: float = 1.0
    notes: tuple[str, ...] = ()
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not math.isfinite(self.facing_rad):
            raise CalibrationError(f"a facing of {self.facing_rad!r} rad is not a direction")
        if not (isinstance(self.confidence, (int, float)) and 0.0 <= self.confidence <= 1.0):
            raise CalibrationError(f"a calibration confidence is 0 to 1, not {self.confidence!r}")
        origin = tuple(float(v) for v in self.origin_m)
        if len(origin) != 3 or not all(map(math.isfinite, origin)):
            raise CalibrationError(f"the calibration origin must be 3 finite metres, not "
                                   f"{self.origin_m!r}")
        object.__setattr__(self, "origin_m", origin)

    @property
    def forward(self) -> np.ndarray:
        """The player's forward direction during the calibration (unit, horizontal)."""
        return np.array([-math.sin(self.facing_rad), 0.0, -math.cos(self.facing_rad)])

    @property
    def stature_m(self) -> float:
        return self.body.stature_m

    @property
    def arm_span_m(self) -> float:
        """Fingertip to fingertip in a T-pose."""
        b = self.body
        return b.shoulder_width_m + 2.0 * (b.upper_arm_m + b.forearm_m + b.hand_m)

    @property
    def leg_length_m(self) -> float:
        """Hip joint to the floor, standing."""
        b = self.body
        return b.thigh_m + b.shin_m + 0.5 * b.foot_m


def _horizontal_unit(vector: np.ndarray) -> tuple[np.ndarray, float]:
    flat = np.array([vector[0], 0.0, vector[2]])
    length = float(np.linalg.norm(flat))
    return (flat / length if length > 1e-9 else np.array([1.0, 0.0, 0.0])), length


def hold_window(t_s: np.ndarray, positions_m: np.ndarray, visible: np.ndarray, *,
                start_s: float | None = None, hold_s: float = HOLD_S) -> np.ndarray:
    """Indices of the frames of the hold: from ``start_s`` for ``hold_s``, or, without a start,
    the stillest ``hold_s`` of the take (least marker movement, lost markers counting as
    movement)."""
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or len(t) == 0:
        raise CalibrationError("a calibration needs marker frames; the recording is empty")
    if not (math.isfinite(hold_s) and hold_s > 0):
        raise CalibrationError(f"a hold of {hold_s!r} s is not a length of time; give seconds")
    if start_s is not None:
        chosen = np.flatnonzero((t >= start_s - 1e-9) & (t <= start_s + hold_s + 1e-9))
        if len(chosen) == 0:
            raise CalibrationError(
                f"no marker frames between {start_s:g} s and {start_s + hold_s:g} s; the "
                f"recording runs from {t[0]:g} to {t[-1]:g} s")
        return chosen
    frames = len(t)
    step_s = float(np.median(np.diff(t))) if frames > 1 else 1.0
    window = max(1, min(frames, int(round(hold_s / max(step_s, 1e-9))) + 1))
    # Movement of each frame: summed marker speed, with a lost marker as 1 m a frame.
    moved = np.linalg.norm(np.diff(positions_m, axis=0), axis=2)
    lost = ~(visible[1:] & visible[:-1])
    cost = np.concatenate(([0.0], np.where(lost | ~np.isfinite(moved), 1.0, moved).sum(axis=1)))
    cost[0] = float((~visible[0]).sum())
    running = np.concatenate(([0.0], np.cumsum(cost)))
    totals = running[window:] - running[:-window]
    first = int(np.argmin(totals))
    return np.arange(first, first + window)


def calibrate(t_s: np.ndarray, positions_m: np.ndarray, visible: np.ndarray | None = None, *,
              placement: str | MarkerOffsets = "joints", start_s: float | None = None,
              hold_s: float = HOLD_S, standing: bool = False) -> BodyCalibration:
    """The body of a player holding a calibration pose (see the module docstring).

    ``placement`` names where the markers are worn (:data:`PLACEMENTS`, with the posture of
    :data:`POSTURES`) or gives the offsets of a 1.72 m player (game-skeleton posture); they are
    scaled to the measured stature. ``standing=True`` accepts a
    player standing with the arms down (a recording that has no T-pose, a player who cannot
    raise the arms): the arms then follow the stature's proportions, unmeasured, and the
    confidence is halved.
    """
    positions = np.asarray(positions_m, dtype=float)
    t = np.asarray(t_s, dtype=float).reshape(-1)
    if positions.shape != (len(t), len(MARKERS), 3):
        raise CalibrationError(f"a calibration needs ({len(t)}, 5, 3) marker positions, got "
                               f"{positions.shape}")
    seen = np.isfinite(positions).all(axis=2)
    if visible is not None:
        seen &= np.asarray(visible, dtype=bool).reshape(seen.shape)
    # Markers on the joints are on them: only a worn marker's height above its ankle is
    # measured.
    measure_feet = placement != "joints"
    if isinstance(placement, str):
        if placement not in PLACEMENTS:
            raise CalibrationError(f"no marker placement {placement!r}; the placements are "
                                   f"{', '.join(PLACEMENTS)}")
        offsets, posture = PLACEMENTS[placement], POSTURES[placement]
    else:
        offsets, posture = placement, Posture()
    chosen = hold_window(t, positions, seen, start_s=start_s, hold_s=hold_s)
    hold, hold_seen = positions[chosen], seen[chosen]
    share = hold_seen.mean(axis=0)
    for marker in np.flatnonzero(share < MIN_SEEN_SHARE):
        raise CalibrationError(
            f"the tracker saw your {MARKERS[marker].replace('_', ' ')} in only "
            f"{share[marker]:.0%} of the hold; check that marker and hold the pose in view")
    with np.errstate(all="ignore"):
        median = np.nanmedian(np.where(hold_seen[..., None], hold, np.nan), axis=0)
        distance = np.linalg.norm(hold - median, axis=2)
        spread = np.nanpercentile(np.where(hold_seen, distance, np.nan), 90, axis=0)
    return _calibrate_median(median, spread, share, offsets, posture, standing, measure_feet)


def _calibrate_median(median: np.ndarray, spread_m: np.ndarray, share: np.ndarray,
                      placement: MarkerOffsets, posture: Posture, standing: bool,
                      measure_feet: bool) -> BodyCalibration:
    head = median[HEAD]
    hands = median[[LEFT_HAND, RIGHT_HAND]]
    feet = median[[LEFT_FOOT, RIGHT_FOOT]]
    if head[1] < 0.8:
        raise CalibrationError("the head marker is below 0.8 m: stand up straight, facing the "
                               "screen, with the head marker on")
    if feet[:, 1].max() > 0.3 or abs(feet[0, 1] - feet[1, 1]) > 0.1:
        raise CalibrationError("stand on both feet: a foot marker is off the floor")
    if hands[:, 1].min() > head[1] + 0.15:
        raise CalibrationError("lower your arms to shoulder height, out to the sides")
    right, hand_gap = _horizontal_unit(hands[1] - hands[0])
    feet_right, _ = _horizontal_unit(feet[1] - feet[0])
    if standing:  # arms down: the feet line says as much about the facing as the hands
        right, _ = _horizontal_unit(hands[1] - hands[0] + feet[1] - feet[0])
    elif hand_gap < 0.45 * head[1]:
        raise CalibrationError("raise both arms to the sides")
    if float(right @ feet_right) < -0.2:
        raise CalibrationError("the left and right markers disagree (the hands cross or the "
                               "hand markers are swapped): face the screen, left hand to your "
                               "left")
    forward = np.cross(UP, right)
    facing_rad = math.atan2(-forward[0], -forward[2])

    # The head marker sits ``placement`` above its joint; the stature scales the placement,
    # and the head joint's height gives the stature: solve the two at once.
    scale_per_m = 1.0 / _PLACEMENT_STATURE_M
    stature_m = head[1] / (_BELOW_HEAD_JOINT + placement.head_up_m * scale_per_m)
    offsets = placement.scaled(stature_m * scale_per_m)
    head_joint = head - offsets.head_up_m * UP - offsets.head_forward_m * forward
    chest = head_joint - _CHEST_BELOW_HEAD * stature_m * UP
    half_shoulders = 0.5 * RATIOS["shoulder_width_m"] * stature_m
    shoulders = chest + np.array([-half_shoulders, half_shoulders])[:, None] * right
    outward = np.array([-1.0, 1.0])[:, None] * right
    arm_vectors = hands - shoulders
    arm_reach = np.linalg.norm(arm_vectors, axis=1)
    lateral = np.einsum("si,si->s", arm_vectors, outward)
    arm_ratio = JOINT_CENTRE_ARM if posture.joint_centres else _ARM
    if standing:
        arms_m = np.full(2, arm_ratio * stature_m)
    elif np.any(lateral < 0.5 * arm_reach):
        raise CalibrationError("raise both arms to the sides, not in front of you")
    elevation = np.arccos(np.clip(-arm_vectors[:, 1] / np.maximum(arm_reach, 1e-9), -1, 1))
    if not standing:
        if np.any(elevation < MIN_ELEVATION_RAD):
            raise CalibrationError("raise both arms to the sides")
        if np.any(elevation > MAX_ELEVATION_RAD):
            raise CalibrationError("lower your arms to shoulder height, out to the sides")
        arms_m = arm_reach - offsets.hand_along_m  # shoulder to wrist, each side
    arm_m = float(arms_m.mean())

    ankle_m = _ANKLE * stature_m
    foot_up_m = float(feet[:, 1].mean()) - ankle_m if measure_feet else offsets.foot_up_m
    offsets = MarkerOffsets(
        head_up_m=offsets.head_up_m, head_forward_m=offsets.head_forward_m,
        hand_along_m=offsets.hand_along_m, foot_up_m=float(np.clip(foot_up_m, -0.25, 0.25)),
        foot_forward_m=offsets.foot_forward_m, foot_out_m=offsets.foot_out_m)
    try:
        body = proportioned_body(stature_m, arm_m, joint_centres=posture.joint_centres)
    except BodyError as error:
        raise CalibrationError(f"the calibration pose gives an impossible body ({error}): "
                               "stand straight, feet on the floor, both arms out to the "
                               "sides") from None

    notes = []
    shake = float(np.nanmax(spread_m))
    steadiness = 0.5 ** (shake / SHAKE_HALF_M)
    if steadiness < 0.8:
        notes.append(f"the hold was shaky ({shake * 100:.0f} cm): hold still for two seconds")
    seen_share = float(share.min())
    if seen_share < 1.0:
        worst = MARKERS[int(np.argmin(share))].replace("_", " ")
        notes.append(f"the tracker lost your {worst} for {1 - seen_share:.0%} of the hold")
    asymmetry = float(abs(arms_m[0] - arms_m[1]) / max(arm_m, 1e-9))
    symmetry = 0.5 ** (asymmetry / 0.1)
    if symmetry < 0.8:
        notes.append("your arms measured unequal: stretch both arms fully to the sides")
    confidence = float(np.clip(steadiness * seen_share * symmetry, 0.0, 1.0))
    if standing:
        confidence *= 0.5
        notes.append("arms not measured (standing pose): they follow your height")
    origin = feet.mean(axis=0) - np.array([0.0, float(feet[:, 1].mean()), 0.0])
    return BodyCalibration(body=body, offsets=offsets, facing_rad=facing_rad,
                           posture=posture.scaled(stature_m * scale_per_m),
                           confidence=confidence, notes=tuple(notes),
                           origin_m=tuple(float(v) for v in origin))


def proportioned_body(stature_m: float, arm_m: float | None = None, *,
                      joint_centres: bool = False) -> Body:
    """The body of a stature by the proportions the calibration assumes (the game's ratios, or
    joint-centre proportions; see the module docstring), with a shoulder-to-wrist length
    ``arm_m`` when it was measured. Raises BodyError for a stature no player has."""
    lengths = {name: ratio * stature_m for name, ratio in RATIOS.items()}
    if arm_m is None:
        arm_m = (JOINT_CENTRE_ARM if joint_centres else _ARM) * stature_m
    upper_share = JOINT_CENTRE_UPPER_ARM_SHARE if joint_centres \
        else RATIOS["upper_arm_m"] / _ARM
    lengths["upper_arm_m"] = arm_m * upper_share
    lengths["forearm_m"] = arm_m * (1.0 - upper_share)
    if joint_centres:  # the hips lower: a longer trunk over shorter legs
        above_m = lengths["head_top_m"] + lengths["head_m"] + lengths["neck_m"]
        lengths["spine_m"] = JOINT_CENTRE_PELVIS_BELOW_VERTEX * stature_m - above_m
        legs_m = (1.0 - JOINT_CENTRE_PELVIS_BELOW_VERTEX - _ANKLE) * stature_m
        thigh_share = RATIOS["thigh_m"] / (RATIOS["thigh_m"] + RATIOS["shin_m"])
        lengths["thigh_m"] = legs_m * thigh_share
        lengths["shin_m"] = legs_m * (1.0 - thigh_share)
    return Body(**lengths)


def calibration_of_body(body: Body, *, facing_rad: float = 0.0,
                        offsets: MarkerOffsets | None = None) -> BodyCalibration:
    """A calibration for a body known by its lengths (a plain body file, a song's dancer):
    markers on the joints unless told otherwise, full confidence."""
    return BodyCalibration(body=body, offsets=offsets or MarkerOffsets(), facing_rad=facing_rad)


def calibration_pose(body: Body, *, facing_rad: float = 0.0,
                     origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
                     elevation_rad: float = math.pi / 2,
                     offsets: MarkerOffsets | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The game-skeleton joint positions ``(22, 3)`` and five marker positions ``(5, 3)`` of
    ``body`` standing in the calibration pose: arms raised ``elevation_rad`` from hanging down
    (pi/2 is a T-pose), ankles beside ``origin_m`` on the floor, facing ``facing_rad``; the
    markers sit ``offsets`` from their joints. What the calibration screen asks a player for,
    and what tests calibrate from."""
    from scipy.spatial.transform import Rotation

    from clonemotion.kinematics.fk import forward_kinematics
    from clonemotion.kinematics.game import GAME_JOINTS
    from clonemotion.kinematics.markers import marker_indices

    skeleton = body.skeleton()
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (1, len(GAME_JOINTS), 1))
    lower = math.pi / 2 - elevation_rad
    quats[0, GAME_JOINTS.index("left_shoulder")] = Rotation.from_rotvec([0, 0, lower]).as_quat()
    quats[0, GAME_JOINTS.index("right_shoulder")] = Rotation.from_rotvec(
        [0, 0, -lower]).as_quat()
    quats[0, 0] = Rotation.from_rotvec([0.0, facing_rad, 0.0]).as_quat()
    root = np.asarray(origin_m, dtype=float) + [0.0, body.thigh_m + body.shin_m
                                                + 0.5 * body.foot_m, 0.0]
    joints = forward_kinematics(skeleton, root[None], quats)[0]
    offsets = offsets or MarkerOffsets()
    forward = np.array([-math.sin(facing_rad), 0.0, -math.cos(facing_rad)])
    right = np.cross(forward, UP)
    markers = joints[marker_indices(skeleton)].copy()
    markers[HEAD] += offsets.head_up_m * UP + offsets.head_forward_m * forward
    for marker, elbow in ((LEFT_HAND, "left_elbow"), (RIGHT_HAND, "right_elbow")):
        along = markers[marker] - joints[GAME_JOINTS.index(elbow)]
        markers[marker] += offsets.hand_along_m * along / np.linalg.norm(along)
    for marker, side in ((LEFT_FOOT, -1.0), (RIGHT_FOOT, 1.0)):
        markers[marker] += (offsets.foot_up_m * UP + offsets.foot_forward_m * forward
                            + side * offsets.foot_out_m * right)
    return joints, markers
