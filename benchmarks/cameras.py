"""Camera tracking on rendered images of known geometry (:mod:`tests.camera_scenes`).

Blob detection: 640 × 480 images with 5 blurred bright blobs (Gaussian spots of σ 1.5-2.5 px at
random subpixel places, apart from each other; background 12, sensor noise σ 3 grey levels).
The peer is ``cv2.SimpleBlobDetector`` configured for bright blobs, in the same run: ``blobColor
= 255``, thresholds from our threshold (128) to 255 in its default steps of 10, the same area
range as ours, its inertia filter at our roundness (ratio² = 0.36), convexity and circularity
off. Centroid errors are against the true spot centres.

Triangulation: 5 markers (a standing pose) seen by 3 cabinet cameras: the N-view DLT alone, and
the whole reconstruction (undistortion, epipolar matching, DLT, ghost checks).

Pipeline: the real tennis serve (corpus ``c3d/kinematics_tennis_serve.c3d``, five markers: head
= mean of LFHD RFHD LBHD RBHD, hands LFIN RFIN, feet LANK RANK, 50 Hz) rendered through 2 and 3
virtual cabinet cameras (in front of the player 2.4-3 m from the middle of the play area, at
1.2-2.4 m height), blobs → triangulation → labeling (seeded with the first frame).

Figures:

- ``blob_detect_median_us.640x480_5blobs`` and ``..._simpleblobdetector`` (µs), the speed-up
  (x, goal ≥ 3), and the mean centroid error of each, in % of a pixel (goal ≤ 5 %: 0.05 px);
- ``triangulate_dlt_median_us.5markers_3views`` (goal ≤ 100 µs) and
  ``reconstruct_median_us.5markers_3views`` (matching included; no goal);
- ``camera_pipeline_mean_error.tennis_<n>cams`` (mm, goal ≤ 5) and
  ``camera_pipeline_labels_right.tennis_<n>cams`` (%, goal ≥ 99.9), and the same with 5 % of
  the markers hidden in each view (``..._5pct_hidden``).
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from benchmarks.common import Figure
from clonemotion.tracking.blobs import BlobSettings, detect_blobs
from clonemotion.tracking.c3d import read_marker_c3d
from clonemotion.tracking.triangulate import Rig, reconstruct
from tests.camera_scenes import cabinet_cameras, draw_blobs, pipeline_trial

TENNIS_MAP = ("head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,left_foot=LANK,"
              "right_foot=RANK")
IMAGES = 200
BODY = np.array([[0.0, 1.7, 0.0], [-0.5, 1.1, -0.1], [0.45, 1.2, -0.2], [-0.15, 0.08, 0.0],
                 [0.15, 0.08, 0.05]])


def simple_blob_detector(settings: BlobSettings):
    """The peer, configured for bright blobs (see the module docstring)."""
    params = cv2.SimpleBlobDetector_Params()
    params.filterByColor, params.blobColor = True, 255
    params.minThreshold, params.maxThreshold = float(settings.threshold), 255.0
    params.thresholdStep = 10.0
    low, high = settings.area_range_px
    params.filterByArea, params.minArea, params.maxArea = True, low, high
    params.filterByInertia = True
    params.minInertiaRatio = settings.min_roundness ** 2
    params.filterByConvexity = params.filterByCircularity = False
    params.minDistBetweenBlobs = 3.0
    return cv2.SimpleBlobDetector_create(params)


def _scenes(count: int, seed: int = 0) -> tuple[list[np.ndarray], list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    images, truths = [], []
    for _ in range(count):
        columns = rng.permutation(np.linspace(40, 600, 5)) + rng.uniform(-25, 25, 5)
        pixels = np.column_stack([columns, rng.uniform(30, 450, 5)])
        images.append(draw_blobs(pixels, rng.uniform(1.5, 2.5, 5), rng=rng))
        truths.append(pixels)
    return images, truths


def _timed(work, images) -> tuple[float, list]:
    results, times = [], []
    for image in images:
        start = time.perf_counter()
        results.append(work(image))
        times.append(time.perf_counter() - start)
    return float(np.median(times)), results


def _errors(truths, found) -> np.ndarray:
    errors = []
    for truth, centroids in zip(truths, found):
        if not len(centroids):
            errors.append(np.full(len(truth), np.inf))
            continue
        errors.append(np.linalg.norm(truth[:, None] - centroids[None], axis=2).min(axis=1))
    return np.concatenate(errors)


def blob_figures() -> list[Figure]:
    settings = BlobSettings()
    images, truths = _scenes(IMAGES)
    peer = simple_blob_detector(settings)

    def ours(image):
        return detect_blobs(image, settings).centroids_px

    def theirs(image):
        return np.array([k.pt for k in peer.detect(image)]).reshape(-1, 2)

    ours(images[0]), theirs(images[0])  # warm up
    # interleaved rounds, so both see the same load on a shared machine
    ours_s, theirs_s, found, found_peer = [], [], None, None
    for _ in range(3):
        t, found = _timed(ours, images)
        ours_s.append(t)
        t, found_peer = _timed(theirs, images)
        theirs_s.append(t)
    ours_t, theirs_t = min(ours_s), min(theirs_s)
    error, error_peer = _errors(truths, found), _errors(truths, found_peer)
    return [
        Figure("blob_detect_median_us.640x480_5blobs", ours_t * 1e6, "us"),
        Figure("blob_detect_median_us.640x480_5blobs_simpleblobdetector", theirs_t * 1e6, "us"),
        Figure("blob_detect_speedup_vs_simpleblobdetector.640x480_5blobs", theirs_t / ours_t,
               "x"),
        Figure("blob_centroid_error_mean_pct_of_pixel.640x480_5blobs",
               float(np.mean(error)) * 100, "%"),
        Figure("blob_centroid_error_mean_pct_of_pixel.640x480_5blobs_simpleblobdetector",
               float(np.mean(error_peer)) * 100, "%"),
        Figure("blobs_found.640x480_5blobs", np.isfinite(error).mean() * 100, "%"),
    ]


def triangulation_figures() -> list[Figure]:
    cameras = cabinet_cameras(3)
    rig = Rig(cameras)
    views = [camera.project(BODY) for camera in cameras]
    ideal = np.stack(rig.undistort(views), axis=1)
    seen = np.ones((5, 3), dtype=bool)
    figures = []
    for name, work in (("triangulate_dlt_median_us", lambda: rig.triangulate(ideal, seen)),
                       ("reconstruct_median_us", lambda: reconstruct(rig, views))):
        work()
        times = []
        for _ in range(500):
            start = time.perf_counter()
            work()
            times.append(time.perf_counter() - start)
        figures.append(Figure(f"{name}.5markers_3views", float(np.median(times)) * 1e6, "us"))
    return figures


def pipeline_figures(corpus: Path) -> list[Figure]:
    path = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    if not path.is_file():
        return []
    take = read_marker_c3d(path, TENNIS_MAP)
    centre = np.nanmean(take.positions_m.reshape(-1, 3), axis=0)
    centre[1] = 1.0
    figures = []
    for count in (2, 3):
        for hidden, suffix in ((0.0, ""), (0.05, "_5pct_hidden")):
            trial = pipeline_trial(take.positions_m, take.rate_hz,
                                   cabinet_cameras(count, centre), hidden=hidden)
            what = f"tennis_{count}cams{suffix}"
            figures += [
                Figure(f"camera_pipeline_mean_error.{what}", trial.errors_m.mean() * 1000, "mm"),
                Figure(f"camera_pipeline_labels_right.{what}", trial.accuracy * 100, "%"),
                Figure(f"camera_pipeline_frames_all_5_points.{what}",
                       float((trial.points_per_frame == 5).mean()) * 100, "%"),
            ]
    return figures


def run(corpus: Path) -> list[Figure]:
    return blob_figures() + triangulation_figures() + pipeline_figures(corpus)
