"""3D points from the blobs of several calibrated cameras, and the reduced one-camera mode.

With two or more cameras (:func:`reconstruct`, what the camera source runs on every set of
frames):

1. Each view's blob centroids are undistorted into normalised image coordinates (the camera's
   ray ``K^-1 x`` of the ideal pinhole camera; :func:`cv2.undistortPoints`), all views in one
   table.
2. For every pair of views, blobs that fit the **epipolar constraint** (each lies within
   ``epipolar_px`` of the other's epipolar line, measured in the ideal pinhole picture's pixels)
   are a candidate pair. The essential matrix of every pair is computed once (:class:`Rig`);
   the distances of all pairs of blobs of all pairs of views are one array operation.
3. The candidates are triangulated from their two views and projected into the other views; the
   nearest blob within ``reprojection_px`` of each joins it.
4. Each candidate is triangulated by **DLT over all the views that see it** (all candidates in
   one batch), then checked: in front of every camera that sees it, and every view's
   reprojection error within ``reprojection_px``; a view that breaks it is dropped (when two
   remain) and the point solved again. What still fails is a **ghost** (two blobs that met on
   an epipolar line by chance) and is rejected.
5. Candidates are chosen best first — seen by more views, then smaller error — and a blob
   belongs to one point only (so the copies of one point reached from several pairs of views
   count once). A point seen in only one view is never a 3D point; a marker hidden in one view
   still triangulates from the others.

The DLT rows of a view are the first two rows of ``[x]_x [R | t]`` for the normalised
homogeneous blob ``x = (x, y, 1)`` (a view that does not see the point has ``x = 0``: no rows);
the point's homogeneous coordinate is fixed at 1 (any point at a finite distance), so each point
is the solution of its 3 x 3 normal equations, solved in closed form for the whole batch
(:meth:`Rig._dlt`: a few array operations whatever the batch, the reconstruction being bound by
numpy's overhead per operation on these small arrays, not by arithmetic).

With one camera, :func:`back_project` is the **reduced 2D mode**: the marker's ray at the
calibrated standing distance (the depth along the camera's axis). Only the image plane is
measured; depth is an assumption, so callers must label the result as reduced.

Shapes: pixels of a view ``(n, 2)``; points ``(P, 3)`` metres in the world frame (Y up);
``observations`` ``(P, V)``: the index of the blob of each view each point came from, -1 where
the view does not see it; ``errors_px`` ``(P,)``: the largest reprojection error over its views.
Inside, the blob table is ``(V, M + 1, 3)`` normalised homogeneous coordinates (``M`` the most
blobs of a view), its rows past a view's blobs zero — so index -1 is "not seen".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import cv2
import numpy as np

from clonemotion.tracking.camera_model import CameraModel

# The cofactors of a symmetric 3 x 3 matrix M (flattened, 9) from the products of its entries
# (M (x) M, 81): C[i, j] = M[i+1, j+1] M[i+2, j+2] - M[i+1, j+2] M[i+2, j+1] (indices mod 3).
_COFACTOR_LIFT = np.zeros((9, 9, 9))
for _i in range(3):
    for _j in range(3):
        _i1, _i2, _j1, _j2 = (_i + 1) % 3, (_i + 2) % 3, (_j + 1) % 3, (_j + 2) % 3
        _COFACTOR_LIFT[_i1 * 3 + _j1, _i2 * 3 + _j2, _i * 3 + _j] += 1.0
        _COFACTOR_LIFT[_i1 * 3 + _j2, _i2 * 3 + _j1, _i * 3 + _j] -= 1.0
_COFACTOR_LIFT = _COFACTOR_LIFT.reshape(81, 9)
_BLOCK = np.array([0, 1, 2, 4, 5, 6, 8, 9, 10])  # the 3 x 3 block of a flattened 4 x 4 matrix


@dataclass(frozen=True)
class Reconstruction:
    """The 3D points of one multi-view sample (see the module docstring for shapes)."""

    points_m: np.ndarray
    observations: np.ndarray
    errors_px: np.ndarray

    @property
    def views(self) -> np.ndarray:
        """How many views saw each point ``(P,)``."""
        return (self.observations >= 0).sum(axis=1)


def _skew(vector: np.ndarray) -> np.ndarray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class Rig:
    """Two or more calibrated cameras and what matching needs of them, computed once: the
    normalised poses, the projection matrices and the essential matrix of every pair of views.
    """

    def __init__(self, cameras: Sequence[CameraModel], *, epipolar_px: float = 2.0,
                 reprojection_px: float = 2.0) -> None:
        if len(cameras) < 2:
            raise ValueError("triangulation needs two or more cameras (one camera: back_project)")
        if not (epipolar_px > 0 and reprojection_px > 0):
            raise ValueError("the epipolar and reprojection tolerances must be positive")
        self.cameras = tuple(cameras)
        self.epipolar_px = float(epipolar_px)
        self.reprojection_px = float(reprojection_px)
        views = len(cameras)
        self.projections = np.stack([camera.projection for camera in cameras])  # (V, 3, 4)
        # [R | t]: the DLT in normalised coordinates (K^-1 x) is well conditioned
        self._poses = np.stack([np.hstack([c.rotation, c.translation_m[:, None]])
                                for c in cameras])
        # pinhole intrinsics without skew (OpenCV's calibration gives none)
        self._focals = np.array([[c.matrix[0, 0], c.matrix[1, 1]] for c in cameras])
        self._centres = np.array([[c.matrix[0, 2], c.matrix[1, 2]] for c in cameras])
        self._lenses = [(c.matrix, c.distortion) if np.any(c.distortion != 0) else None
                        for c in cameras]
        self.pairs = tuple(combinations(range(views), 2))
        pairs = np.array(self.pairs, dtype=np.intp)  # (P, 2)
        self._pair_a, self._pair_b = pairs[:, 0], pairs[:, 1]
        self._pair_views = pairs
        # Essential matrices: x_b^T E x_a = 0 for normalised x_a, x_b of one point.
        essential = []
        for a, b in self.pairs:
            rotation = cameras[b].rotation @ cameras[a].rotation.T
            translation = cameras[b].translation_m - rotation @ cameras[a].translation_m
            essential.append(_skew(translation) @ rotation)
        essential = np.array(essential)  # (P, 3, 3)
        # (P, 2, 3, 3): x_a @ E^T is the line in b of a blob of a, x_b @ E the line in a of b's
        self._line_maps = np.stack([essential.transpose(0, 2, 1), essential], axis=1)
        # A normalised line (l0, l1, l2) is the pixel line (l0 / fx, l1 / fy, .): its distance
        # in pixels divides by the norm of the scaled (l0, l1); scaled by 1/tolerance as well,
        # so that "within the tolerance" is a comparison with 1.
        inverse_focals = 1.0 / (self._focals * self.epipolar_px)
        self._line_scales = np.stack([inverse_focals[pairs[:, 1]], inverse_focals[pairs[:, 0]]],
                                     axis=1)[:, :, None, :]  # (P, 2, 1, 2)
        self._focal_scales = (self._focals / self.reprojection_px)[:, None, :]  # (V, 1, 2)
        self._reprojection_scales = self._focals / self.reprojection_px  # (V, 2)
        self._view_index = np.arange(views)
        self._rotations_stacked = np.hstack([c.rotation.T for c in cameras])  # (3, 3V)
        self._translations_stacked = np.concatenate([c.translation_m for c in cameras])
        # The DLT's normal matrix is linear in the products of each view's ray coordinates:
        # sum over views and i, j of ray_i ray_j G[v, i, j] (see _dlt), G computed once here.
        gram = np.zeros((views, 3, 3, 4, 4))
        for view, (p1, p2, p3) in enumerate(self._poses):
            gram[view, 0, 0] = gram[view, 1, 1] = np.outer(p3, p3)
            gram[view, 0, 2], gram[view, 2, 0] = -np.outer(p3, p1), -np.outer(p1, p3)
            gram[view, 1, 2], gram[view, 2, 1] = -np.outer(p3, p2), -np.outer(p2, p3)
            gram[view, 2, 2] = np.outer(p1, p1) + np.outer(p2, p2)
        self._gram = gram.reshape(9 * views, 16)

    # -- the public steps (each usable alone; reconstruct runs them on the blob table) ---------

    def undistort(self, pixels: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Each view's blob pixels as the ideal pinhole camera sees them."""
        out = []
        for camera, view in zip(self.cameras, pixels):
            view = np.asarray(view, dtype=float).reshape(-1, 2)
            out.append(camera.undistort(view) if np.any(camera.distortion != 0) and len(view)
                       else view)
        return out

    def epipolar_distance(self, a: int, b: int, pixels_a: np.ndarray, pixels_b: np.ndarray
                          ) -> np.ndarray:
        """``(n_a, n_b)``: for each pair of undistorted blobs the larger of the two distances
        (pixels) of a blob from the other's epipolar line."""
        pair = self.pairs.index((a, b))
        ha, hb = self._normalised(a, pixels_a), self._normalised(b, pixels_b)
        lines_b = ha @ self._line_maps[pair, 0]  # lines in view b of the blobs of view a
        lines_a = hb @ self._line_maps[pair, 1]
        products = np.abs(lines_b @ hb.T)  # (n_a, n_b): x_b^T E x_a
        scales = self._line_scales[pair, :, 0] * self.epipolar_px
        in_b = products / np.linalg.norm(lines_b[:, :2] * scales[0], axis=1)[:, None]
        in_a = products / np.linalg.norm(lines_a[:, :2] * scales[1], axis=1)[None, :]
        return np.maximum(in_a, in_b)

    def triangulate(self, pixels: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """N-view DLT: ``pixels`` ``(P, V, 2)`` undistorted, ``seen`` ``(P, V)`` bool (at least
        two a point). Returns ``(P, 3)`` metres."""
        rays = np.zeros(pixels.shape[:-1] + (3,))
        rays[..., :2] = (np.where(seen[..., None], pixels, 0.0) - self._centres) / self._focals
        rays[..., 2] = seen
        rays[~seen] = 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            return self._dlt(rays)

    def reprojection(self, points_m: np.ndarray, pixels: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Each point's reprojection error in each view ``(P, V)`` (pixels) and its depth in
        each camera ``(P, V)`` (metres)."""
        homogeneous = np.column_stack([points_m, np.ones(len(points_m))])
        projected = np.einsum("vij,pj->pvi", self.projections, homogeneous)
        depth = projected[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            image = projected[..., :2] / depth[..., None]
        return np.linalg.norm(image - pixels, axis=2), depth

    # -- inside ---------------------------------------------------------------------------------

    def _normalised(self, view: int, pixels: np.ndarray) -> np.ndarray:
        pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
        rays = (pixels - self._centres[view]) / self._focals[view]
        return np.column_stack([rays, np.ones(len(rays))])

    def _table(self, pixels: Sequence[np.ndarray]) -> np.ndarray:
        """The blob table ``(V, M + 1, 3)`` (module docstring), from the detected pixels."""
        views = [np.asarray(view, dtype=float).reshape(-1, 2) for view in pixels]
        most = max(len(view) for view in views)
        table = np.zeros((len(views), most + 1, 3))
        for k, (view, lens) in enumerate(zip(views, self._lenses)):
            n = len(view)
            if not n:
                continue
            if lens is None:
                table[k, :n, :2] = (view - self._centres[k]) / self._focals[k]
            else:
                table[k, :n, :2] = cv2.undistortPoints(view, *lens).reshape(n, 2)
            table[k, :n, 2] = 1.0
        return table

    def _dlt(self, rays: np.ndarray) -> np.ndarray:
        """``(P, V, 3)`` normalised homogeneous rays (zero: not seen) → ``(P, 3)`` points, the
        least-squares solution of every point's DLT rows (module docstring).

        The rows of a view are ``x p3 - w p1`` and ``y p3 - w p2`` (``p`` the rows of its
        ``[R | t]``), so their normal matrix ``A`` (4 x 4) is a fixed linear map of the ray's
        products ``x x, x y, ..., w w`` (``Rig._gram``): one matrix product for the batch. The
        point solves ``M X = -b`` (``M`` the 3 x 3 block of ``A``, ``b`` its last column):
        ``X = -C b / det M`` with ``C`` the cofactors of ``M`` (symmetric), and ``C [M | b]``
        is ``[det M I | C b]``."""
        count = len(rays)
        normal = (rays[..., :, None] * rays[..., None, :]).reshape(count, -1) @ self._gram
        block = normal[:, _BLOCK]
        cofactors = ((block[:, :, None] * block[:, None, :]).reshape(count, 81)
                     @ _COFACTOR_LIFT).reshape(count, 3, 3)
        solved = cofactors @ normal.reshape(count, 4, 4)[:, :3, :]  # (P, 3, 4)
        return solved[:, :, 3] / -solved[:, :1, 0]

    def _project(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised image coordinates ``(P, V, 2)`` and depths ``(P, V)`` of points."""
        in_cameras = (points_m @ self._rotations_stacked + self._translations_stacked
                      ).reshape(len(points_m), -1, 3)
        depth = in_cameras[..., 2]
        return in_cameras[..., :2] / depth[..., None], depth


def reconstruct(rig: Rig, pixels: Sequence[np.ndarray]) -> Reconstruction:
    """The 3D points the views' blobs agree on (see the module docstring). ``pixels`` holds
    each view's blob centroids ``(n_v, 2)``, as detected (distorted)."""
    views = len(rig.cameras)
    if len(pixels) != views:
        raise ValueError(f"{len(pixels)} views of blobs for {views} cameras")
    table = rig._table(pixels)
    with np.errstate(divide="ignore", invalid="ignore"):
        observations = _epipolar_pairs(rig, table)
        if not len(observations):
            return _empty(views)
        if views > 2:
            observations = _extend(rig, table, observations)
        points, observations, errors = _solve_and_check(rig, table, observations)
    if not len(points):
        return _empty(views)
    return _choose(points, observations, errors, table.shape[1])


def _epipolar_pairs(rig: Rig, table: np.ndarray) -> np.ndarray:
    """``(S, V)`` observations: every pair of blobs of every pair of views that fits the
    epipolar constraint, one view pair's blobs set and the others -1."""
    both = table[rig._pair_views]  # (P, 2, M + 1, 3): the blobs of views a and b of each pair
    lines = both @ rig._line_maps  # [:, 0] lines in b of a's blobs, [:, 1] lines in a of b's
    scaled = lines[..., :2] * rig._line_scales
    lengths = np.einsum("...i,...i->...", scaled, scaled)  # (P, 2, M + 1), in tolerances²
    products = lines[:, 0] @ both[:, 1].transpose(0, 2, 1)  # (P, M + 1, M + 1): x_b^T E x_a
    # both distances |x_b^T E x_a| / |line| within the tolerance (empty rows: 0 < 0 fails)
    fits = products * products < np.minimum(lengths[:, 0, :, None], lengths[:, 1, None, :])
    pair, in_a, in_b = np.nonzero(fits)
    observations = np.full((len(pair), table.shape[0]), -1, dtype=np.intp)
    rows = np.arange(len(pair))
    observations[rows, rig._pair_a[pair]] = in_a
    observations[rows, rig._pair_b[pair]] = in_b
    return observations


def _extend(rig: Rig, table: np.ndarray, observations: np.ndarray) -> np.ndarray:
    """Each candidate triangulated from its pair, projected into the other views: the nearest
    blob within the reprojection tolerance joins it."""
    points = rig._dlt(table[rig._view_index, observations])
    image, _ = rig._project(points)  # (S, V, 2)
    gaps = (image[:, :, None, :] - table[None, :, :, :2]) * rig._focal_scales
    gaps = np.einsum("...i,...i->...", gaps, gaps)  # (S, V, M + 1), in tolerances²
    gaps[:, table[:, :, 2] == 0] = np.inf  # rows that are no blob
    nearest = gaps.argmin(axis=2)
    close = (gaps.min(axis=2) < 1.0) & (observations < 0)
    return np.where(close, nearest, observations)


def _solve_and_check(rig: Rig, table: np.ndarray, observations: np.ndarray):
    """DLT over every view of each candidate; a view whose reprojection error is too large
    (or that sees the point behind it) is dropped once (when two views remain); candidates
    that still fail are ghosts. Returns the points, observations and errors (pixels) of those
    that pass."""
    for attempt in range(2):
        rays = table[rig._view_index, observations]  # (S, V, 3)
        points = rig._dlt(rays)
        image, depth = rig._project(points)
        gaps = (image - rays[..., :2]) * rig._reprojection_scales
        errors = np.einsum("...i,...i->...", gaps, gaps)  # (S, V), in tolerances²
        seen = observations >= 0
        bad = seen & ~((errors <= 1.0) & (depth > 0))  # NaN (no solution) is bad too
        if attempt == 1 or not bad.any():
            break
        # Drop the worst view of each failing candidate that keeps two views without it.
        fixable = bad.any(axis=1) & (seen.sum(axis=1) > 2)
        worst_view = np.where(seen, np.where(depth > 0, errors, np.inf), -1.0).argmax(axis=1)
        rows = np.flatnonzero(fixable)
        observations = observations.copy()
        observations[rows, worst_view[rows]] = -1
    good = ~bad.any(axis=1)
    worst = np.sqrt(np.where(seen[good], errors[good], 0.0).max(axis=1)) * rig.reprojection_px
    return points[good], observations[good], worst


def _choose(points: np.ndarray, observations: np.ndarray, errors: np.ndarray,
            stride: int) -> Reconstruction:
    """Best first (more views, then the smaller error); each blob goes to one point only."""
    seen = observations >= 0
    order = np.lexsort((errors, -seen.sum(axis=1)))
    # every blob of every view as one number (view * stride + blob); -1 not seen
    blobs = np.where(seen, observations + np.arange(observations.shape[1]) * stride, -1)
    taken: set[int] = set()
    chosen = []
    for row, used in zip(order.tolist(), blobs[order].tolist()):
        used = [blob for blob in used if blob >= 0]
        if taken.isdisjoint(used):
            taken.update(used)
            chosen.append(row)
    return Reconstruction(points[chosen], observations[chosen], errors[chosen])


def _empty(views: int) -> Reconstruction:
    return Reconstruction(np.empty((0, 3)), np.empty((0, views), dtype=np.intp), np.empty(0))


def back_project(camera: CameraModel, pixels: np.ndarray, distance_m: float) -> np.ndarray:
    """The reduced 2D mode: each blob's point on its ray at ``distance_m`` along the camera's
    axis (the calibrated standing distance), ``(n, 3)`` metres. Only the image-plane position
    is measured; the depth is assumed."""
    if not distance_m > 0:
        raise ValueError(f"the standing distance must be positive, got {distance_m}")
    ideal = camera.undistort(np.asarray(pixels, dtype=float).reshape(-1, 2))
    homogeneous = np.column_stack([ideal, np.ones(len(ideal))])
    rays = homogeneous @ np.linalg.inv(camera.matrix).T  # z = 1 in the camera frame
    in_camera = rays * distance_m
    return (in_camera - camera.translation_m) @ camera.rotation
