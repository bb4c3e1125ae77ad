"""Multi-view triangulation (epipolar matching, N-view DLT, ghost rejection), the reduced
one-camera mode, and the whole camera pipeline on the real tennis serve rendered through
virtual cabinet cameras."""

import numpy as np
import pytest

from clonemotion.tracking.c3d import read_marker_c3d
from clonemotion.tracking.triangulate import Rig, back_project, reconstruct
from tests.camera_scenes import cabinet_cameras, look_at, pipeline_trial

TENNIS_MAP = ("head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,left_foot=LANK,"
              "right_foot=RANK")
BODY = np.array([[0.0, 1.7, 0.0], [-0.5, 1.1, -0.1], [0.45, 1.2, -0.2], [-0.15, 0.08, 0.0],
                 [0.15, 0.08, 0.05]])


def _views(cameras, points):
    return [camera.project(points) for camera in cameras]


def _matches(reconstruction, points, tolerance_m=1e-3):
    distance = np.linalg.norm(reconstruction.points_m[:, None] - points[None], axis=2)
    return distance.min(axis=1) < tolerance_m


@pytest.mark.parametrize("count", [2, 3])
def test_exact_blobs_triangulate_to_the_markers(count):
    cameras = cabinet_cameras(count)
    shuffled = [view[np.random.default_rng(k).permutation(len(view))]
                for k, view in enumerate(_views(cameras, BODY))]
    result = reconstruct(Rig(cameras), shuffled)
    assert len(result.points_m) == 5
    assert _matches(result, BODY, 1e-6).all()
    assert (result.views == count).all()
    assert result.errors_px.max() < 1e-6


def test_dlt_matches_opencv_for_two_views():
    import cv2

    cameras = cabinet_cameras(2)
    rig = Rig(cameras)
    ideal = rig.undistort(_views(cameras, BODY))
    ours = rig.triangulate(np.stack(ideal, axis=1), np.ones((5, 2), dtype=bool))
    theirs = cv2.triangulatePoints(cameras[0].projection, cameras[1].projection,
                                   ideal[0].T, ideal[1].T)
    np.testing.assert_allclose(ours, (theirs[:3] / theirs[3]).T, atol=1e-9)


def test_a_marker_hidden_in_one_view_still_triangulates_from_the_others():
    cameras = cabinet_cameras(3)
    views = _views(cameras, BODY)
    views[1] = np.delete(views[1], 2, axis=0)  # the right hand hidden from camera 1
    result = reconstruct(Rig(cameras), views)
    assert len(result.points_m) == 5
    assert _matches(result, BODY).all()
    right_hand = np.linalg.norm(result.points_m - BODY[2], axis=1).argmin()
    assert result.views[right_hand] == 2


def test_a_point_seen_in_only_one_view_is_no_3d_point():
    cameras = cabinet_cameras(3)
    views = _views(cameras, BODY)
    views[0] = np.delete(views[0], 1, axis=0)
    views[2] = np.delete(views[2], 1, axis=0)  # the left hand only in camera 1
    result = reconstruct(Rig(cameras), views)
    assert len(result.points_m) == 4
    assert _matches(result, np.delete(BODY, 1, axis=0)).all()


def test_ghosts_are_rejected_by_the_third_view():
    # Two markers on one epipolar plane of cameras 0 and 1: the crossed pairs fit the
    # epipolar constraint too (ghosts); camera 2 tells them apart.
    cameras = cabinet_cameras(3)
    a = np.array([0.0, 1.0, 0.0])
    baseline = cameras[1].centre_m - cameras[0].centre_m
    b = a + 0.4 * baseline / np.linalg.norm(baseline)
    # b on the plane through both centres and a: move along the baseline, then towards the
    # centre of camera 0 (any point of that plane works)
    b = b + 0.3 * (cameras[0].centre_m - b) / np.linalg.norm(cameras[0].centre_m - b)
    points = np.array([a, b])
    rig = Rig(cameras)
    ideal = rig.undistort(_views(cameras[:2], points) + [np.empty((0, 2))])
    crossed = rig.epipolar_distance(0, 1, ideal[0], ideal[1])
    assert (crossed < 1e-6).all()  # all four pairings fit: two of them are ghosts
    result = reconstruct(rig, _views(cameras, points))
    assert len(result.points_m) == 2
    assert _matches(result, points).all()


def test_stray_blobs_make_no_points():
    cameras = cabinet_cameras(3)
    views = _views(cameras, BODY)
    rng = np.random.default_rng(5)
    views = [np.vstack([view, rng.uniform([0, 0], [640, 480], (3, 2))]) for view in views]
    result = reconstruct(Rig(cameras), views)
    assert _matches(result, BODY).all()
    assert len(result.points_m) == 5


def test_points_behind_a_camera_are_not_points():
    cameras = [look_at("a", (-1.3, 1.2, -2.6), (0.0, 1.0, 0.0), distortion=(0, 0, 0, 0, 0)),
               look_at("b", (1.4, 2.4, -2.4), (0.0, 1.0, 0.0), distortion=(0, 0, 0, 0, 0))]
    rig = Rig(cameras)
    behind = cameras[0].centre_m - 0.5 * (np.array([0.0, 1.0, 0.0]) - cameras[0].centre_m)
    # camera 0 sees it only through the back of its lens (the pixel of its mirror image)
    view0 = cameras[0].matrix @ (cameras[0].rotation @ behind + cameras[0].translation_m)
    pixel0 = (view0[:2] / view0[2])[None]
    pixel1 = cameras[1].project(behind[None])
    assert len(reconstruct(rig, [pixel0, pixel1]).points_m) == 0


def test_empty_views_give_no_points():
    result = reconstruct(Rig(cabinet_cameras(2)), [np.empty((0, 2)), np.empty((0, 2))])
    assert result.points_m.shape == (0, 3)
    with pytest.raises(ValueError, match="3 views"):
        reconstruct(Rig(cabinet_cameras(2)), [np.empty((0, 2))] * 3)
    with pytest.raises(ValueError, match="two or more"):
        Rig(cabinet_cameras(1))


def test_reduced_mode_puts_markers_at_the_standing_distance():
    camera = look_at("solo", (0.0, 1.2, -2.5), (0.0, 1.0, 0.0), distortion=(0, 0, 0, 0, 0))
    standing = np.array([[0.0, 1.6, 0.0], [0.3, 0.5, 0.0]])
    depth = (standing @ camera.rotation.T + camera.translation_m)[:, 2]
    points = back_project(camera, camera.project(standing), float(depth.mean()))
    # the image-plane position is right; the depth is the standing distance (an assumption)
    np.testing.assert_allclose(camera.project(points), camera.project(standing), atol=1e-6)
    np.testing.assert_allclose((points @ camera.rotation.T + camera.translation_m)[:, 2],
                               depth.mean())
    with pytest.raises(ValueError, match="standing distance"):
        back_project(camera, camera.project(standing), 0.0)


@pytest.mark.parametrize("count", [2, 3])
def test_tennis_serve_through_rendered_cameras(corpus, count):
    """The issue's figure: the real serve's five markers rendered as blurred noisy blobs in
    640x480 images of 2 and 3 cabinet cameras, through blobs → triangulation → labeling:
    mean error ≤ 5 mm, labels right ≥ 99.9 %, markers hidden in one view still found."""
    take = read_marker_c3d(corpus / "c3d" / "kinematics_tennis_serve.c3d", TENNIS_MAP)
    centre = np.nanmean(take.positions_m.reshape(-1, 3), axis=0)
    centre[1] = 1.0
    trial = pipeline_trial(take.positions_m, take.rate_hz, cabinet_cameras(count, centre),
                           hidden=0.05)
    assert trial.errors_m.mean() <= 0.005
    assert trial.ghosts == 0
    assert trial.accuracy >= 0.999
    assert np.nanmean(trial.marker_error_m) <= 0.005
    # with 5 % of the markers hidden in each view, most frames still have all five
    assert (trial.points_per_frame == 5).mean() > (0.5 if count == 2 else 0.9)
