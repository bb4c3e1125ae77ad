"""Putting a motion of any common rig onto the game skeleton.

A rig is recognised by name tables (CMU/Hahne, Bandai Namco, Mixamo, Blender-style ``.L/.R``
names, and the game skeleton itself); names are compared without case, separators (``_ . -``
and spaces) and namespace prefixes (``mixamorig:``). A custom map can name the source joint
for any game joint. Mapping works on positions: the source's joints are placed by its own FK,
the game skeleton's points are taken from them (the pelvis midway between the hips, the chest
midway between the shoulders), the whole motion is turned to face -Z at its first frame, moved
so its first frame stands over the origin and its feet on the floor, and the game skeleton is
posed along those points (:func:`clonemotion.kinematics.pose_from_positions`). Bone lengths are
the median distances in the source, so the mapped dancer keeps the source's proportions.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from clonemotion.errors import SkeletonMappingError
from clonemotion.kinematics import GAME_JOINTS, game_skeleton, pose_from_positions
from clonemotion.kinematics.game import DEFAULT_BONE_LENGTHS_M
from clonemotion.motion.motion import Motion

# The game joints that are read from the source; pelvis, spine and chest are derived.
MAPPED_JOINTS: tuple[str, ...] = tuple(j for j in GAME_JOINTS if j not in ("pelvis", "spine",
                                                                            "chest"))
# End points that may be missing or of zero length in a source rig; they are then extended
# from their bone's parent along the bone, in the default body's proportion.
_EXTENDABLE = {"head_end": "neck", "left_hand_end": "left_elbow",
               "right_hand_end": "right_elbow"}
_MIN_BONE_M = 0.01


def _sided(table: dict[str, str | tuple[str, ...]], left: str, right: str
           ) -> dict[str, tuple[str, ...]]:
    """A table for both sides from one written with ``{s}`` for the side's spelling."""
    result = {}
    for joint, names in table.items():
        names = (names,) if isinstance(names, str) else names
        if joint.startswith("side_"):
            result["left_" + joint[5:]] = tuple(n.format(s=left) for n in names)
            result["right_" + joint[5:]] = tuple(n.format(s=right) for n in names)
        else:
            result[joint] = names
    return result


# For each game joint, the source joint names to try in order.
RIGS: dict[str, dict[str, tuple[str, ...]]] = {
    "game": {joint: (joint,) for joint in MAPPED_JOINTS},
    "cmu": _sided({
        "neck": "Neck", "head": "Head", "head_end": "Head_end",
        "side_shoulder": "{s}Arm", "side_elbow": "{s}ForeArm", "side_hand": "{s}Hand",
        "side_hand_end": "{s}HandIndex1_end", "side_hip": "{s}UpLeg", "side_knee": "{s}Leg",
        "side_foot": "{s}Foot", "side_foot_end": ("{s}ToeBase", "{s}Foot_end"),
    }, "Left", "Right"),
    "bandai": _sided({
        "neck": "Neck", "head": "Head", "head_end": "Head_end",
        "side_shoulder": "UpperArm_{s}", "side_elbow": "LowerArm_{s}", "side_hand": "Hand_{s}",
        "side_hand_end": "Hand_{s}_end", "side_hip": "UpperLeg_{s}", "side_knee": "LowerLeg_{s}",
        "side_foot": "Foot_{s}", "side_foot_end": ("Toes_{s}", "Foot_{s}_end"),
    }, "L", "R"),
    "mixamo": _sided({
        "neck": "Neck", "head": "Head", "head_end": "HeadTop_End",
        "side_shoulder": "{s}Arm", "side_elbow": "{s}ForeArm", "side_hand": "{s}Hand",
        "side_hand_end": "{s}HandMiddle4", "side_hip": "{s}UpLeg", "side_knee": "{s}Leg",
        "side_foot": "{s}Foot", "side_foot_end": ("{s}ToeBase", "{s}Foot_end"),
    }, "Left", "Right"),
    "blender": _sided({
        "neck": "neck", "head": "head", "head_end": "head_end",
        "side_shoulder": "upper_arm.{s}", "side_elbow": "forearm.{s}", "side_hand": "hand.{s}",
        "side_hand_end": "hand.{s}_end", "side_hip": "thigh.{s}", "side_knee": "shin.{s}",
        "side_foot": "foot.{s}", "side_foot_end": ("toe.{s}", "foot.{s}_end"),
    }, "L", "R"),
}


def normalise_name(name: str) -> str:
    """A joint name as the tables compare it: no namespace, case or separators."""
    return re.sub(r"[\s_.\-]", "", re.split(r"[:|]", name)[-1]).lower()


@dataclass(frozen=True, eq=False)
class MappedMotion:
    """A motion on the game skeleton and how faithfully it follows its source.

    ``target_positions_m`` ``(F, J, 3)`` are the game joints' points taken from the source
    (turned and moved like the motion); the errors are the mapped motion's distances from them.
    """

    motion: Motion
    rig: str
    source_joints: dict[str, str]
    extended: tuple[str, ...]
    target_positions_m: np.ndarray
    error_rms_m: dict[str, float]
    error_max_m: float


def _resolve(source_names: tuple[str, ...], rig: str | Mapping[str, str]
             ) -> tuple[str, dict[str, str]]:
    by_normal = {normalise_name(n): n for n in source_names}

    def lookup(table: Mapping[str, tuple[str, ...]]) -> tuple[dict[str, str], list[str]]:
        found, missing = {}, []
        for joint in MAPPED_JOINTS:
            present = [by_normal[normalise_name(n)] for n in table.get(joint, ())
                       if normalise_name(n) in by_normal]
            if present:
                found[joint] = present[0]
            elif joint not in _EXTENDABLE:
                missing.append(joint)
        return found, missing

    if isinstance(rig, Mapping):
        unknown = sorted(set(rig) - set(MAPPED_JOINTS))
        if unknown:
            raise SkeletonMappingError(
                f"the custom map names {unknown}, which are not game joints; it may name "
                f"{', '.join(MAPPED_JOINTS)}")
        absent = sorted(name for name in rig.values() if normalise_name(name) not in by_normal)
        if absent:
            raise SkeletonMappingError(f"the custom map names source joints {absent} that the "
                                       f"motion does not have; it has {', '.join(source_names)}")
        _, base = _best_table(lookup)
        merged = {**base, **{joint: by_normal[normalise_name(n)] for joint, n in rig.items()}}
        missing = [j for j in MAPPED_JOINTS if j not in merged and j not in _EXTENDABLE]
        if missing:
            raise _missing_error("the custom map", missing, source_names)
        return "custom", merged
    if rig != "auto":
        if rig not in RIGS:
            raise SkeletonMappingError(f"unknown rig {rig!r}; known rigs: {', '.join(RIGS)}, "
                                       "or 'auto'")
        found, missing = lookup(RIGS[rig])
        if missing:
            raise _missing_error(f"the {rig!r} rig", missing, source_names, RIGS[rig])
        return rig, found
    name, found = _best_table(lookup)
    missing = [j for j in MAPPED_JOINTS if j not in found and j not in _EXTENDABLE]
    if missing:
        raise _missing_error(f"no known rig fits; the closest, {name!r},", missing,
                             source_names, RIGS[name])
    return name, found


def _best_table(lookup) -> tuple[str, dict[str, str]]:
    scored = []
    for name, table in RIGS.items():
        found, missing = lookup(table)
        scored.append((len(missing), -len(found), name, found))
    _, _, name, found = min(scored)
    return name, found


def _missing_error(what: str, missing: list[str], source_names: tuple[str, ...],
                   table: Mapping[str, tuple[str, ...]] | None = None) -> SkeletonMappingError:
    wanted = "" if table is None else (" (looked for " + "; ".join(
        f"{j}: {' or '.join(table[j])}" for j in missing if j in table) + ")")
    return SkeletonMappingError(
        f"{what} cannot map the game joints {', '.join(missing)}{wanted}. The motion's joints "
        f"are: {', '.join(source_names)}. Pass a custom map (game joint = source joint), "
        "e.g. --map left_hand=L_Wrist")


def map_to_game(motion: Motion, rig: str | Mapping[str, str] = "auto") -> MappedMotion:
    """The motion on the game skeleton, facing -Z, standing on the floor at the origin."""
    source = motion.skeleton
    rig_name, chosen = _resolve(source.names, rig)
    source_positions = motion.positions_m
    points = np.zeros((motion.frame_count, len(GAME_JOINTS), 3))
    index = {joint: i for i, joint in enumerate(GAME_JOINTS)}
    parents = game_skeleton().parents
    for joint, source_name in chosen.items():
        points[:, index[joint]] = source_positions[:, source.index(source_name)]
    extended = []
    for end, base in _EXTENDABLE.items():
        bone_parent = parents[index[end]]
        if end in chosen and np.median(np.linalg.norm(
                points[:, index[end]] - points[:, bone_parent], axis=-1)) >= _MIN_BONE_M:
            continue
        along = points[:, bone_parent] - points[:, index[base]]
        ratio = DEFAULT_BONE_LENGTHS_M[end] / DEFAULT_BONE_LENGTHS_M[GAME_JOINTS[bone_parent]]
        points[:, index[end]] = points[:, bone_parent] + along * ratio
        extended.append(end)
    points[:, index["pelvis"]] = 0.5 * (points[:, index["left_hip"]]
                                        + points[:, index["right_hip"]])
    points[:, index["spine"]] = points[:, index["pelvis"]]
    points[:, index["chest"]] = 0.5 * (points[:, index["left_shoulder"]]
                                       + points[:, index["right_shoulder"]])
    points = _stand_at_origin(points, index)

    lengths = np.median(np.linalg.norm(points[:, 1:] - points[:, parents[1:]], axis=-1), axis=0)
    skeleton = game_skeleton({joint: float(length) for joint, length
                              in zip(GAME_JOINTS[1:], lengths) if joint != "spine"})
    short = [GAME_JOINTS[j + 1] for j, length in enumerate(lengths)
             if GAME_JOINTS[j + 1] != "spine" and length < _MIN_BONE_M]
    if short:
        raise SkeletonMappingError(
            f"the bones ending at {', '.join(short)} are shorter than 1 cm after mapping with "
            f"the {rig_name!r} rig: either the map points two game joints at one source joint "
            "or the file's length unit is wrong (--unit on the command line, "
            "motion_options.unit in a song's song.toml)")
    root, quats = pose_from_positions(skeleton, points)
    mapped = Motion(skeleton, motion.fps, root, quats)
    error = np.linalg.norm(mapped.positions_m - points, axis=-1)
    return MappedMotion(
        motion=mapped, rig=rig_name, source_joints=dict(chosen), extended=tuple(extended),
        target_positions_m=points, error_rms_m={joint: float(np.sqrt(np.mean(error[:, i] ** 2)))
                     for i, joint in enumerate(GAME_JOINTS)},
        error_max_m=float(error.max()))


def _stand_at_origin(points: np.ndarray, index: dict[str, int]) -> np.ndarray:
    """Turn about Y so frame 0 faces -Z, centre frame 0's pelvis over the origin and put the
    feet on the floor (the 5th percentile of the lowest foot point of each frame, so one
    glitched frame cannot lift or sink the whole dance)."""
    right = points[0, index["right_hip"]] - points[0, index["left_hip"]]
    heading = np.arctan2(-right[2], right[0])  # angle of the hip line from +X about +Y
    turned = Rotation.from_rotvec([0.0, -heading, 0.0]).apply(points.reshape(-1, 3)).reshape(
        points.shape)
    feet = [index[j] for j in ("left_foot", "right_foot", "left_foot_end", "right_foot_end")]
    floor = np.percentile(turned[:, feet, 1].min(axis=1), 5)
    centre = turned[0, index["pelvis"]]
    return turned - np.array([centre[0], floor, centre[2]])
