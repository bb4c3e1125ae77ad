"""Forward kinematics for all frames at once.

Inside, arrays are laid out matrix-first and frames-last (rotations ``(3, 3, joints, frames)``,
positions ``(3, joints, frames)``) so each skeleton level is one batched product over every
frame with contiguous memory; the public functions take and return the project's frames-first
shapes.
"""

from __future__ import annotations

import numpy as np

from clonemotion.kinematics.rotations import matrices_from_components
from clonemotion.kinematics.skeleton import Skeleton


def _check_shapes(skeleton: Skeleton, root_positions_m: np.ndarray, local_quats: np.ndarray,
                  joint_offsets_m: np.ndarray | None) -> None:
    frames = local_quats.shape[0]
    joints = skeleton.joint_count
    if local_quats.shape != (frames, joints, 4):
        raise ValueError(f"local rotations must be (frames, {joints}, 4), got {local_quats.shape}")
    if root_positions_m.shape != (frames, 3):
        raise ValueError(f"root positions must be ({frames}, 3), got {root_positions_m.shape}")
    if joint_offsets_m is not None and joint_offsets_m.shape != (frames, joints, 3):
        raise ValueError(
            f"per-frame offsets must be ({frames}, {joints}, 3), got {joint_offsets_m.shape}")


def _solve(skeleton: Skeleton, root_positions_m: np.ndarray, local_quats: np.ndarray,
           joint_offsets_m: np.ndarray | None, want_rotations: bool
           ) -> tuple[np.ndarray, np.ndarray]:
    """Global positions ``(3, J, F)`` and global rotation matrices ``(3, 3, J, F)``."""
    _check_shapes(skeleton, root_positions_m, local_quats, joint_offsets_m)
    parents = skeleton.parents
    # Leaves (end sites) move nothing below them: their global rotation is needed only when
    # asked for.
    has_children = np.zeros(skeleton.joint_count, dtype=bool)
    has_children[parents[1:]] = True
    local = matrices_from_components(*np.ascontiguousarray(local_quats.transpose(2, 1, 0)))
    rotations = np.empty_like(local)
    rotations[:, :, 0] = local[:, :, 0]
    positions = np.empty((3,) + local.shape[2:])
    positions[:, 0] = root_positions_m.T
    per_frame = (None if joint_offsets_m is None
                 else np.ascontiguousarray(joint_offsets_m.transpose(2, 1, 0)))  # (3, J, F)
    for level in skeleton.levels:
        level_parents = parents[level]
        parent_rotations = rotations[:, :, level_parents]
        if per_frame is None:
            moved = np.einsum("ijkf,kj->ikf", parent_rotations, skeleton.offsets_m[level])
        else:
            moved = np.einsum("ijkf,jkf->ikf", parent_rotations, per_frame[:, level])
        positions[:, level] = positions[:, level_parents] + moved
        needed = has_children[level] | want_rotations
        if needed.all():
            rotations[:, :, level] = np.einsum("ijkf,jlkf->ilkf", parent_rotations,
                                               local[:, :, level])
        elif needed.any():
            rotations[:, :, level[needed]] = np.einsum(
                "ijkf,jlkf->ilkf", parent_rotations[:, :, needed], local[:, :, level[needed]])
    return positions, rotations


def forward_kinematics(skeleton: Skeleton, root_positions_m: np.ndarray, local_quats: np.ndarray,
                       joint_offsets_m: np.ndarray | None = None) -> np.ndarray:
    """World positions ``(frames, joints, 3)`` of every joint in every frame.

    ``joint_offsets_m`` (``(frames, joints, 3)``), when given, replaces the skeleton's rest
    offsets frame by frame (BVH translation channels on non-root joints); the root's row is
    ignored because ``root_positions_m`` places the root.
    """
    positions, _ = _solve(skeleton, np.asarray(root_positions_m, dtype=np.float64),
                          np.asarray(local_quats, dtype=np.float64), joint_offsets_m, False)
    return np.ascontiguousarray(positions.transpose(2, 1, 0))


def global_rotation_matrices(skeleton: Skeleton, root_positions_m: np.ndarray,
                             local_quats: np.ndarray,
                             joint_offsets_m: np.ndarray | None = None
                             ) -> tuple[np.ndarray, np.ndarray]:
    """World positions ``(F, J, 3)`` and world rotation matrices ``(F, J, 3, 3)``."""
    positions, rotations = _solve(skeleton, np.asarray(root_positions_m, dtype=np.float64),
                                  np.asarray(local_quats, dtype=np.float64), joint_offsets_m, True)
    return (np.ascontiguousarray(positions.transpose(2, 1, 0)),
            np.ascontiguousarray(rotations.transpose(3, 2, 0, 1)))
