"""`clonemotion calibrate cameras` on recorded pictures rendered from known cameras: it reports
coverage, views and reprojection error, writes a calibration file whose cameras are where the
truth puts them, and refuses what it cannot calibrate well, saying what to do."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from clonemotion.cli import main
from clonemotion.tracking.camera_calibration import (
    read_camera_calibration,
    read_camera_calibration_file,
)
from clonemotion.tracking.charuco import (
    BoardSpec,
    camera_looking_at,
    floor_board_placement,
    render_view,
    sweep_poses,
)

SPEC = BoardSpec()
SIZE = (640, 480)
MATRIX = np.array([[605.0, 0.0, 318.0], [0.0, 603.0, 243.0], [0.0, 0.0, 1.0]])
DISTORTION = np.array([-0.09, 0.03, 0.0005, 0.0004, 0.0])
BOARD_AT = (0.2, -0.5)
EYES = {"left": [-0.9, 1.8, -2.1], "right": [1.0, 1.6, -2.0]}


def truth(name: str):
    return camera_looking_at(name, SIZE, MATRIX, DISTORTION, EYES[name], [0.0, 0.7, 0.0])


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """For each camera, a folder of 16 lens pictures and one of 2 floor pictures."""
    root = tmp_path_factory.mktemp("recordings")
    rng = np.random.default_rng(11)
    floor = floor_board_placement(SPEC, BOARD_AT)
    for name in EYES:
        camera = truth(name)
        (root / name / "lens").mkdir(parents=True)
        (root / name / "floor").mkdir()
        for index, (rotation, translation) in enumerate(sweep_poses(SPEC, camera, 16, rng)):
            cv2.imwrite(str(root / name / "lens" / f"{index:02d}.png"),
                        render_view(SPEC, camera, rotation, translation, rng=rng))
        for index in range(2):
            cv2.imwrite(str(root / name / "floor" / f"{index}.png"),
                        render_view(SPEC, camera, *floor, rng=rng))
    return root


def arguments(root, out, *extra: str) -> list[str]:
    found = ["calibrate", "cameras", "--out", str(out), "--board-at",
             f"{BOARD_AT[0]},{BOARD_AT[1]}"]
    for name in EYES:
        found += ["--camera", f"{name}={root / name / 'lens'}",
                  "--floor", f"{name}={root / name / 'floor'}"]
    return found + list(extra)


def test_calibration_from_recordings_places_the_cameras_within_5_mm(recordings, tmp_path,
                                                                    capsys) -> None:
    out = tmp_path / "cameras.toml"
    assert main(arguments(recordings, out)) == 0
    said = capsys.readouterr().out
    assert "left: view 16, " in said and "coverage [" in said
    assert "reprojection error" in said and f"wrote {out}: 2 cameras" in said
    models = read_camera_calibration(out)
    assert [m.name for m in models] == ["left", "right"]
    for model in models:
        real = truth(model.name)
        assert model.matrix[0, 0] == pytest.approx(MATRIX[0, 0], rel=0.01)
        # the "extrinsics within 5 mm", 2.3-2.7 m from the floor board
        assert np.linalg.norm(model.centre_m - real.centre_m) < 0.005, model.name
    whole = read_camera_calibration_file(out)
    assert all(0 < camera.reprojection_px < 0.5 for camera in whole.cameras)
    assert [camera.views for camera in whole.cameras] == [16, 16]
    assert whole.cameras[0].source == str(recordings / "left" / "lens")


def test_an_error_above_the_limit_is_refused_with_what_to_do(recordings, tmp_path,
                                                              capsys) -> None:
    out = tmp_path / "cameras.toml"
    assert main(arguments(recordings, out, "--max-error", "0.01")) == 1
    said = capsys.readouterr().err
    assert "above the limit 0.01 px" in said and "flat" in said and "run again" in said
    assert not out.exists()


def test_a_recording_needs_its_floor_pictures(recordings, tmp_path, capsys) -> None:
    out = tmp_path / "cameras.toml"
    assert main(["calibrate", "cameras", "--out", str(out), "--camera",
                 f"left={recordings / 'left' / 'lens'}"]) == 1
    assert "--floor left=SOURCE" in capsys.readouterr().err


def test_pictures_without_the_board_say_to_show_it(tmp_path, capsys) -> None:
    folder = tmp_path / "empty"
    folder.mkdir()
    for index in range(3):
        cv2.imwrite(str(folder / f"{index}.png"), np.full((480, 640), 90, np.uint8))
    assert main(["calibrate", "cameras", "--out", str(tmp_path / "c.toml"), "--camera",
                 f"left={folder}", "--floor", f"left={folder}"]) == 1
    said = capsys.readouterr().err
    assert "found in 0 pictures" in said and "more angles" in said


def test_floor_pictures_without_the_board_say_where_to_lay_it(recordings, tmp_path,
                                                              capsys) -> None:
    empty = tmp_path / "floor"
    empty.mkdir()
    cv2.imwrite(str(empty / "0.png"), np.full((480, 640), 90, np.uint8))
    assert main(["calibrate", "cameras", "--out", str(tmp_path / "c.toml"), "--camera",
                 f"left={recordings / 'left' / 'lens'}", "--floor", f"left={empty}"]) == 1
    assert "does not see the board on the floor" in capsys.readouterr().err


def test_a_camera_that_cannot_be_opened_says_what_to_check(tmp_path, capsys) -> None:
    assert main(["calibrate", "cameras", "--out", str(tmp_path / "c.toml"), "--camera",
                 f"left={tmp_path / 'nothing.avi'}", "--floor", "left=0"]) == 1
    assert "no such camera, video file or folder" in capsys.readouterr().err
    assert main(["calibrate", "cameras", "--out", str(tmp_path / "c.toml"), "--camera",
                 f"left={tmp_path / 'no-such-folder'}"]) == 1  # not "a recording: --floor"
    assert "no-such-folder: no such camera, video file or folder" in capsys.readouterr().err


def test_malformed_arguments_are_refused(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit):
        main(["calibrate", "cameras", "--camera", "left"])
    assert "NAME=SOURCE" in capsys.readouterr().err
    assert main(["calibrate", "cameras", "--out", str(tmp_path / "c.toml"), "--camera",
                 "a=0", "--camera", "a=1"]) == 1
    assert "must differ" in capsys.readouterr().err


def test_a_live_camera_collects_moved_views_then_waits_for_the_floor_board(
        recordings, tmp_path, capsys, monkeypatch) -> None:
    """Camera 0 stands for a live camera (its pictures are the recording's, each twice, as a
    camera repeats a still board): repeated views are skipped, the lens phase stops at
    --views, and the floor phase waits for Enter."""
    import clonemotion.tracking.charuco as charuco

    lens = list(charuco.pictures(str(recordings / "left" / "lens")))
    floor = list(charuco.pictures(str(recordings / "left" / "floor")))
    calls, prompts = [], []

    def live_pictures(source, *, every=1):
        assert source == 0
        calls.append(source)
        return iter([p for p in lens for _ in range(2)] if len(calls) == 1 else floor)

    monkeypatch.setattr(charuco, "pictures", live_pictures)
    monkeypatch.setattr("builtins.input", lambda *a: prompts.append(a) or "")
    out = tmp_path / "cameras.toml"
    assert main(["calibrate", "cameras", "--out", str(out), "--camera", "left=0",
                 "--views", "12", "--board-at", f"{BOARD_AT[0]},{BOARD_AT[1]}"]) == 0
    said = capsys.readouterr().out
    assert "left: view 12/12," in said and "view 13" not in said
    assert "show the board to camera 0" in said and "lay the board flat on the floor" in said
    assert len(prompts) == 1 and len(calls) == 2
    whole = read_camera_calibration_file(out)
    assert whole.cameras[0].source == 0 and whole.cameras[0].views == 12


def test_a_live_floor_phase_without_a_terminal_says_what_to_do(recordings, tmp_path, capsys,
                                                                monkeypatch) -> None:
    import clonemotion.tracking.charuco as charuco

    lens = list(charuco.pictures(str(recordings / "left" / "lens")))
    monkeypatch.setattr(charuco, "pictures", lambda source, *, every=1: iter(lens))

    def no_terminal(*_):
        raise EOFError

    monkeypatch.setattr("builtins.input", no_terminal)
    assert main(["calibrate", "cameras", "--out", str(tmp_path / "c.toml"), "--camera",
                 "left=0", "--views", "10"]) == 1
    assert "press Enter" in capsys.readouterr().err


def test_the_board_to_print_is_the_board_the_calibration_finds(tmp_path, capsys) -> None:
    out = tmp_path / "board.png"
    assert main(["calibrate", "board", "--out", str(out), "--dpi", "100"]) == 0
    assert "print it at 100 %" in capsys.readouterr().out
    image = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    px_per_m = 100 / 0.0254
    assert image.shape[1] == pytest.approx((7 + 1) * 0.11 * px_per_m, abs=2)
    from clonemotion.tracking.charuco import BoardDetector

    view = BoardDetector(SPEC).detect(cv2.resize(image, None, fx=0.5, fy=0.5,
                                                 interpolation=cv2.INTER_AREA))
    assert view is not None and view.count == 24
    assert main(["calibrate", "board", "--out", str(out), "--dpi", "5"]) == 1


def test_a_live_camera_that_does_not_see_the_board_says_so(recordings, tmp_path, capsys,
                                                            monkeypatch) -> None:
    """A live camera never ends: 150 pictures without the board give a hint while the lens
    views are collected, and end the floor phase with an error saying where to lay it."""
    import clonemotion.tracking.charuco as charuco

    lens = list(charuco.pictures(str(recordings / "left" / "lens")))
    blank = [np.full((480, 640), 90, np.uint8)] * 150
    monkeypatch.setattr(charuco, "pictures", lambda source, *, every=1: iter(blank + lens))
    monkeypatch.setattr("builtins.input", lambda *a: "")
    assert main(["calibrate", "cameras", "--out", str(tmp_path / "c.toml"), "--camera",
                 "left=0", "--views", "10"]) == 1
    captured = capsys.readouterr()
    assert "left: no new view in 150 pictures: the board is not seen" in captured.out
    assert "does not see the board on the floor" in captured.err
