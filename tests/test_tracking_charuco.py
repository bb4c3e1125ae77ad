"""ChArUco calibration on rendered pictures of the board: the truth (each camera's lens and
pose) is known, so the recovered focal length, lens centre and camera positions are checked
against it, and the floor registration against the game's world conventions."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from clonemotion.errors import CalibrationError, TrackerError
from clonemotion.tracking.camera_model import CameraModel
from clonemotion.tracking.charuco import (
    BOARD_TO_WORLD,
    BoardDetector,
    BoardSpec,
    BoardView,
    board_image,
    board_pose,
    calibrate_intrinsics,
    camera_looking_at,
    camera_on_floor,
    coverage,
    coverage_text,
    floor_board_placement,
    pictures,
    refine_by_symmetry,
    render_view,
    source_of,
    sweep_poses,
    symmetric_radius_m,
)

SPEC = BoardSpec()
SIZE = (640, 480)
MATRIX = np.array([[612.0, 0.0, 324.0], [0.0, 609.0, 238.0], [0.0, 0.0, 1.0]])
DISTORTION = np.array([-0.11, 0.045, 0.0008, -0.0006, 0.0])


def lens_camera() -> CameraModel:
    """The camera of the lens calibration: the world is its own frame."""
    return CameraModel("lens", SIZE, MATRIX, DISTORTION, np.eye(3), np.zeros(3))


@pytest.fixture(scope="module")
def lens_views() -> list[BoardView]:
    camera = lens_camera()
    rng = np.random.default_rng(7)
    detector = BoardDetector(SPEC)
    views = []
    for rotation, translation in sweep_poses(SPEC, camera, 16, rng):
        view = detector.detect(render_view(SPEC, camera, rotation, translation, rng=rng))
        if view is not None:
            views.append(view)
    return views


def test_board_picture_has_every_edge_where_the_geometry_puts_it() -> None:
    px_per_m, margin_m = 2000.0, 0.05
    image = cv2.GaussianBlur(board_image(SPEC, px_per_m, margin_m=margin_m), (0, 0), 1.0)
    view = BoardDetector(SPEC).detect(image)
    assert view is not None and view.count == 24
    expected = (view.board_m[:, :2] + margin_m) * px_per_m - 0.5
    assert np.abs(view.pixels - expected).max() < 0.1


def test_rendered_view_puts_corners_where_the_camera_projects_them() -> None:
    camera = lens_camera()
    rotation = Rotation.from_euler("xy", [25, -20], degrees=True).as_matrix()
    translation = np.array([-0.35, -0.25, 1.6])
    image = render_view(SPEC, camera, rotation, translation, rng=np.random.default_rng(1))
    view = BoardDetector(SPEC).detect(image)
    assert view is not None and view.count >= 20
    truth = camera.project(view.board_m @ rotation.T + translation)
    assert np.linalg.norm(truth - view.pixels, axis=1).mean() < 0.05


def test_no_board_in_the_picture_is_none() -> None:
    assert BoardDetector(SPEC).detect(np.full((480, 640), 120, np.uint8)) is None


def test_lens_calibration_recovers_the_focal_length_within_half_a_percent(lens_views) -> None:
    assert len(lens_views) >= 14
    found = calibrate_intrinsics(lens_views, SIZE)
    assert found.matrix[0, 0] == pytest.approx(MATRIX[0, 0], rel=0.005)
    assert found.matrix[1, 1] == pytest.approx(MATRIX[1, 1], rel=0.005)
    assert np.abs(found.matrix[:2, 2] - MATRIX[:2, 2]).max() < 2.0
    assert found.distortion[0] == pytest.approx(DISTORTION[0], abs=0.02)
    assert found.rms_px < 0.3
    assert found.views == len(lens_views)
    # the undistortion it gives agrees with the true lens near the picture's corner
    corner = np.array([[20.0, 20.0]])
    ideal_true = cv2.undistortPoints(corner.reshape(1, 1, 2), MATRIX, DISTORTION, P=MATRIX)
    ideal = cv2.undistortPoints(corner.reshape(1, 1, 2), found.matrix, found.distortion,
                                P=found.matrix)
    assert np.linalg.norm(ideal - ideal_true) < 2.0


def test_too_few_views_is_a_calibration_error_saying_what_to_do(lens_views) -> None:
    with pytest.raises(CalibrationError, match="more angles"):
        calibrate_intrinsics(lens_views[:3], SIZE)


def test_coverage_counts_the_regions_that_saw_corners() -> None:
    view = BoardView(np.arange(3), np.zeros((3, 3)),
                     np.array([[10.0, 10.0], [630.0, 250.0], [100.0, 470.0]]))
    seen = coverage([view], SIZE)
    assert seen.tolist() == [[True, False, False], [False, False, True],
                             [True, False, False]]
    assert coverage_text(seen) == "[#.. / ..# / #..]"


def test_board_to_world_is_a_rotation_with_the_board_normal_down() -> None:
    assert np.allclose(BOARD_TO_WORLD @ BOARD_TO_WORLD.T, np.eye(3))
    assert np.linalg.det(BOARD_TO_WORLD) == pytest.approx(1.0)
    rotation, translation = floor_board_placement(SPEC, (0.3, -1.0))
    # the board's centre lies at the given floor point, its surface at Y = 0, its top edge
    # (board y = 0) toward the screen (-Z) and its left edge on the player's left (-X)
    assert np.allclose(rotation @ SPEC.centre_m + translation, [0.3, 0.0, -1.0])
    corners = SPEC.corners_m() @ rotation.T + translation
    assert np.allclose(corners[:, 1], 0.0)
    top_left = rotation @ np.zeros(3) + translation
    assert top_left[2] < -1.0 and top_left[0] < 0.3
    assert np.allclose(rotation @ [0, 0, 1], [0, -1, 0])


def floor_scene(lens) -> tuple[list[CameraModel], list[CameraModel]]:
    """Three cameras by the screen (-Z) looking at the board on the floor 1.5-1.6 m away; what
    each calibrates to from three pictures with the lens found in ``lens``."""
    board_centre = (0.0, -0.6)
    rotation, translation = floor_board_placement(SPEC, board_centre)
    truths, found = [], []
    detector = BoardDetector(SPEC)
    rng = np.random.default_rng(3)
    for name, eye in (("left", [-1.0, 1.9, -2.2]), ("middle", [0.1, 2.0, -2.0]),
                      ("right", [1.1, 1.5, -2.1])):
        truth = camera_looking_at(name, SIZE, MATRIX, DISTORTION, eye, [0.0, 0.6, 0.0])
        shots = [render_view(SPEC, truth, rotation, translation, rng=rng) for _ in range(3)]
        views = [detector.detect(shot) for shot in shots]
        assert all(view is not None for view in views), name
        pose = board_pose(views, lens.matrix, lens.distortion)
        found.append(camera_on_floor(name, lens, pose, SPEC, board_centre))
        truths.append(truth)
    return truths, found


def test_floor_registration_places_each_camera_within_5_mm(lens_views) -> None:
    # The "extrinsics within 5 mm", 2.4-2.7 m from a board whose squares are ~20 px,
    # with the lens these pictures calibrated; a wrong axis, sign or board origin would put a
    # camera metres off.
    lens = calibrate_intrinsics(lens_views, SIZE)
    truths, found = floor_scene(lens)
    for truth, camera in zip(truths, found):
        assert np.linalg.norm(camera.centre_m - truth.centre_m) < 0.005, truth.name
        angle = Rotation.from_matrix(camera.rotation @ truth.rotation.T).magnitude()
        assert np.degrees(angle) < 0.1, truth.name
        # a point of the play area lands where the true camera sees it
        point = np.array([[0.2, 1.0, 0.1]])
        assert np.linalg.norm(camera.project(point) - truth.project(point)) < 0.3


def test_a_board_seen_from_below_is_refused(lens_views) -> None:
    lens = calibrate_intrinsics(lens_views, SIZE)
    rotation, translation = floor_board_placement(SPEC)
    truth = camera_looking_at("under", SIZE, MATRIX, DISTORTION, [0.2, 1.8, -1.6],
                              [0.0, 0.0, 0.0])
    view = BoardDetector(SPEC).detect(render_view(SPEC, truth, rotation, translation,
                                                  supersample=2))
    pose = board_pose([view], lens.matrix, lens.distortion)
    flipped = type(pose)(pose.rotation @ np.diag([1.0, -1.0, -1.0]), pose.translation_m,
                         pose.rms_px, pose.corners)
    with pytest.raises(CalibrationError, match="under the floor"):
        camera_on_floor("under", lens, flipped, SPEC)


def test_no_board_gives_no_pose_but_an_error() -> None:
    with pytest.raises(CalibrationError, match="not found"):
        board_pose([], MATRIX, DISTORTION)


def test_board_spec_refuses_markers_larger_than_squares() -> None:
    with pytest.raises(CalibrationError, match="smaller"):
        BoardSpec(square_m=0.05, marker_m=0.06)


def test_pictures_from_a_folder_come_in_name_order(tmp_path) -> None:
    for index in (2, 0, 1):
        cv2.imwrite(str(tmp_path / f"view{index}.png"), np.full((4, 6), index * 50, np.uint8))
    (tmp_path / "notes.txt").write_text("not a picture")
    values = [int(image[0, 0]) for image in pictures(str(tmp_path))]
    assert values == [0, 50, 100]
    assert len(list(pictures(str(tmp_path), every=2))) == 2


def test_pictures_from_a_video_file(tmp_path) -> None:
    path = tmp_path / "board.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48), False)
    for index in range(6):
        writer.write(np.full((48, 64), 40 * index, np.uint8))
    writer.release()
    frames = list(pictures(str(path), every=3))
    assert len(frames) == 2 and frames[0].shape == (48, 64)


def test_pictures_from_nowhere_say_what_to_check(tmp_path) -> None:
    with pytest.raises(TrackerError, match="no such camera"):
        next(pictures(str(tmp_path / "missing.avi")))
    with pytest.raises(TrackerError, match="no pictures"):
        next(pictures(str(tmp_path)))
    assert source_of(" 2 ") == 2 and source_of("/dev/video0") == "/dev/video0"


def far_floor_view(eye, rng):
    """A picture of the board on the floor from about 2.7 m (squares of 15-25 px, squashed),
    OpenCV's corners in it and where the true camera puts them."""
    rotation, translation = floor_board_placement(SPEC)
    truth = camera_looking_at("far", SIZE, MATRIX, DISTORTION, eye, [0.0, 0.7, 0.0])
    picture = render_view(SPEC, truth, rotation, translation, rng=rng)
    view = BoardDetector(SPEC).detect(picture, refine=False)
    assert view is not None
    return truth, picture, view, truth.project(view.board_m @ rotation.T + translation)


def test_corners_found_by_symmetry_are_far_nearer_the_truth_than_opencvs() -> None:
    truth, picture, raw, where = far_floor_view([0.2, 1.7, -2.3], np.random.default_rng(4))
    refined = refine_by_symmetry(picture, raw, SPEC)
    assert refined.ids.tolist() == raw.ids.tolist()
    raw_error = np.sqrt(np.mean(np.sum((raw.pixels - where) ** 2, axis=1)))
    error = np.sqrt(np.mean(np.sum((refined.pixels - where) ** 2, axis=1)))
    assert error < 0.06
    assert error < 0.4 * raw_error


def test_corners_found_by_symmetry_place_far_cameras_within_5_mm() -> None:
    # the true lens, so only the corners differ: OpenCV's place these cameras ~15 mm off
    from clonemotion.tracking.charuco import Intrinsics

    lens = Intrinsics(SIZE, MATRIX, DISTORTION, 0.0, 0, np.ones((3, 3), bool))
    detector = BoardDetector(SPEC)
    rng = np.random.default_rng(5)
    plain, refined = [], []
    for eye in ([-1.0, 1.9, -2.2], [0.2, 1.7, -2.3], [1.1, 1.5, -2.1]):
        truth, picture, raw, _ = far_floor_view(eye, rng)
        for errors, view in ((plain, raw), (refined, detector.detect(picture))):
            camera = camera_on_floor("far", lens, board_pose([view], MATRIX, DISTORTION), SPEC)
            errors.append(np.linalg.norm(camera.centre_m - truth.centre_m))
    assert max(refined) < 0.005
    assert np.mean(refined) < 0.4 * np.mean(plain)


def test_a_hidden_corner_is_dropped_not_guessed() -> None:
    _, picture, raw, _ = far_floor_view([-1.0, 1.9, -2.2], np.random.default_rng(6))
    hidden = picture.copy()
    u, v = np.rint(raw.pixels[3]).astype(int)
    hidden[v - 6:v + 7, u - 8:u + 9] = 120  # a foot on it
    refined = refine_by_symmetry(hidden, raw, SPEC)
    assert raw.ids[3] not in refined.ids
    assert refined.count == raw.count - 1


def test_the_symmetric_window_ends_at_the_markers_own_bits() -> None:
    # white margin (110 - 85) / 2 mm plus one of a DICT_4X4 marker's six cells, 85 / 6 mm
    assert symmetric_radius_m(SPEC) == pytest.approx(0.0125 + 0.085 / 6)


def test_a_corner_by_the_picture_edge_keeps_opencvs_place() -> None:
    _, picture, raw, where = far_floor_view([0.2, 1.7, -2.3], np.random.default_rng(8))
    left = int(raw.pixels[:, 0].min()) - 2  # the leftmost corner 2 px from the cut
    edge = int(np.argmin(raw.pixels[:, 0]))
    cut = BoardView(raw.ids, raw.board_m, raw.pixels - [left, 0])
    refined = refine_by_symmetry(picture[:, left:], cut, SPEC)
    assert refined.count == raw.count
    np.testing.assert_array_equal(refined.pixels[edge], cut.pixels[edge])
    others = np.arange(raw.count) != edge
    assert np.abs(refined.pixels[others] - cut.pixels[others]).max() > 0.05  # refined
