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
4. The ground, which the paper leaves to a conventional method: while the reference holds a
   foot planted, the body is shifted over the floor so that foot stays put (no joint angle
   changes for it), and wherever a foot would sink below the floor the body is lifted.

Each joint's change keeps as much of its copied rotation as it can: the bone swings the
shortest way to its new direction, the hand or foot keeps its world orientation. When two
contacts want one limb in the same frame, hands and feet win over elbows, knees and the head,
and those over finger and toe tips; then the longer contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from clonemotion.kinematics.body import Body
from clonemotion.kinematics.game import FIXED_PARTS, GAME_JOINTS
from clonemotion.kinematics.ik import two_bone_ik
from clonemotion.kinematics.rotations import quat_multiply, swing_quats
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
    """The retargeted motion; per contact how far the parts' offset ended from the reference's
    (scaled), over the frames it was solved in, or over all its frames when another contact held
    its limbs throughout (superseded: a fingertip contact during a clap of the wrists, since one
    hand cannot meet two goals); and the intervals where a planted foot was held."""

    motion: Motion
    contacts: tuple[Contact, ...]
    misses_m: tuple[float, ...]
    plants: tuple[tuple[str, int, int], ...] = ()  # (ankle, first frame, last frame) held still
    superseded: tuple[bool, ...] = ()  # its limbs were taken by another contact in every frame

    @property
    def met(self) -> tuple[bool, ...]:
        """Per contact: within 5 mm of the reference's (scaled) geometry."""
        return tuple(miss <= MET_TOLERANCE_M for miss in self.misses_m)


def _limb_length(skeleton, part: str) -> float:
    _, mid, end, _ = _LIMB[part]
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
    positions = copied.positions_m
    world = _world_quats(skeleton, copied.local_quats)  # (F, J, 4), sliced per contact
    claimed = {chain[0]: np.zeros(copied.frame_count, dtype=bool)  # limb root → frames solved
               for chain in _LIMB.values()}
    # Gather every limb's goals first, then solve each part in one batch: middle joints
    # (elbows, knees) first, so a hand touching a knee can follow where the knee went.
    wanted: dict[str, list] = {}  # part → [(frames, goals, partner, offsets)]
    solved: dict[int, np.ndarray] = {}  # contact number → frames where all its parts moved
    for number, contact in sorted(enumerate(contacts), key=lambda item: _priority(item[1])):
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
        all_free = np.logical_and.reduce([~claimed[_LIMB[p][0]][frames] for p in moving])
        solved[number] = frames[all_free]
        for part in moving:
            free = ~claimed[_LIMB[part][0]][frames]
            if not free.any():
                continue
            partner = contact.other if part == contact.part else contact.part
            follows = (part != _LIMB[part][1] and partner in goals
                       and partner == _LIMB[partner][1])
            offset = alpha * (ref[free][:, _INDEX[part]] - ref[free][:, _INDEX[partner]])
            wanted.setdefault(part, []).append(
                (frames[free], goals[part][free], partner if follows else None, offset))
            claimed[_LIMB[part][0]][frames[free]] = True
    reached = positions.copy()
    changes: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}  # joint → (frames, quats)
    for part in sorted(wanted, key=lambda p: p != _LIMB[p][1]):
        frames = np.concatenate([f for f, _, _, _ in wanted[part]])
        goal = np.concatenate([
            reached[f, _INDEX[partner]] + offset if partner is not None else g
            for f, g, partner, offset in wanted[part]])
        quats, at = _solve_limb(skeleton, positions, world, frames, part, goal)
        for joint, new in quats.items():
            changes.setdefault(joint, []).append((frames, new))
        reached[frames, _INDEX[part]] = at
    plants = _plants(reference)
    spread = _spread(copied, changes, spacing_s)
    # Both ground steps move the whole body, so positions move with the root: one FK serves.
    shift = _planted(spread.positions_m, plants)
    shift += _on_the_floor(spread.positions_m + shift[:, None])
    final = Motion(spread.skeleton, spread.fps, spread.root_positions_m + shift,
                   spread.local_quats)
    final_positions = spread.positions_m + shift[:, None]
    held = tuple((foot, int(frames[0]), int(frames[-1])) for foot, frames in plants)
    every = [np.arange(c.start_frame, c.end_frame + 1) for c in contacts]
    superseded = [len(solved.get(n, every[n])) == 0 for n in range(len(contacts))]
    # A superseded contact is measured over all its frames: a clap of the wrists may well
    # bring the fingertips together too.
    measured = [every[n] if superseded[n] else solved.get(n, every[n])
                for n in range(len(contacts))]
    return Retargeted(final, tuple(contacts),
                      _misses(final_positions, final.skeleton, reference, contacts, measured),
                      held, tuple(superseded))


PLANT_SPEED_M_S = 0.15
PLANT_HEIGHT_M = 0.03
_FEET = ("left_foot", "right_foot")
_SOLES = ("left_foot", "right_foot", "left_foot_end", "right_foot_end")


def _plants(reference: Motion) -> list[tuple[str, np.ndarray]]:
    """(ankle, frames) where the reference holds a foot still on the floor: the ball of the
    foot below 3 cm and slower than 0.15 m/s, for at least 0.1 s."""
    positions = reference.positions_m
    plants = []
    for foot in _FEET:
        ball = positions[:, _INDEX[foot + "_end"]]
        speed = np.linalg.norm(np.gradient(ball, axis=0), axis=-1) * reference.fps
        still = np.zeros(len(ball) + 2, dtype=bool)
        still[1:-1] = (speed < PLANT_SPEED_M_S) & (ball[:, 1] < PLANT_HEIGHT_M)
        edges = np.diff(still.astype(np.int8))
        for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            if stop - start >= 0.1 * reference.fps:
                plants.append((foot, np.arange(start, stop)))
    return plants


def _planted(positions: np.ndarray, plants: list[tuple[str, np.ndarray]]) -> np.ndarray:
    """How far to move the body ``(F, 3)`` so planted feet do not slide.

    The paper leaves contacts with the environment to a conventional method; this one changes
    no joint angle. From frame to frame the body is shifted back by how far the planted balls of
    the feet moved (by the mean of the two when both are down), and the shift is kept while no
    foot is planted; so a foot on its own stays exactly put, and in double support each foot
    keeps half of any difference between them.
    """
    shift = np.zeros((len(positions), 3))
    if not plants:
        return shift
    down = np.zeros((len(positions), len(_FEET)), dtype=bool)
    for foot, frames in plants:
        down[frames, _FEET.index(foot)] = True
    balls = positions[:, [_INDEX[f + "_end"] for f in _FEET]][:, :, [0, 2]]
    steps = np.diff(balls, axis=0)  # (F - 1, feet, 2)
    held = down[1:] & down[:-1]  # planted at both ends of the step
    count = held.sum(axis=1, keepdims=True)
    back = -(steps * held[..., None]).sum(axis=1) / np.maximum(count, 1)
    shift[1:, [0, 2]] = np.cumsum(back, axis=0)
    return shift


def _on_the_floor(positions: np.ndarray) -> np.ndarray:
    """How far to lift the body ``(F, 3)`` where a foot would sink below the floor."""
    lowest = positions[:, [_INDEX[j] for j in _SOLES], 1].min(axis=1)
    lift = np.zeros((len(positions), 3))
    lift[:, 1] = -np.minimum(lowest, 0.0)
    return lift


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


def _world_quats(skeleton, local_quats: np.ndarray) -> np.ndarray:
    """Every joint's world rotation ``(F, J, 4)``, composed level by level."""
    world = np.empty_like(local_quats)
    world[:, 0] = local_quats[:, 0]
    for level in skeleton.levels:
        world[:, level] = quat_multiply(world[:, skeleton.parents[level]], local_quats[:, level])
    return world


def _conjugate(quats: np.ndarray) -> np.ndarray:
    """The inverse of unit quaternions."""
    return quats * np.array([-1.0, -1.0, -1.0, 1.0])


def _solve_limb(skeleton, positions, world, frames, part, goal
                ) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """New local rotations of the limb's joints that put ``part`` on ``goal``, and where the
    part ends up (on the goal, or as near as the limb reaches)."""
    root, mid, end, _ = (_INDEX[j] for j in _LIMB[part])
    part_index = _INDEX[part]
    p = positions[frames]
    w = world[frames]
    above_root = _conjugate(w[:, skeleton.parents[root]])
    if part_index == mid:  # the root swings so the middle joint points at the goal
        new_mid = p[:, root] + _unit(goal - p[:, root]) * skeleton.bone_lengths_m[mid]
        turned = swing_quats(p[:, mid] - p[:, root], new_mid - p[:, root])
        return {root: quat_multiply(above_root, quat_multiply(turned, w[:, root]))}, new_mid
    tip_offset = p[:, part_index] - p[:, end]  # the hand or foot keeps its world orientation
    new_mid, new_end = two_bone_ik(p[:, root], p[:, mid], p[:, end], goal - tip_offset,
                                   p[:, mid] - p[:, root],
                                   lengths_m=(skeleton.bone_lengths_m[mid],
                                              skeleton.bone_lengths_m[end]))
    root_world = quat_multiply(swing_quats(p[:, mid] - p[:, root], new_mid - p[:, root]),
                               w[:, root])
    mid_world = quat_multiply(swing_quats(p[:, end] - p[:, mid], new_end - new_mid), w[:, mid])
    quats = {root: quat_multiply(above_root, root_world),
             mid: quat_multiply(_conjugate(root_world), mid_world),
             end: quat_multiply(_conjugate(mid_world), w[:, end])}
    return quats, new_end + tip_offset


def _unit(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.maximum(length, 1e-12)


def _spread(copied: Motion, changes: dict[int, list[tuple[np.ndarray, np.ndarray]]],
            spacing_s: float) -> Motion:
    """Spread each joint's changes at its constrained frames to all frames (displacement map);
    joints constrained at the same frames share one multilevel B-spline of 3 channels each."""
    quats = copied.local_quats.copy()
    times = copied.times_s
    groups: dict[bytes, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    for joint, entries in changes.items():
        frames = np.concatenate([f for f, _ in entries])
        new = np.concatenate([q for _, q in entries])
        frames, first = np.unique(frames, return_index=True)
        base = Rotation.from_quat(copied.local_quats[frames, joint])
        delta = (base.inv() * Rotation.from_quat(new[first])).as_rotvec()
        groups.setdefault(frames.tobytes(), []).append((joint, frames, delta))
    for members in groups.values():
        frames = members[0][1]
        deltas = np.concatenate([delta for _, _, delta in members], axis=1)
        curves = multilevel_bspline(times, times[frames], deltas, coarsest_spacing_s=spacing_s,
                                    max_levels=12, tolerance=1e-7)
        for number, (joint, _, _) in enumerate(members):
            curve = curves[:, 3 * number: 3 * number + 3]
            quats[:, joint] = quat_multiply(copied.local_quats[:, joint],
                                            Rotation.from_rotvec(curve).as_quat())
    return Motion(copied.skeleton, copied.fps, copied.root_positions_m, quats)


def _misses(positions: np.ndarray, skeleton, reference: Motion, contacts: list[Contact],
            frames_solved: list[np.ndarray]) -> tuple[float, ...]:
    """Per contact, the largest distance between the retargeted parts' offset and the scaled
    reference offset over the given frames."""
    reference_positions = reference.positions_m
    misses = []
    for contact, frames in zip(contacts, frames_solved):
        a, b = _INDEX[contact.part], _INDEX[contact.other]
        limbs = [p for p in (contact.part, contact.other) if p in _LIMB]
        alpha = np.mean([_limb_length(skeleton, p) / _limb_length(reference.skeleton, p)
                         for p in limbs]) if limbs else 1.0
        offset = positions[frames, a] - positions[frames, b]
        wanted = alpha * (reference_positions[frames, a] - reference_positions[frames, b])
        misses.append(float(np.linalg.norm(offset - wanted, axis=-1).max()))
    return tuple(misses)
