"""Skeletons, rotations and forward kinematics: the project's math layer.

Conventions, fixed here and used everywhere in CloneMotion:

- **Units**: metres and seconds inside the program; radians for angles. Degrees appear only at
  the edges (files, text for people). Names carry the unit: ``offsets_m``, ``t_s``, ``fps``.
- **World frame**: right-handed, **Y up**, the floor is ``Y = 0``, the player faces **-Z**
  (toward the screen). A character facing -Z has its right side at +X.
- **Arrays are frames first**: a motion's joint positions are ``(frames, joints, 3)``; local
  rotations are ``(frames, joints, 4)`` quaternions.
- **Quaternions are scalar-last** ``(x, y, z, w)``, the order of
  :class:`scipy.spatial.transform.Rotation`. A joint's local rotation maps vectors from its own
  frame into its parent's frame; ``global = parent_global * local``.
- **Skeletons are topologically ordered**: every joint's parent comes before it; the root is joint
  0 and its parent is ``-1``. An offset is the rest vector from the parent joint to the joint, in
  the parent's frame.
- **Euler angles** follow BVH: intrinsic rotations in the order the letters are written
  (``"ZXY"`` = rotate about Z, then the new X, then the new Y), i.e. scipy's upper-case orders.
"""

from clonemotion.kinematics.body import Body
from clonemotion.kinematics.fk import forward_kinematics, global_rotation_matrices
from clonemotion.kinematics.game import (
    FIXED_PARTS,
    GAME_JOINTS,
    MOVABLE_PARTS,
    TRUNK,
    game_skeleton,
    pose_from_positions,
)
from clonemotion.kinematics.rotations import (
    euler_to_quats,
    quats_to_euler,
    quats_to_matrices,
    swing_quats,
)
from clonemotion.kinematics.skeleton import Skeleton

__all__ = [
    "Body",
    "FIXED_PARTS",
    "GAME_JOINTS",
    "MOVABLE_PARTS",
    "TRUNK",
    "Skeleton",
    "euler_to_quats",
    "forward_kinematics",
    "game_skeleton",
    "global_rotation_matrices",
    "pose_from_positions",
    "quats_to_euler",
    "quats_to_matrices",
    "swing_quats",
]
