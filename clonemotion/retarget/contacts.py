"""Contacts in a reference motion (Baek et al. 2003, sections 4.1 and 4.4).

A contact is an interval of frames in which a movable part is within a threshold of a fixed
part (type 1: a hand on a shoulder, a hand on the hip) or of another movable part (type 2: a
clap, a hand to a knee, foot to foot) — joints and end effectors alike. Parts one bone apart
(the head on its neck) are never paired: they are always that close. The motion must be on the
game skeleton (:func:`clonemotion.motion.map_to_game`); positions in metres, frames first.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy.spatial.transform import Rotation

from clonemotion.kinematics.game import FIXED_PARTS, GAME_JOINTS
from clonemotion.motion.motion import Motion

# The movable parts the paper pairs: the head, elbows, hands, knees, feet and the end points
# of hands and feet (fingertips, balls of the feet). The top of the head touches nothing.
MOVABLE = ("head", "left_elbow", "right_elbow", "left_hand", "right_hand", "left_hand_end",
           "right_hand_end", "left_knee", "right_knee", "left_foot", "right_foot",
           "left_foot_end", "right_foot_end")
DEFAULT_THRESHOLD_M = 0.07
DEFAULT_MIN_DURATION_S = 0.05

_INDEX = {name: i for i, name in enumerate(GAME_JOINTS)}


@dataclass(frozen=True)
class Contact:
    """``part`` touches ``other`` from ``start_frame`` to ``end_frame`` (both included).

    ``point_m`` is where, on average over the interval, in the pelvis's frame (the body frame):
    the midpoint of the two parts.
    """

    kind: int
    part: str
    other: str
    start_frame: int
    end_frame: int
    point_m: tuple[float, float, float]

    def times_s(self, fps: float) -> tuple[float, float]:
        return self.start_frame / fps, self.end_frame / fps


def candidate_pairs() -> list[tuple[int, str, str]]:
    """(type, movable part, other part) for every pair that can make a contact."""
    parents = {name: GAME_JOINTS[p] if p >= 0 else None for name, p in
               zip(GAME_JOINTS, _parents())}

    def adjacent(a: str, b: str) -> bool:
        return parents[a] == b or parents[b] == a

    pairs = [(1, movable, fixed) for movable in MOVABLE for fixed in FIXED_PARTS
             if not adjacent(movable, fixed)]
    pairs += [(2, a, b) for a, b in combinations(MOVABLE, 2)
              if not adjacent(a, b) and _side_limb(a) != _side_limb(b)]
    return pairs


def _parents() -> list[int]:
    from clonemotion.kinematics.game import game_skeleton

    return [int(p) for p in game_skeleton().parents]


def _side_limb(name: str) -> str:
    """Joints of one arm or one leg share a limb; a hand cannot "touch" its own elbow."""
    for side in ("left", "right"):
        for limb, members in (("arm", ("elbow", "hand")), ("leg", ("knee", "foot"))):
            if name.startswith(side) and any(m in name for m in members):
                return f"{side}_{limb}"
    return name


def detect_contacts(motion: Motion, threshold_m: float = DEFAULT_THRESHOLD_M,
                    min_duration_s: float = DEFAULT_MIN_DURATION_S) -> list[Contact]:
    """Every contact of the motion, in frame order."""
    if motion.skeleton.names != GAME_JOINTS:
        raise ValueError("contacts are found on the game skeleton; map the motion first")
    positions = motion.positions_m
    pairs = candidate_pairs()
    first = np.array([_INDEX[a] for _, a, _ in pairs])
    second = np.array([_INDEX[b] for _, _, b in pairs])
    distance = np.linalg.norm(positions[:, first] - positions[:, second], axis=-1)  # (F, P)
    close = np.zeros((len(distance) + 2, len(pairs)), dtype=bool)
    close[1:-1] = distance < threshold_m
    edges = np.diff(close.astype(np.int8), axis=0)
    starts_frame, starts_pair = np.nonzero(edges == 1)
    ends_frame, ends_pair = np.nonzero(edges == -1)
    # Per pair, starts and ends alternate; sort both by pair then frame to line them up.
    start_order = np.lexsort((starts_frame, starts_pair))
    end_order = np.lexsort((ends_frame, ends_pair))
    starts_frame, starts_pair = starts_frame[start_order], starts_pair[start_order]
    ends_frame = ends_frame[end_order] - 1
    shortest = max(1, int(round(min_duration_s * motion.fps)))
    keep = ends_frame - starts_frame + 1 >= shortest
    pelvis = Rotation.from_quat(motion.local_quats[:, 0])
    midpoints = 0.5 * (positions[:, first] + positions[:, second])  # (F, P, 3)
    contacts = []
    for start, end, pair in zip(starts_frame[keep], ends_frame[keep], starts_pair[keep]):
        frames = slice(start, end + 1)
        local = pelvis[frames].apply(midpoints[frames, pair] - positions[frames, 0],
                                     inverse=True)
        kind, part, other = pairs[pair]
        contacts.append(Contact(kind, part, other, int(start), int(end),
                                tuple(float(v) for v in local.mean(axis=0))))
    contacts.sort(key=lambda c: (c.start_frame, c.part, c.other))
    return contacts
