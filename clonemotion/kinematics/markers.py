"""The five markers the cabinet tracks, and where they sit on the game skeleton.

``MARKERS`` is the one order used everywhere: arrays of marker data are ``(..., 5, 3)`` with
the markers in this order. Each marker stands for one joint of the game skeleton
(``MARKER_JOINTS``): the head marker for the head (the base of the skull), a hand marker for the
wrist, a foot marker for the ankle. A real marker sits a few centimetres from its joint; the body
calibration measures that offset, so everything downstream works with the joint it stands for.
Markers made from a motion (tests, the synthetic dancer, the reference the judge compares with)
sit exactly on their joints.
"""

from __future__ import annotations

import numpy as np

from clonemotion.kinematics.skeleton import Skeleton

MARKERS: tuple[str, ...] = ("head", "left_hand", "right_hand", "left_foot", "right_foot")
MARKER_JOINTS: dict[str, str] = {
    "head": "head", "left_hand": "left_hand", "right_hand": "right_hand",
    "left_foot": "left_foot", "right_foot": "right_foot"}
# What a player calls each marker's body part, for text on screen ("left hand is off").
MARKER_WORDS: dict[str, str] = {
    "head": "head", "left_hand": "left hand", "right_hand": "right hand",
    "left_foot": "left foot", "right_foot": "right foot"}


def marker_indices(skeleton: Skeleton) -> np.ndarray:
    """The skeleton's joint index of each marker, in ``MARKERS`` order."""
    return np.array([skeleton.index(MARKER_JOINTS[name]) for name in MARKERS])


def markers_from_positions(skeleton: Skeleton, positions_m: np.ndarray) -> np.ndarray:
    """``(frames, 5, 3)`` marker positions of a motion's ``(frames, joints, 3)`` positions."""
    return np.asarray(positions_m)[..., marker_indices(skeleton), :]
