"""The game skeleton (Baek et al. 2003, Fig. 5) and posing it from joint positions.

Every motion the game uses — a song's choreography, the player's reconstructed body — is put on
this one skeleton, so joint angles mean the same thing in all of them and the evaluation can
compare them. Its rest pose is a T-pose facing -Z: arms along ±X (right arm at +X), legs down
-Y, feet forward (-Z) and down; a local rotation of identity means "as in the T-pose".

Joints, with the paper's grouping:

- **trunk** ``pelvis`` (root, midway between the hips), ``spine`` (at the pelvis; it bends the
  trunk) and ``chest`` (midway between the shoulders).
- **fixed parts** ``neck``, ``left/right_shoulder``, ``left/right_hip``: their positions follow
  from the trunk alone.
- **movable parts** ``head`` (the base of the skull), ``left/right_elbow``, ``left/right_hand``
  (wrists), ``left/right_knee``, ``left/right_foot`` (ankles) and the end points ``head_end``
  (top of the head), ``left/right_hand_end`` (fingertips) and ``left/right_foot_end`` (ball of
  the foot). No end point is a fixed part. End points are named ``<parent>_end`` as a BVH
  reader names End Sites, so a written motion reads back with the same joints.

Because the rotations are derived from positions by one rule (:func:`pose_from_positions`),
a joint's twist about its own bone is not represented: the paper notes that palms and soles do
not matter for posture, and positions from five markers could not give twist anyway.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from clonemotion.errors import MotionError
from clonemotion.kinematics.rotations import quat_multiply, swing_quats
from clonemotion.kinematics.skeleton import Skeleton

_COS_30 = float(np.cos(np.radians(30.0)))
# (joint, parent, rest direction from the parent) in topological order. The foot bone runs
# forward and 30° down from the ankle to the ball of the foot, so the T-pose stands on the
# balls of its feet with the ankles 7 cm above the floor.
_TREE: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("pelvis", None, (0.0, 0.0, 0.0)),
    ("spine", "pelvis", (0.0, 0.0, 0.0)),
    ("chest", "spine", (0.0, 1.0, 0.0)),
    ("neck", "chest", (0.0, 1.0, 0.0)),
    ("head", "neck", (0.0, 1.0, 0.0)),
    ("head_end", "head", (0.0, 1.0, 0.0)),
    ("left_shoulder", "chest", (-1.0, 0.0, 0.0)),
    ("left_elbow", "left_shoulder", (-1.0, 0.0, 0.0)),
    ("left_hand", "left_elbow", (-1.0, 0.0, 0.0)),
    ("left_hand_end", "left_hand", (-1.0, 0.0, 0.0)),
    ("right_shoulder", "chest", (1.0, 0.0, 0.0)),
    ("right_elbow", "right_shoulder", (1.0, 0.0, 0.0)),
    ("right_hand", "right_elbow", (1.0, 0.0, 0.0)),
    ("right_hand_end", "right_hand", (1.0, 0.0, 0.0)),
    ("left_hip", "pelvis", (-1.0, 0.0, 0.0)),
    ("left_knee", "left_hip", (0.0, -1.0, 0.0)),
    ("left_foot", "left_knee", (0.0, -1.0, 0.0)),
    ("left_foot_end", "left_foot", (0.0, -0.5, -_COS_30)),
    ("right_hip", "pelvis", (1.0, 0.0, 0.0)),
    ("right_knee", "right_hip", (0.0, -1.0, 0.0)),
    ("right_foot", "right_knee", (0.0, -1.0, 0.0)),
    ("right_foot_end", "right_foot", (0.0, -0.5, -_COS_30)),
)

GAME_JOINTS: tuple[str, ...] = tuple(name for name, _, _ in _TREE)
TRUNK: tuple[str, ...] = ("pelvis", "spine", "chest")
FIXED_PARTS: tuple[str, ...] = ("neck", "left_shoulder", "right_shoulder", "left_hip", "right_hip")
MOVABLE_PARTS: tuple[str, ...] = (
    "head", "left_elbow", "right_elbow", "left_hand", "right_hand", "left_knee", "right_knee",
    "left_foot", "right_foot", "head_end", "left_hand_end", "right_hand_end", "left_foot_end",
    "right_foot_end")
END_POINTS: tuple[str, ...] = (
    "head_end", "left_hand_end", "right_hand_end", "left_foot_end", "right_foot_end")

# Bone lengths of a 1.72 m adult, keyed by the joint the bone ends at (``spine`` is always 0:
# it sits on the pelvis). ``left_shoulder`` and ``left_hip`` are half the shoulder and hip
# widths; ``*_foot_end`` runs from the ankle to the ball of the foot.
DEFAULT_BONE_LENGTHS_M: Mapping[str, float] = {
    "chest": 0.50, "neck": 0.05, "head": 0.12, "head_end": 0.13,
    "left_shoulder": 0.18, "left_elbow": 0.29, "left_hand": 0.26, "left_hand_end": 0.18,
    "right_shoulder": 0.18, "right_elbow": 0.29, "right_hand": 0.26, "right_hand_end": 0.18,
    "left_hip": 0.09, "left_knee": 0.43, "left_foot": 0.42, "left_foot_end": 0.14,
    "right_hip": 0.09, "right_knee": 0.43, "right_foot": 0.42, "right_foot_end": 0.14,
}

_INDEX = {name: i for i, name in enumerate(GAME_JOINTS)}
_PARENTS = np.array([-1 if parent is None else _INDEX[parent] for _, parent, _ in _TREE])
_REST_DIRECTIONS = np.array([direction for _, _, direction in _TREE])


def game_skeleton(bone_lengths_m: Mapping[str, float] | None = None) -> Skeleton:
    """The game skeleton in its T-pose with the given bone lengths (defaults for the rest)."""
    lengths = dict(DEFAULT_BONE_LENGTHS_M)
    if bone_lengths_m:
        unknown = sorted(set(bone_lengths_m) - set(lengths))
        if unknown:
            raise MotionError(f"no bone of the game skeleton ends at {unknown}; "
                              f"bones end at {sorted(lengths)}")
        lengths.update(bone_lengths_m)
    scale = np.array([lengths.get(name, 0.0) for name in GAME_JOINTS])
    is_end = np.isin(GAME_JOINTS, END_POINTS)
    return Skeleton(GAME_JOINTS, _PARENTS, _REST_DIRECTIONS * scale[:, None], is_end)


def _normalised(vectors: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.where(length > 1e-12, vectors / np.maximum(length, 1e-300), fallback)


def _frame_quats(x_dirs: np.ndarray, y_hints: np.ndarray) -> np.ndarray:
    """Rotations whose X axis is ``x_dirs`` exactly and whose Y axis is nearest ``y_hints``."""
    x = _normalised(x_dirs, np.array([1.0, 0.0, 0.0]))
    y = y_hints - np.einsum("fi,fi->f", y_hints, x)[:, None] * x
    y = _normalised(y, np.array([0.0, 1.0, 0.0]))
    z = np.cross(x, y)
    return Rotation.from_matrix(np.stack((x, y, z), axis=-1)).as_quat()


def pose_from_positions(skeleton: Skeleton, positions_m: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Root positions ``(F, 3)`` and local rotations ``(F, J, 4)`` that put the game skeleton's
    bones along the directions of the given joint positions ``(F, J, 3)``.

    The pelvis takes its X axis from the hip line and leans with the trunk; the spine bends so
    the chest points where it should; the chest takes the shoulder line and the neck; every
    other bone swings the shortest way from its T-pose direction. Bones keep the skeleton's
    lengths, so positions are reproduced exactly where the given points keep those lengths.
    """
    if skeleton.names != GAME_JOINTS:
        raise ValueError("pose_from_positions needs the game skeleton")
    positions = np.array(positions_m, dtype=np.float64)
    frames = positions.shape[0]
    if positions.shape != (frames, len(GAME_JOINTS), 3):
        raise ValueError(f"positions must be (frames, {len(GAME_JOINTS)}, 3), "
                         f"got {positions.shape}")
    i = _INDEX
    positions[:, i["spine"]] = positions[:, i["pelvis"]]  # the spine sits on the pelvis
    globals_ = np.zeros((frames, len(GAME_JOINTS), 4))
    globals_[..., 3] = 1.0
    locals_ = globals_.copy()

    def point(name: str) -> np.ndarray:
        return positions[:, i[name]]

    globals_[:, i["pelvis"]] = _frame_quats(point("right_hip") - point("left_hip"),
                                            point("chest") - point("pelvis"))
    locals_[:, i["pelvis"]] = globals_[:, i["pelvis"]]
    chest_global = _frame_quats(point("right_shoulder") - point("left_shoulder"),
                                point("neck") - point("chest"))
    children = skeleton.children
    for joint in range(1, len(GAME_JOINTS)):
        parent = skeleton.parents[joint]
        parent_rotation = Rotation.from_quat(globals_[:, parent])
        if GAME_JOINTS[joint] == "chest":
            local = (parent_rotation.inv() * Rotation.from_quat(chest_global)).as_quat()
        elif len(children[joint]) == 1:
            child = children[joint][0]
            bone_in_parent = parent_rotation.apply(positions[:, child] - positions[:, joint],
                                                   inverse=True)
            local = swing_quats(skeleton.offsets_m[child], bone_in_parent)
        else:
            continue  # end points carry no rotation
        locals_[:, joint] = local
        globals_[:, joint] = quat_multiply(globals_[:, parent], local)
    return positions[:, i["pelvis"]].copy(), locals_
