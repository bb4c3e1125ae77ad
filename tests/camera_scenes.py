"""Camera images of known geometry for the camera-tracking tests and benchmark.

Markers (world points, metres) are projected through virtual :class:`CameraModel` cameras and
drawn as blurred bright blobs (a Gaussian spot, the sensor's blur) on a dark background with
Gaussian sensor noise, into 640 × 480 uint8 images: what an IR-filtered camera sees of
retroreflective markers. Because the geometry is known, so is the truth of every centroid and
every 3D point.

Shapes: markers ``(n, 3)`` metres (NaN: not drawn), pixels ``(n, 2)``, images ``(480, 640)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from clonemotion.tracking.camera_calibration import CalibratedCamera
from clonemotion.tracking.camera_model import CameraModel
from clonemotion.tracking.charuco import BoardSpec

WIDTH, HEIGHT = 640, 480
MARKER_RADIUS_M = 0.01  # a 2 cm marker


def look_at(name: str, position_m, target_m, *, focal_px: float = 480.0,
            distortion=(-0.08, 0.02, 0.0, 0.0, 0.0), size=(WIDTH, HEIGHT)) -> CameraModel:
    """A camera at ``position_m`` looking at ``target_m`` (world Y up; the image's v axis
    points as close to world -Y as the view allows)."""
    position = np.asarray(position_m, dtype=float)
    forward = np.asarray(target_m, dtype=float) - position
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = np.vstack([right, down, forward])  # rows: the camera's axes in the world
    matrix = np.array([[focal_px, 0.0, size[0] / 2 - 0.5], [0.0, focal_px, size[1] / 2 - 0.5],
                       [0.0, 0.0, 1.0]])
    return CameraModel(name, tuple(size), matrix, np.asarray(distortion, dtype=float), rotation,
                       -rotation @ position)


def cabinet_cameras(count: int, centre_m=(0.0, 1.0, 0.0)) -> list[CameraModel]:
    """Two or three cameras placed as a cabinet's: in front of the player (the player faces
    -Z, so at -Z of ``centre_m``), 2-3 m away, at 1-2.5 m height, looking at the play area
    (``centre_m``, about the middle of the body)."""
    cx, cy, cz = centre_m
    places = [(-1.3, 1.2, -2.6), (1.4, 2.4, -2.4), (0.2, 1.7, -3.0)][:count]
    return [look_at(f"cam{k}", (cx + dx, height, cz + dz), (cx, cy, cz))
            for k, (dx, height, dz) in enumerate(places)]


def blob_sigma_px(camera: CameraModel, points_m: np.ndarray) -> np.ndarray:
    """How blurred each marker's spot is: its projected radius, at least a pixel."""
    depth = (np.asarray(points_m) @ camera.rotation.T + camera.translation_m)[:, 2]
    return np.maximum(camera.matrix[0, 0] * MARKER_RADIUS_M / np.maximum(depth, 1e-6), 1.0)


def draw_blobs(pixels: np.ndarray, sigma_px, *, peak: float = 250.0, background: float = 12.0,
               noise: float = 3.0, rng: np.random.Generator | None = None,
               size=(WIDTH, HEIGHT)) -> np.ndarray:
    """An image with a Gaussian spot of ``sigma_px`` at each pixel ``(u, v)`` (NaN rows are left
    out), on ``background`` with Gaussian noise of ``noise`` grey levels."""
    rng = rng if rng is not None else np.random.default_rng(0)
    width, height = size
    image = np.empty((height, width), dtype=np.float32)
    if noise > 0:
        # cv2's generator is several times faster than numpy's on a whole image; seeded from rng
        cv2.setRNGSeed(int(rng.integers(2 ** 31)))
        cv2.randn(image, float(background), float(noise))
    else:
        image[:] = background
    sigmas = np.broadcast_to(np.asarray(sigma_px, dtype=float), (len(pixels),))
    for (u, v), sigma in zip(np.asarray(pixels, dtype=float), sigmas):
        if not (np.isfinite(u) and np.isfinite(v)):
            continue
        reach = int(np.ceil(4 * sigma)) + 1
        u0, u1 = max(int(u) - reach, 0), min(int(u) + reach + 1, width)
        v0, v1 = max(int(v) - reach, 0), min(int(v) + reach + 1, height)
        if u0 >= u1 or v0 >= v1:
            continue
        us = np.arange(u0, u1) - u
        vs = np.arange(v0, v1) - v
        spot = np.exp(-(vs[:, None] ** 2 + us[None, :] ** 2) / (2 * sigma * sigma))
        image[v0:v1, u0:u1] += (peak - background) * spot.astype(np.float32)
    return cv2.convertScaleAbs(np.maximum(image, 0.0, out=image))  # rounds, saturates at 255


def render(camera: CameraModel, points_m: np.ndarray, *, rng: np.random.Generator | None = None,
           noise: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """The image ``camera`` takes of markers ``points_m`` ``(n, 3)`` (NaN rows: hidden), and the
    true pixel of each marker ``(n, 2)`` (NaN where hidden, behind the camera or off the
    image)."""
    points = np.asarray(points_m, dtype=float).reshape(-1, 3)
    pixels = np.full((len(points), 2), np.nan)
    shown = np.isfinite(points).all(axis=1)
    if shown.any():
        depth = (points[shown] @ camera.rotation.T + camera.translation_m)[:, 2]
        seen = np.flatnonzero(shown)[depth > 0.1]
        if len(seen):
            pixels[seen] = camera.project(points[seen])
    width, height = camera.image_size
    off = ~((pixels[:, 0] >= 0) & (pixels[:, 0] <= width - 1) & (pixels[:, 1] >= 0)
            & (pixels[:, 1] <= height - 1))
    pixels[off] = np.nan
    sigma = np.ones(len(points))
    if shown.any():
        sigma[shown] = blob_sigma_px(camera, points[shown])
    image = draw_blobs(pixels, sigma, rng=rng, noise=noise, size=camera.image_size)
    return image, pixels


def separated(pixels: np.ndarray, min_px: float = 8.0) -> np.ndarray:
    """Which of the drawn markers no other drawn marker touches in the image ``(n,)``: only
    those have a centroid of their own."""
    finite = np.isfinite(pixels).all(axis=1)
    gaps = np.linalg.norm(pixels[:, None] - pixels[None], axis=2)
    gaps[~finite] = np.inf
    gaps[:, ~finite] = np.inf
    np.fill_diagonal(gaps, np.inf)
    return finite & (gaps.min(axis=1) > min_px)


@dataclass(frozen=True)
class PipelineTrial:
    """The whole camera pipeline on rendered views of a take: blobs → triangulation →
    labeling. ``errors_m``: each triangulated point's distance from its true marker (points
    more than ``match_m`` from every marker are ghosts, counted in ``ghosts``);
    ``accuracy``: labels right (:func:`labeling_accuracy`, every frame's visible points);
    ``marker_error_m``: the labelled markers' distance from the truth ``(F, 5)`` (NaN: not
    visible)."""

    errors_m: np.ndarray
    ghosts: int
    accuracy: float
    marker_error_m: np.ndarray
    points_per_frame: np.ndarray


def pipeline_trial(positions_m: np.ndarray, rate_hz: float, cameras, *, seed: int = 0,
                   hidden: float = 0.0, match_m: float = 0.02) -> PipelineTrial:
    """Render the markers ``(F, 5, 3)`` through ``cameras``, hide each marker in each view with
    probability ``hidden`` (the body in the way), and run the pipeline."""
    from clonemotion.tracking.blobs import detect_blobs
    from clonemotion.tracking.labeling import Labeler, labeling_accuracy
    from clonemotion.tracking.source import PointCloud
    from clonemotion.tracking.triangulate import Rig, reconstruct

    rng = np.random.default_rng(seed)
    rig = Rig(cameras)
    labeler = Labeler(rate_hz, seed=positions_m[0])
    errors, truths, assignments, marker_errors, counts = [], [], [], [], []
    ghosts = 0
    for k, markers in enumerate(positions_m):
        views = []
        for camera in cameras:
            shown = markers.copy()
            shown[rng.random(len(markers)) < hidden] = np.nan
            image, _ = render(camera, shown, rng=rng)
            views.append(detect_blobs(image).centroids_px)
        points = reconstruct(rig, views).points_m
        distance = np.linalg.norm(points[:, None] - markers[None], axis=2)
        nearest = distance.argmin(axis=1) if len(points) else np.empty(0, dtype=int)
        close = distance[np.arange(len(points)), nearest] < match_m
        errors.append(distance[np.arange(len(points)), nearest][close])
        ghosts += int((~close).sum())
        truths.append(np.where(close, nearest, -1))
        frame = labeler.label(PointCloud(k / rate_hz, points, np.full(len(points), -1)))
        assignments.append(labeler.assignment.copy())
        marker_error = np.linalg.norm(frame.positions_m - markers, axis=1)
        marker_errors.append(np.where(frame.visible, marker_error, np.nan))
        counts.append(len(points))
    accuracy = labeling_accuracy(np.array(assignments), truths)[0]
    return PipelineTrial(np.concatenate(errors), ghosts, accuracy, np.array(marker_errors),
                         np.array(counts))


# -- a calibration file's cameras ------------------------------------------------------------

DATE = datetime(2026, 12, 16, 22, 0, tzinfo=UTC)
BOARD = BoardSpec()


def calibrated_cameras() -> list[CalibratedCamera]:
    """Two calibrated cameras of a cabinet (a lens each, 30 degrees down, turned 20 and -25
    degrees) as a calibration file would hold them."""
    found = []
    for index, (name, source, yaw) in enumerate((("left", 0, 20.0),
                                                 ("right", "/dev/video2", -25.0))):
        rotation = Rotation.from_euler("xy", [30.0, yaw], degrees=True).as_matrix()
        model = CameraModel(name, (640, 480),
                            np.array([[611.3, 0.0, 321.7], [0.0, 609.9, 240.2], [0, 0, 1]]),
                            np.array([-0.11, 0.04, 0.001, -0.0007, 0.0]), rotation,
                            np.array([0.1 * index, -1.2, 2.9]))
        found.append(CalibratedCamera(model, source, 0.12 + index / 100, 0.2, 18 + index,
                                      DATE))
    return found
