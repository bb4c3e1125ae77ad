"""3D points from the blobs of several calibrated cameras, and the reduced one-camera mode.

With two or more cameras (:func:`reconstruct`):

1. Each view's blob centroids are undistorted (ideal pinhole pixels of the same intrinsic
   matrix, :meth:`CameraModel.undistort`).
2. For every pair of views, blobs that fit the **epipolar constraint** (each lies within
   ``epipolar_px`` of the other's epipolar line) are a candidate pair, triangulated from the two.
3. Each candidate is projected into the other views; the nearest blob within
   ``reprojection_px`` joins it. Duplicates (the same blobs reached from another pair) merge.
4. Each candidate is triangulated by **DLT over all the views that see it** (one SVD per point,
   batched), then checked: in front of every camera that sees it, and every view's
   reprojection error within ``reprojection_px``; a view that breaks it is dropped (when two
   remain) and the point solved again. What still fails is a **ghost** (two blobs that met on
   an epipolar line by chance) and is rejected.
5. Candidates are chosen best first — seen by more views, then smaller error — and a blob
   belongs to one point only. A point seen in only one view is never a 3D point; a marker hidden
   in one view still triangulates from the others.

With one camera, :func:`back_project` is the **reduced 2D mode**: the marker's ray at the
calibrated standing distance (the depth along the camera's axis). Only the image plane is
measured; depth is an assumption, so callers must label the result as reduced.

Shapes: pixels of a view ``(n, 2)``; points ``(P, 3)`` metres in the world frame (Y up);
``observations`` ``(P, V)``: the index of the blob of each view each point came from, -1 where
the view does not see it; ``errors_px`` ``(P,)``: the largest reprojection error over its views.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import accumulate, combinations

import numpy as np

from clonemotion.tracking.camera_model import CameraModel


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
    projection matrices and the fundamental matrix of every pair of views."""

    def __init__(self, cameras: Sequence[CameraModel], *, epipolar_px: float = 2.0,
                 reprojection_px: float = 2.0) -> None:
        if len(cameras) < 2:
            raise ValueError("triangulation needs two or more cameras (one camera: back_project)")
        if not (epipolar_px > 0 and reprojection_px > 0):
            raise ValueError("the epipolar and reprojection tolerances must be positive")
        self.cameras = tuple(cameras)
        self.epipolar_px = float(epipolar_px)
        self.reprojection_px = float(reprojection_px)
        self.projections = np.stack([camera.projection for camera in cameras])  # (V, 3, 4)
        # DLT in normalised coordinates (K^-1 x) is well conditioned: the rows are [R | t].
        self._poses = np.stack([np.hstack([c.rotation, c.translation_m[:, None]])
                                for c in cameras])
        # pinhole intrinsics without skew (OpenCV's calibration gives none)
        self._focals = np.array([[c.matrix[0, 0], c.matrix[1, 1]] for c in cameras])
        self._centres = np.array([[c.matrix[0, 2], c.matrix[1, 2]] for c in cameras])
        self._undistorted = [bool(np.any(c.distortion != 0)) for c in cameras]
        self.pairs = tuple(combinations(range(len(cameras)), 2))
        self._fundamental = {}
        for a, b in self.pairs:
            centre = np.append(cameras[a].centre_m, 1.0)
            epipole = self.projections[b] @ centre
            self._fundamental[a, b] = (_skew(epipole) @ self.projections[b]
                                       @ np.linalg.pinv(self.projections[a]))

    def undistort(self, pixels: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Each view's blob pixels as the ideal pinhole camera sees them."""
        out = []
        for camera, flag, view in zip(self.cameras, self._undistorted, pixels):
            view = np.asarray(view, dtype=float).reshape(-1, 2)
            out.append(camera.undistort(view) if flag and len(view) else view)
        return out

    def epipolar_distance(self, a: int, b: int, pixels_a: np.ndarray, pixels_b: np.ndarray
                          ) -> np.ndarray:
        """``(n_a, n_b)``: for each pair of undistorted blobs the larger of the two distances
        (pixels) of a blob from the other's epipolar line."""
        fundamental = self._fundamental[a, b]
        ha = np.column_stack([pixels_a, np.ones(len(pixels_a))])
        hb = np.column_stack([pixels_b, np.ones(len(pixels_b))])
        lines_b = ha @ fundamental.T  # lines in view b of the blobs of view a
        lines_a = hb @ fundamental  # lines in view a of the blobs of view b
        products = ha @ lines_a.T  # (n_a, n_b): x_b^T F x_a
        in_b = np.abs(products) / np.hypot(lines_b[:, 0], lines_b[:, 1])[:, None]
        in_a = np.abs(products) / np.hypot(lines_a[:, 0], lines_a[:, 1])[None, :]
        return np.maximum(in_a, in_b)

    def triangulate(self, pixels: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """N-view DLT: ``pixels`` ``(P, V, 2)`` undistorted, ``seen`` ``(P, V)`` bool (at least
        two a point). Returns ``(P, 3)`` metres.

        Each view gives two rows ``x p3 - p1``, ``y p3 - p2`` of its normalised pose (the
        point's homogeneous coordinate fixed at 1, as for any point at a finite distance);
        the least-squares solution of the stacked rows is one 3 x 3 solve per point."""
        pixels = np.where(seen[..., None], pixels, 0.0)  # unseen views: NaN pixels, no rows
        x = (pixels[..., 0] - self._centres[:, 0]) / self._focals[:, 0]  # (P, V)
        y = (pixels[..., 1] - self._centres[:, 1]) / self._focals[:, 1]
        weight = seen.astype(float)
        poses = self._poses  # (V, 3, 4)
        rows_x = x[..., None] * poses[:, 2] - poses[:, 0]  # (P, V, 4)
        rows_y = y[..., None] * poses[:, 2] - poses[:, 1]
        rows = np.concatenate([rows_x * weight[..., None], rows_y * weight[..., None]], axis=1)
        normal = np.einsum("pri,prj->pij", rows[..., :3], rows[..., :3])
        right = -np.einsum("pri,pr->pi", rows[..., :3], rows[..., 3])
        return np.linalg.solve(normal, right[..., None])[..., 0]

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


def reconstruct(rig: Rig, pixels: Sequence[np.ndarray]) -> Reconstruction:
    """The 3D points the views' blobs agree on (see the module docstring). ``pixels`` holds
    each view's blob centroids ``(n_v, 2)``, as detected (distorted)."""
    if len(pixels) != len(rig.cameras):
        raise ValueError(f"{len(pixels)} views of blobs for {len(rig.cameras)} cameras")
    views = len(rig.cameras)
    ideal = rig.undistort(pixels)
    counts = [len(view) for view in ideal]
    # Every view's blobs in one array, with a row of NaN at the end for "not seen".
    offsets = np.array(list(accumulate(counts, initial=0)))
    table = np.vstack(ideal + [np.full((1, 2), np.nan)])
    missing = offsets[-1]
    seeds = []
    for a, b in rig.pairs:
        if not counts[a] or not counts[b]:
            continue
        ia, ib = np.nonzero(rig.epipolar_distance(a, b, ideal[a], ideal[b]) < rig.epipolar_px)
        if len(ia):
            seed = np.full((len(ia), views), -1, dtype=np.intp)
            seed[:, a], seed[:, b] = ia, ib
            seeds.append(seed)
    if not seeds:
        return _empty(views)
    observations = np.vstack(seeds)

    def gather(obs: np.ndarray) -> np.ndarray:
        rows = np.where(obs >= 0, obs + offsets[:-1], missing)
        return table[rows]  # (P, V, 2)

    points = rig.triangulate(gather(observations), observations >= 0)
    # Each candidate reaches into the views its pair left out.
    if views > 2:
        homogeneous = np.column_stack([points, np.ones(len(points))])
        projected = np.einsum("vij,pj->pvi", rig.projections, homogeneous)
        with np.errstate(divide="ignore", invalid="ignore"):
            image = projected[..., :2] / projected[..., 2:3]
        for view in range(views):
            if not counts[view]:
                continue
            open_rows = observations[:, view] < 0
            if not open_rows.any():
                continue
            gaps = np.linalg.norm(image[open_rows, view, None, :] - ideal[view][None], axis=2)
            nearest = gaps.argmin(axis=1)
            close = gaps[np.arange(len(nearest)), nearest] < rig.reprojection_px
            rows = np.flatnonzero(open_rows)[close]
            observations[rows, view] = nearest[close]
        observations = np.array(sorted({tuple(row) for row in observations.tolist()}),
                                dtype=np.intp)
    points, observations, worst = _solve_and_check(rig, gather, observations)
    if not len(points):
        return _empty(views)
    # Best first: more views, then the smaller error; each blob goes to one point only.
    order = np.lexsort((worst, -(observations >= 0).sum(axis=1)))
    taken = [set() for _ in range(views)]
    chosen = []
    for row in order:
        blobs = observations[row]
        if any(blob >= 0 and blob in taken[view] for view, blob in enumerate(blobs)):
            continue
        for view, blob in enumerate(blobs):
            if blob >= 0:
                taken[view].add(int(blob))
        chosen.append(row)
    chosen = np.array(chosen, dtype=np.intp)
    return Reconstruction(points[chosen], observations[chosen], worst[chosen])


def _solve_and_check(rig: Rig, gather, observations: np.ndarray):
    """DLT over every view of each candidate; a view whose reprojection error is too large
    is dropped once (when two views remain); candidates that still fail are ghosts."""
    for attempt in range(2):
        seen = observations >= 0
        pixels = gather(observations)
        points = rig.triangulate(pixels, seen)
        errors, depth = rig.reprojection(points, pixels)
        errors = np.where(seen, errors, 0.0)
        bad = seen & ((errors > rig.reprojection_px) | ~(depth > 0))
        if attempt == 1 or not bad.any():
            break
        # Drop the worst view of each failing candidate that keeps two views without it.
        fixable = bad.any(axis=1) & (seen.sum(axis=1) > 2)
        worst_view = np.where(seen, np.where(depth > 0, errors, np.inf), -1.0).argmax(axis=1)
        rows = np.flatnonzero(fixable)
        observations = observations.copy()
        observations[rows, worst_view[rows]] = -1
    good = ~bad.any(axis=1) & (seen.sum(axis=1) >= 2) & np.isfinite(points).all(axis=1)
    return points[good], observations[good], errors.max(axis=1)[good]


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
