"""Posture-based retargeting (Baek et al. 2003, sections 4.2-4.4) onto a player's body.

1. Copy: the reference's joint angles on the body's segment lengths; the root's path scaled by
   the ratio of leg lengths.
2. At every frame of every contact, move the touching limbs: a type 1 contact (a movable part
   on a fixed part) keeps the part where the reference had it relative to the fixed part, scaled
   by the ratio of limb lengths; a type 2 contact (two movable parts) moves both parts about the
   centre between their limbs' roots, scaled the same way (the paper's IK sphere: the contact
   point goes to centre + alpha * Ct). An end effector reaches its point through the limb's
   middle joint on the circle where two spheres meet, the point nearest the copied joint (the
   IK circle is the case where that circle's nearest point lies in the plane of the fixed part,
   the limb's root and its joint); a middle joint (elbow, knee) is swung there by the limb's
   root. Out of reach, the limb stretches straight toward the point.
3. The changes of the limbs' local rotations at those frames (rotation vectors relative to the
   copied pose) are spread to the neighbouring frames by the multilevel B-spline, and decay to
   none 4 lattice spacings from the nearest contact (0.5 s by default).

Each joint's change keeps as much of its copied rotation as it can: the bone swings the
shortest way to its new direction, the hand or foot keeps its world orientation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from clonemotion.kinematics.body import Body
from clonemotion.kinematics.fk import global_rotation_matrices
from clonemotion.kinematics.game import FIXED_PARTS, GAME_JOINTS
from clonemotion.kinematics.ik import two_bone_ik
from clonemotion.kinematics.rotations import swing_quats
from clonemotion.motion.mba import multilevel_bspline
from clonemotion.motion.motion import Motion
from clonemotion.retarget.contacts import Contact, detect_contacts

MET_TOLERANCE_M = 0.005
DEFAULT_SPACING_S = 0.125

_INDEX = {name: i for i, name in enumerate(GAME_JOINTS)}
# Movable part → (limb root, middle joint, end joint, the part itself).
_LIMB: dict[str, tuple[str, str, str, str]] = {}
for _side in ("left", "right"):
    for _root, _mid, _end in (("shoulder", "elbow", "hand"), ("hip", "knee", "foot")):
        _chain = (f"{_side}_{_root}", f"{_side}_{_mid}", f"{_side}_{_end}")
        for _part in (_chain[1], _chain[2], f"{_side}_{_end}_end"):
            _LIMB[_part] = (*_chain, _part)


@dataclass(frozen=True)
class Retargeted:
    """The retargeted motion and, per contact, how far it ended from the reference's."""

    motion: Motion
    contacts: tuple[Contact, ...]
    misses_m: tuple[float, ...]

    @property
    def met(self) -> tuple[bool, ...]:
        return tuple(miss <= MET_TOLERANCE_M for miss in self.misses_m)


def _limb_length(skeleton, part: str) -> float:
    root, mid, end, _ = _LIMB[part]
    lengths = skeleton.bone_lengths_m
    return float(lengths[_INDEX[mid]] + lengths[_INDEX[end]])


def copy_onto(reference: Motion, body: Body) -> Motion:
    """The reference's joint angles on the body's segments, its path scaled by leg length."""
    skeleton = body.skeleton()
    lengths = reference.skeleton.bone_lengths_m
    leg = lengths[_INDEX["left_knee"]] + lengths[_INDEX["left_foot"]]
    ratio = (body.thigh_m + body.shin_m) / leg
    return Motion(skeleton, reference.fps, reference.root_positions_m * ratio,
                  reference.local_quats.copy())


def retarget(reference: Motion, body: Body, contacts: list[Contact] | None = None, *,
             spacing_s: float = DEFAULT_SPACING_S) -> Retargeted:
    """The reference danced by ``body``, its contacts kept (see the module docstring)."""
    if contacts is None:
        contacts = detect_contacts(reference)
    copied = copy_onto(reference, body)
    skeleton = copied.skeleton
    reference_positions = reference.positions_m
    positions, matrices = global_rotation_matrices(skeleton, copied.root_positions_m,
                                                   copied.local_quats)
    claimed: dict[str, np.ndarray] = {}  # limb root → frames already solved for that limb
    changes: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}  # joint → (frames, quats)
    for contact in sorted(contacts, key=_priority):
        frames = np.arange(contact.start_frame, contact.end_frame + 1)
        moving = [p for p in (contact.part, contact.other) if p in _LIMB and
                  (contact.kind == 2 or p == contact.part)]
        if not moving:
            continue  # the head: no limb to move
        alpha = float(np.mean([_limb_length(skeleton, p) / _limb_length(reference.skeleton, p)
                               for p in moving]))
        ref = reference_positions[frames]
        if contact.kind == 1:
            other = _INDEX[contact.other]
            goals = {contact.part: positions[frames, other]
                     + alpha * (ref[:, _INDEX[contact.part]] - ref[:, other])}
        else:
            roots = [_INDEX[_LIMB[p][0]] if p in _LIMB else _INDEX["neck"]
                     for p in (contact.part, contact.other)]
            centre_new = positions[frames][:, roots].mean(axis=1)
            centre_ref = ref[:, roots].mean(axis=1)
            goals = {p: centre_new + alpha * (ref[:, _INDEX[p]] - centre_ref) for p in moving}
        reached: dict[str, np.ndarray] = {}
        # A middle joint (elbow, knee) goes first, so the other part can follow where it went.
        for part in sorted(moving, key=lambda p: p != _LIMB[p][1]):
            limb_root = _LIMB[part][0]
            free = ~np.isin(frames, claimed.get(limb_root, np.zeros(0, dtype=np.intp)))
            if not free.any():
                continue
            goal = goals[part]
            partner = contact.other if part == contact.part else contact.part
            if partner in reached:
                goal = reached[partner] + alpha * (ref[:, _INDEX[part]] - ref[:, _INDEX[partner]])
            quats, at = _solve_limb(skeleton, positions, matrices, frames[free], part, goal[free])
            for joint, new in quats.items():
                changes.setdefault(joint, []).append((frames[free], new))
            reached[part] = positions[frames, _INDEX[part]].copy()
            reached[part][free] = at
            claimed[limb_root] = np.union1d(claimed.get(limb_root, frames[:0]), frames[free])
    final = _spread(copied, changes, spacing_s)
    return Retargeted(final, tuple(contacts), _misses(final, reference, contacts))


def _priority(contact: Contact) -> tuple[int, int, int]:
    """Which contact gets a limb when two want it in one frame: hands and feet (a hand on a
    shoulder, a clap) before elbows, knees and the head (crossed arms touch at the elbows), and
    those before finger and toe tips; then the longer contact."""
    def rank(part: str) -> int:
        if part.endswith("_end"):
            return 2
        return 0 if part.endswith(("_hand", "_foot")) or part in FIXED_PARTS else 1

    return (max(rank(contact.part), rank(contact.other)),
            -(contact.end_frame - contact.start_frame), contact.start_frame)


def _solve_limb(skeleton, positions, matrices, frames, part, goal
                ) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """New local rotations of the limb's joints that put ``part`` on ``goal``, and where the
    part ends up (on the goal, or as near as the limb reaches)."""
    root, mid, end, _ = (_INDEX[j] for j in _LIMB[part])
    part_index = _INDEX[part]
    p = positions[frames]
    world = {j: Rotation.from_matrix(matrices[frames, j]) for j in (root, mid, end)}
    above_root = Rotation.from_matrix(matrices[frames, skeleton.parents[root]])
    if part_index == mid:  # the root swings so the middle joint points at the goal
        new_mid = p[:, root] + _unit(goal - p[:, root]) * skeleton.bone_lengths_m[mid]
        turned = Rotation.from_quat(swing_quats(p[:, mid] - p[:, root], new_mid - p[:, root]))
        return {root: (above_root.inv() * turned * world[root]).as_quat()}, new_mid
    tip_offset = p[:, part_index] - p[:, end]  # the hand or foot keeps its world orientation
    new_mid, new_end = two_bone_ik(p[:, root], p[:, mid], p[:, end], goal - tip_offset,
                                   p[:, mid] - p[:, root],
                                   lengths_m=(skeleton.bone_lengths_m[mid],
                                              skeleton.bone_lengths_m[end]))
    root_world = Rotation.from_quat(swing_quats(p[:, mid] - p[:, root],
                                                new_mid - p[:, root])) * world[root]
    mid_world = Rotation.from_quat(swing_quats(p[:, end] - p[:, mid],
                                               new_end - new_mid)) * world[mid]
    quats = {root: (above_root.inv() * root_world).as_quat(),
             mid: (root_world.inv() * mid_world).as_quat(),
             end: (mid_world.inv() * world[end]).as_quat()}
    return quats, new_end + tip_offset


def _unit(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.maximum(length, 1e-12)


def _spread(copied: Motion, changes: dict[int, list[tuple[np.ndarray, np.ndarray]]],
            spacing_s: float) -> Motion:
    """Spread each joint's changes at its constrained frames to all frames (displacement map)."""
    quats = copied.local_quats.copy()
    times = copied.times_s
    for joint, entries in changes.items():
        frames = np.concatenate([f for f, _ in entries])
        new = np.concatenate([q for _, q in entries])
        frames, first = np.unique(frames, return_index=True)
        new = new[first]
        base = Rotation.from_quat(copied.local_quats[frames, joint])
        delta = (base.inv() * Rotation.from_quat(new)).as_rotvec()
        curve = multilevel_bspline(times, times[frames], delta, coarsest_spacing_s=spacing_s,
                                   max_levels=12, tolerance=1e-7)
        quats[:, joint] = (Rotation.from_quat(copied.local_quats[:, joint])
                           * Rotation.from_rotvec(curve)).as_quat()
    return Motion(copied.skeleton, copied.fps, copied.root_positions_m, quats)


def _misses(final: Motion, reference: Motion, contacts: list[Contact]) -> tuple[float, ...]:
    """Per contact, the largest distance between the retargeted parts' offset and the scaled
    reference offset over its frames."""
    positions = final.positions_m
    reference_positions = reference.positions_m
    misses = []
    for contact in contacts:
        frames = slice(contact.start_frame, contact.end_frame + 1)
        a, b = _INDEX[contact.part], _INDEX[contact.other]
        limbs = [p for p in (contact.part, contact.other) if p in _LIMB]
        alpha = np.mean([_limb_length(final.skeleton, p) / _limb_length(reference.skeleton, p)
                         for p in limbs]) if limbs else 1.0
        offset = positions[frames, a] - positions[frames, b]
        wanted = alpha * (reference_positions[frames, a] - reference_positions[frames, b])
        misses.append(float(np.linalg.norm(offset - wanted, axis=-1).max()))
    return tuple(misses)
