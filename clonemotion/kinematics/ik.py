"""Analytic two-bone inverse kinematics, vectorised over frames.

A two-bone limb is a chain ``root → mid → end``: shoulder → elbow → wrist, or hip → knee →
ankle. :func:`two_bone_ik` moves ``mid`` and ``end`` so ``end`` reaches a target point while
both bones keep their lengths and ``root`` stays put. The bend plane is the plane through
``root``, the target and a *pole* direction: the middle joint bends toward the side the pole
points to (an elbow's pole usually points back or down, a knee's forward).

A target beyond the limb's reach gets a straight limb pointing at it; a target nearer the root
than the limb can fold (``|l1 - l2|``) gets a fully folded limb pointing at it. Degenerate input
(a target on the root, a pole along the limb, a straight limb with no pole, zero-length bones)
still gives finite positions: each missing direction falls back to the limb's current one, then
to a fixed axis.

All arrays are frames first, ``(F, 3)`` in metres; single points ``(3,)`` broadcast.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def _norm(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(v, axis=-1, keepdims=True)


def _unit_or(v: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of ``v`` where they have a length, else ``fallback``; and the mask of the
    rows that had a length."""
    length = _norm(v)
    ok = np.isfinite(length) & (length > _EPS)
    unit = np.where(ok, v / np.where(ok, length, 1.0), fallback)
    return unit, ok[..., 0]


def _perpendicular_part(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The part of ``v`` perpendicular to the unit vectors ``axis``."""
    return v - np.einsum("...i,...i->...", v, axis)[..., None] * axis


def _any_perpendicular(axis: np.ndarray) -> np.ndarray:
    """Some unit vector perpendicular to each unit vector of ``axis``."""
    helper = np.where((np.abs(axis[..., 1]) < 0.9)[..., None], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    return _unit_or(np.cross(axis, helper), np.array([1.0, 0.0, 0.0]))[0]


def two_bone_ik(root_m: np.ndarray, mid_m: np.ndarray, end_m: np.ndarray,
                target_m: np.ndarray, pole: np.ndarray | None = None, *,
                lengths_m: tuple[float | np.ndarray, float | np.ndarray] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """New ``(mid_m, end_m)`` positions ``(F, 3)`` that put the limb's end on ``target_m``.

    ``root_m``, ``mid_m``, ``end_m``: the limb's current joint positions; ``target_m``: where
    the end should go. ``pole``: a direction (not a point) the middle joint should bend toward;
    only its part perpendicular to the root → target line counts. Without it (or where it is
    parallel to that line) the limb keeps its current bend side, and a straight limb bends
    toward an arbitrary but fixed perpendicular. ``lengths_m``: the two bone lengths (scalars
    or ``(F,)``); by default those of the current positions.

    Where the target is out of reach the end goes as far as it can along the root → target
    line (straight limb, or fully folded limb when the target is too near the root).
    """
    root, mid, end, target = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (root_m, mid_m, end_m, target_m)))
    if root.shape[-1] != 3:
        raise ValueError(f"points must have 3 coordinates, got shape {root.shape}")
    if lengths_m is None:
        upper = _norm(mid - root)[..., 0]
        lower = _norm(end - mid)[..., 0]
    else:
        upper, lower = (np.broadcast_to(np.asarray(v, dtype=np.float64), root.shape[:-1])
                        for v in lengths_m)
    upper = np.where(np.isfinite(upper), np.abs(upper), 0.0)
    lower = np.where(np.isfinite(lower), np.abs(lower), 0.0)

    # Direction from the root to the target; where the target sits on the root, the limb's
    # current direction, then its upper bone's, then straight down.
    down = np.array([0.0, -1.0, 0.0])
    current_dir, _ = _unit_or(mid - root, down)
    current_dir, _ = _unit_or(end - root, current_dir)
    to_target = target - root
    direction, _ = _unit_or(to_target, current_dir)
    distance = _norm(to_target)[..., 0]
    distance = np.where(np.isfinite(distance), distance, upper + lower)
    reach = np.clip(distance, np.abs(upper - lower), upper + lower)

    # Bend side: the pole's part perpendicular to the line, else the current elbow's, else any.
    fallback = _any_perpendicular(direction)
    bend, _ = _unit_or(_perpendicular_part(mid - root, direction), fallback)
    if pole is not None:
        pole_arr = np.broadcast_to(np.asarray(pole, dtype=np.float64), root.shape)
        bend, _ = _unit_or(_perpendicular_part(pole_arr, direction), bend)

    # Law of cosines: the elbow lies ``along`` the line and ``height`` off it.
    safe_reach = np.where(reach > _EPS, reach, 1.0)
    along = np.where(reach > _EPS, (upper ** 2 - lower ** 2 + reach ** 2) / (2.0 * safe_reach),
                     0.0)
    along = np.clip(along, -upper, upper)
    height = np.sqrt(np.maximum(upper ** 2 - along ** 2, 0.0))
    new_mid = root + along[..., None] * direction + height[..., None] * bend
    new_end = root + reach[..., None] * direction
    return new_mid, new_end
