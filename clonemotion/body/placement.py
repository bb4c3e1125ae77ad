"""Where a player's markers would be on a game-skeleton motion: the calibration's offsets
applied the other way round.

The judge compares what the tracker measures with the dance on the player's body. Rather than
move every measured marker onto its joint on every frame (which for a hand marker needs the
elbow, that is a full reconstruction), the reference is given markers where this player wears
them — once per song, vectorised over its frames. The offsets are those of
:class:`~clonemotion.body.calibrate.MarkerOffsets`: head and feet in the body frame (up,
forward, outward), the hand along the forearm beyond the wrist. The reference's body frame is
its hips' heading: right = the line from the left hip to the right hip, made horizontal.
"""

from __future__ import annotations

import numpy as np

from clonemotion.body.calibrate import MarkerOffsets
from clonemotion.kinematics.markers import MARKERS, markers_from_positions
from clonemotion.kinematics.skeleton import Skeleton

UP = np.array([0.0, 1.0, 0.0])


def _unit(vectors: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    lengths = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return np.where(lengths > 1e-9, vectors / np.where(lengths > 1e-9, lengths, 1.0), fallback)


def place_markers(skeleton: Skeleton, positions_m: np.ndarray,
                  offsets: MarkerOffsets) -> np.ndarray:
    """``(F, 5, 3)`` markers worn with ``offsets`` on a motion's ``(F, J, 3)`` joint positions
    (a game skeleton's)."""
    positions_m = np.asarray(positions_m, dtype=float)
    markers = markers_from_positions(skeleton, positions_m).copy()
    joint = {name: positions_m[:, skeleton.index(name)] for name in (
        "left_hip", "right_hip", "left_elbow", "right_elbow", "left_hand", "right_hand")}
    right = joint["right_hip"] - joint["left_hip"]
    right[:, 1] = 0.0
    right = _unit(right, np.array([1.0, 0.0, 0.0]))
    forward = np.cross(UP, right)
    head, left_hand, right_hand, left_foot, right_foot = range(len(MARKERS))
    markers[:, head] += offsets.head_up_m * UP + offsets.head_forward_m * forward
    for index, side in ((left_hand, "left"), (right_hand, "right")):
        along = _unit(joint[f"{side}_hand"] - joint[f"{side}_elbow"], -UP)
        markers[:, index] += offsets.hand_along_m * along
    for index, outward in ((left_foot, -right), (right_foot, right)):
        markers[:, index] += (offsets.foot_up_m * UP + offsets.foot_forward_m * forward
                              + offsets.foot_out_m * outward)
    return markers
