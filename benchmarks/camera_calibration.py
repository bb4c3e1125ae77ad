"""Camera calibration with the ChArUco board, on pictures rendered from known cameras.

Data: six 640 x 480 cameras with different lenses (focal lengths 520-700 px, barrel
distortion), each shown the default board (7 x 5 squares of 110 mm) at 20 random placements
1.1-2.2 m away and tilted up to 40 degrees (``charuco.sweep_poses``), then the board lying on
the floor where the player stands, seen from the screen side 2.5-3.1 m away by cameras aimed
at the play area (three pictures each); blur 0.6 px, sensor noise 2 grey levels. No corpus file
is needed: the truth is the geometry the pictures were rendered from.

Figures (the product's path: OpenCV's corners found again by the board's point symmetry,
``charuco.refine_by_symmetry``, in the lens views and on the floor):
``charuco_focal_length_error_max.rendered_640x480`` (%, goal <= 1: the issue's "focal length
within 1 %") the worst of fx, fy over the six lenses;
``charuco_lens_reprojection_rms_pct_of_a_pixel.rendered_640x480`` (%, the lens fit's RMS
reprojection error as a percentage of one pixel: 10 % is 0.1 px; the figure units have no px);
``charuco_floor_camera_position_error_mean`` / ``_max.rendered_2.5_3m`` (mm, goal <= 5: the
issue's "extrinsics within 5 mm") where each camera comes out against where it is, with the
lens it calibrated, and ``charuco_floor_camera_rotation_error_mean`` / ``_max.rendered_2.5_3m``
how far it is turned from the truth, as the mm it moves a point 1 m away (milliradians: the
figure units have no degrees; 1 mm at 1 m is 0.057 degree);
``..._position_error_mean.rendered_2.5_3m_true_lens`` (mm) the same with the true lens: what
the board on the floor alone contributes;
``..._position_error_mean`` / ``_max.rendered_2.5_3m_detector_corners`` (mm) the whole
calibration (lens and floor) with OpenCV's corners as they are;
``charuco_corner_error_rms_pct_of_a_pixel.rendered_2.5_3m`` and ``..._detector_corners`` (%)
the floor corners against where the true camera puts them;
``charuco_floor_reprojection_rms_pct_of_a_pixel.rendered_2.5_3m`` (%);
``charuco_detect.640x480`` (ms a picture, the symmetric search included) and
``charuco_lens_fit.20_views`` (ms).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from benchmarks.common import Figure, best_time_s

LENSES = (  # name, fx, fy, cx, cy, distortion, eye (m), aimed at (m)
    ("left", 605.0, 603.0, 318.0, 243.0, (-0.09, 0.03, 0.0005, 0.0004, 0.0),
     (-1.0, 1.9, -2.2), (0.0, 0.8, 0.0)),
    ("middle", 520.0, 519.0, 325.0, 236.0, (-0.14, 0.06, -0.0006, 0.0003, 0.0),
     (0.15, 1.7, -1.9), (0.0, 0.8, 0.0)),
    ("right", 700.0, 698.0, 321.0, 241.0, (-0.05, 0.01, 0.0002, -0.0005, 0.0),
     (1.1, 1.5, -2.1), (0.0, 0.6, 0.0)),
    ("high_left", 612.0, 609.0, 324.0, 238.0, (-0.11, 0.045, 0.0008, -0.0006, 0.0),
     (-1.3, 2.1, -1.8), (0.0, 0.6, 0.0)),
    ("low_middle", 560.0, 559.0, 316.0, 245.0, (-0.12, 0.05, 0.0, 0.0005, 0.0),
     (-0.1, 1.5, -2.2), (0.0, 0.7, 0.0)),
    ("far_right", 650.0, 648.0, 322.0, 239.0, (-0.08, 0.02, -0.0004, 0.0002, 0.0),
     (1.3, 1.9, -2.0), (0.0, 0.7, 0.0)),
)
VIEWS = 20
FLOOR_PICTURES = 3
SIZE = (640, 480)


def _rotation_rad(found: np.ndarray, truth: np.ndarray) -> float:
    turn = found @ truth.T
    return float(np.arccos(np.clip((np.trace(turn) - 1) / 2, -1.0, 1.0)))


def run(corpus: Path) -> list[Figure]:
    from clonemotion.tracking.camera_model import CameraModel
    from clonemotion.tracking.charuco import (
        BoardDetector,
        BoardSpec,
        Intrinsics,
        board_pose,
        calibrate_intrinsics,
        camera_looking_at,
        camera_on_floor,
        floor_board_placement,
        refine_by_symmetry,
        render_view,
        sweep_poses,
    )

    spec = BoardSpec()
    detector = BoardDetector(spec)
    rng = np.random.default_rng(2026)
    floor = floor_board_placement(spec)
    focal_errors, lens_rms, floor_rms, errors, turns, true_lens_errors = [], [], [], [], [], []
    plain_errors, corner_errors, plain_corner_errors = [], [], []
    detect_s, fit_s = [], []
    for name, fx, fy, cx, cy, distortion, eye, target in LENSES:
        matrix = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        distortion = np.array(distortion)
        own = CameraModel(name, SIZE, matrix, distortion, np.eye(3), np.zeros(3))
        views, plain_views = [], []
        for rotation, translation in sweep_poses(spec, own, VIEWS, rng):
            picture = render_view(spec, own, rotation, translation, rng=rng)
            started = time.perf_counter()
            view = detector.detect(picture)
            detect_s.append(time.perf_counter() - started)
            if view is not None:
                views.append(view)
                plain_views.append(detector.detect(picture, refine=False))
        lens = calibrate_intrinsics(views, SIZE)
        fit_s.append(best_time_s(lambda views=views: calibrate_intrinsics(views, SIZE),
                                 repeats=1))
        focal_errors += [abs(lens.matrix[0, 0] / fx - 1), abs(lens.matrix[1, 1] / fy - 1)]
        lens_rms.append(lens.rms_px)
        truth = camera_looking_at(name, SIZE, matrix, distortion, eye, target)
        shots = [render_view(spec, truth, *floor, rng=rng) for _ in range(FLOOR_PICTURES)]
        plain_seen = [view for view in (detector.detect(shot, refine=False) for shot in shots)
                      if view is not None]
        seen = [refine_by_symmetry(shot, view, spec) for shot, view in zip(shots, plain_seen)]
        if not seen:
            raise RuntimeError(f"camera {name} of the benchmark does not see the floor board")
        for found, where in ((seen, corner_errors), (plain_seen, plain_corner_errors)):
            for view in found:
                where.append(view.pixels - truth.project(view.board_m @ floor[0].T + floor[1]))
        pose = board_pose(seen, lens.matrix, lens.distortion)
        floor_rms.append(pose.rms_px)
        camera = camera_on_floor(name, lens, pose, spec)
        errors.append(np.linalg.norm(camera.centre_m - truth.centre_m))
        turns.append(_rotation_rad(camera.rotation, truth.rotation))
        true = Intrinsics(SIZE, matrix, distortion, 0.0, VIEWS, lens.coverage)
        true_pose = board_pose(seen, matrix, distortion)
        true_lens_errors.append(np.linalg.norm(
            camera_on_floor(name, true, true_pose, spec).centre_m - truth.centre_m))
        plain_lens = calibrate_intrinsics(plain_views, SIZE)
        plain_pose = board_pose(plain_seen, plain_lens.matrix, plain_lens.distortion)
        plain_errors.append(np.linalg.norm(
            camera_on_floor(name, plain_lens, plain_pose, spec).centre_m - truth.centre_m))

    def rms_pct(offsets: list[np.ndarray]) -> float:
        return float(np.sqrt(np.mean(np.sum(np.vstack(offsets) ** 2, axis=1)))) * 100

    return [
        Figure("charuco_focal_length_error_max.rendered_640x480", max(focal_errors) * 100, "%"),
        Figure("charuco_lens_reprojection_rms_pct_of_a_pixel.rendered_640x480",
               float(np.mean(lens_rms)) * 100, "%"),
        Figure("charuco_floor_camera_position_error_mean.rendered_2.5_3m",
               float(np.mean(errors)) * 1000, "mm"),
        Figure("charuco_floor_camera_position_error_max.rendered_2.5_3m",
               float(np.max(errors)) * 1000, "mm"),
        Figure("charuco_floor_camera_rotation_error_mean.rendered_2.5_3m",
               float(np.mean(turns)) * 1000, "mm"),
        Figure("charuco_floor_camera_rotation_error_max.rendered_2.5_3m",
               float(np.max(turns)) * 1000, "mm"),
        Figure("charuco_floor_camera_position_error_mean.rendered_2.5_3m_true_lens",
               float(np.mean(true_lens_errors)) * 1000, "mm"),
        Figure("charuco_floor_camera_position_error_mean.rendered_2.5_3m_detector_corners",
               float(np.mean(plain_errors)) * 1000, "mm"),
        Figure("charuco_floor_camera_position_error_max.rendered_2.5_3m_detector_corners",
               float(np.max(plain_errors)) * 1000, "mm"),
        Figure("charuco_corner_error_rms_pct_of_a_pixel.rendered_2.5_3m",
               rms_pct(corner_errors), "%"),
        Figure("charuco_corner_error_rms_pct_of_a_pixel.rendered_2.5_3m_detector_corners",
               rms_pct(plain_corner_errors), "%"),
        Figure("charuco_floor_reprojection_rms_pct_of_a_pixel.rendered_2.5_3m",
               float(np.mean(floor_rms)) * 100, "%"),
        Figure("charuco_detect.640x480", float(np.median(detect_s)) * 1000, "ms"),
        Figure("charuco_lens_fit.20_views", float(np.mean(fit_s)) * 1000, "ms"),
    ]
