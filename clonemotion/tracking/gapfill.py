"""Offline gap filling for reports: the frames a marker was hidden, estimated from the whole take.

Live play fills short occlusions by prediction (:mod:`clonemotion.tracking.labeling`); a report
can do better, because it sees both sides of a gap and every other marker. :func:`fill_gaps`
follows a hidden marker with its neighbours: the markers that keep the most constant distance
to it (on the same body segment) and are seen throughout the gap. Their positions give a local
frame in every sample (the rigid motion, by Kabsch's method, that carries their mean layout onto
where they are); in that frame the hidden marker moves little, so a cubic spline through its
local coordinates on both sides of the gap, carried back by the local frame, follows the body's
turns that a spline in the world frame cuts across. Where fewer than ``min_neighbours`` markers
stay within ``rigid_tolerance_m`` of the hidden one (the five game markers, far apart on
different limbs), it falls back to a cubic spline of the world positions.

Shapes: ``t_s`` ``(F,)``; ``positions_m`` ``(F, M, 3)`` with NaN where a marker was not seen.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline


def fill_gaps(t_s: np.ndarray, positions_m: np.ndarray, *, neighbours: int = 5,
              min_neighbours: int = 3, rigid_tolerance_m: float = 0.05,
              max_gap_s: float | None = None) -> np.ndarray:
    """``positions_m`` with its gaps filled (see the module docstring); a new array.

    A gap longer than ``max_gap_s`` is left NaN, as is any marker seen in fewer than two
    samples. Gaps before a marker's first or after its last sample hold its nearest local
    (or world) position rather than extrapolate.
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    positions = np.array(positions_m, dtype=float)
    if positions.ndim != 3 or positions.shape[2] != 3 or len(positions) != len(t_s):
        raise ValueError(f"positions_m must be (F, M, 3) with F = {len(t_s)} samples, got "
                         f"{positions.shape}")
    seen = np.isfinite(positions).all(axis=2)
    filled = positions.copy()
    for marker in np.flatnonzero(~seen.all(axis=0)):
        if seen[:, marker].sum() < 2:
            continue
        ranked = _rigid_neighbours(positions, seen, marker, rigid_tolerance_m)
        for start, stop in _gaps(seen[:, marker]):
            if max_gap_s is not None and t_s[stop - 1] - t_s[start] > max_gap_s + 1e-9:
                continue
            usable = [j for j in ranked if seen[start:stop, j].all()][:neighbours]
            if len(usable) >= min_neighbours:
                filled[start:stop, marker] = _local_fill(t_s, positions, seen, marker, usable,
                                                         start, stop)
            else:
                filled[start:stop, marker] = _spline(t_s[seen[:, marker]],
                                                     positions[seen[:, marker], marker],
                                                     t_s[start:stop])
    return filled


def _gaps(seen: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of each run of unseen samples."""
    edges = np.diff(np.concatenate([[0], (~seen).astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _rigid_neighbours(positions: np.ndarray, seen: np.ndarray, marker: int,
                      tolerance_m: float) -> list[int]:
    """Other markers whose distance to ``marker`` varies by less than ``tolerance_m``
    (standard deviation over the samples both are seen), most constant first."""
    both = seen & seen[:, marker:marker + 1]
    spread = np.full(positions.shape[1], np.inf)
    for j in range(positions.shape[1]):
        if j != marker and both[:, j].sum() >= 2:
            spread[j] = np.std(np.linalg.norm(positions[both[:, j], j]
                                              - positions[both[:, j], marker], axis=1))
    order = np.argsort(spread)
    return [int(j) for j in order if spread[j] < tolerance_m]


def _local_frames(points: np.ndarray, layout: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, the rotation ``(F, 3, 3)`` and translation ``(F, 3)`` carrying ``layout``
    ``(k, 3)`` onto ``points`` ``(F, k, 3)`` best in least squares (Kabsch)."""
    centre = points.mean(axis=1)
    layout_centre = layout.mean(axis=0)
    covariance = np.einsum("ki,fkj->fij", layout - layout_centre, points - centre[:, None])
    u, _, vt = np.linalg.svd(covariance)
    sign = np.sign(np.linalg.det(u @ vt))
    vt[:, 2] *= sign[:, None]  # a rotation, never a reflection
    rotation = np.transpose(u @ vt, (0, 2, 1))
    return rotation, centre - np.einsum("fij,j->fi", rotation, layout_centre)


def _local_fill(t_s: np.ndarray, positions: np.ndarray, seen: np.ndarray, marker: int,
                neighbours: list[int], start: int, stop: int) -> np.ndarray:
    """The marker over ``start:stop`` in its neighbours' local frame, splined and carried back."""
    known = seen[:, [marker, *neighbours]].all(axis=1)
    points = positions[:, neighbours]
    layout = points[known].mean(axis=0)
    rotation, offset = _local_frames(points[known], layout)
    local = np.einsum("fji,fj->fi", rotation, positions[known, marker] - offset)
    gap_rotation, gap_offset = _local_frames(points[start:stop], layout)
    inside = _spline(t_s[known], local, t_s[start:stop])
    return np.einsum("fij,fj->fi", gap_rotation, inside) + gap_offset


def _spline(times: np.ndarray, values: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """A cubic spline through ``values`` at ``times``, evaluated at ``wanted``; held at the
    first and last value outside them."""
    if len(times) < 2:
        return np.repeat(values[:1], len(wanted), axis=0)
    result = CubicSpline(times, values, extrapolate=False)(wanted)
    result[wanted < times[0]] = values[0]
    result[wanted > times[-1]] = values[-1]
    return result
