"""The camera calibration file: what is written reads back exactly, and any corrupt, cut short
or hand-mangled file is a CalibrationError naming the file and the fault (never a KeyError,
ValueError or IndexError)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clonemotion.errors import CalibrationError, FileWriteError
from clonemotion.tracking.camera_calibration import (
    camera_calibration_text,
    parse_camera_calibration,
    read_camera_calibration,
    read_camera_calibration_file,
    write_camera_calibration,
)
from tests.camera_scenes import BOARD, DATE
from tests.camera_scenes import calibrated_cameras as cameras


def test_written_file_reads_back_every_number_exactly(tmp_path) -> None:
    path = tmp_path / "cameras.toml"
    write_camera_calibration(path, cameras(), BOARD, DATE)
    models = read_camera_calibration(path)
    assert [m.name for m in models] == ["left", "right"]
    for model, original in zip(models, cameras()):
        assert model.image_size == (640, 480)
        for field in ("matrix", "distortion", "translation_m"):
            assert np.array_equal(getattr(model, field), getattr(original.model, field))
        assert np.allclose(model.rotation, original.model.rotation, atol=1e-15)
    whole = read_camera_calibration_file(path)
    assert whole.date == DATE and whole.board == BOARD
    assert [c.source for c in whole.cameras] == [0, "/dev/video2"]
    assert [c.views for c in whole.cameras] == [18, 19]
    assert whole.cameras[1].reprojection_px == pytest.approx(0.13)


def test_a_missing_folder_is_a_write_error_naming_the_file(tmp_path) -> None:
    with pytest.raises(FileWriteError, match="does not exist"):
        write_camera_calibration(tmp_path / "nowhere" / "cameras.toml", cameras(), BOARD)


def test_a_missing_file_says_how_to_make_one(tmp_path) -> None:
    with pytest.raises(CalibrationError, match="calibrate cameras"):
        read_camera_calibration(tmp_path / "cameras.toml")


def text_with(change) -> str:
    document = tomllib.loads(camera_calibration_text(cameras(), BOARD, DATE))
    change(document)
    import tomlkit

    return tomlkit.dumps(document)


@pytest.mark.parametrize("change, fault", [
    (lambda d: d["camera"][0].pop("matrix"), "missing matrix"),
    (lambda d: d["camera"][1].update(focal=3), "unknown focal"),
    (lambda d: d["camera"][0].update(matrix=[[1, 0, 0], [0, 1, 0]]), "matrix must be 3 x 3"),
    (lambda d: d["camera"][0].update(matrix=[[-600, 0, 320], [0, 600, 240], [0, 0, 1]]),
     "positive focal"),
    (lambda d: d["camera"][0].update(distortion=[0.1, 0.2, 0.3]), "distortion must have"),
    (lambda d: d["camera"][0].update(rotation=[[1, 0, 0], [0, 1, 0], [0, 0, 2]]),
     "not a rotation"),
    (lambda d: d["camera"][0].update(rotation=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
     "not a rotation"),
    (lambda d: d["camera"][0].update(translation_m=[1, "two", 3]), "must be a number"),
    (lambda d: d["camera"][0].update(image_size=[640, 0]), "must be positive"),
    (lambda d: d["camera"][0].update(image_size=[640.5, 480]), "whole numbers"),
    (lambda d: d["camera"][1].update(name="left"), "given twice"),
    (lambda d: d["camera"][1].update(name=" "), "non-empty"),
    (lambda d: d["camera"][0].update(source=True), "source must be"),
    (lambda d: d["camera"][0].update(date="yesterday"), "ISO 8601"),
    (lambda d: d["camera"][0].update(views=-1), "views must be"),
    (lambda d: d["camera"][0].update(reprojection_px=-0.1), "cannot be negative"),
    (lambda d: d.update(version=2), "version 2"),
    (lambda d: d.update(camera=[]), "no \\[\\[camera\\]\\]"),
    (lambda d: d["board"].update(dictionary="DICT_6X6_250"), "only DICT_4X4_50"),
    (lambda d: d["board"].update(marker_m=0.2), "smaller than its squares"),
    (lambda d: d.pop("board"), "missing board"),
])
def test_each_fault_is_named_with_the_file_and_the_camera(change, fault) -> None:
    with pytest.raises(CalibrationError, match=fault) as raised:
        parse_camera_calibration(text_with(change), "/cab/cameras.toml")
    assert str(raised.value).startswith("/cab/cameras.toml: ")
    assert "calibrate cameras" in str(raised.value)


def test_a_fault_in_a_camera_names_that_camera() -> None:
    with pytest.raises(CalibrationError, match="camera 'right' distortion"):
        parse_camera_calibration(text_with(
            lambda d: d["camera"][1].update(distortion=[0.1, "x"])), "c.toml")


def test_a_slightly_rounded_rotation_is_made_orthonormal_again() -> None:
    def rounded(document):
        document["camera"][0]["rotation"] = [[round(v, 5) for v in row]
                                             for row in document["camera"][0]["rotation"]]
    model = parse_camera_calibration(text_with(rounded), "c.toml").models[0]
    assert np.allclose(model.rotation @ model.rotation.T, np.eye(3), atol=1e-12)
    assert np.allclose(model.rotation, cameras()[0].model.rotation, atol=1e-4)


def test_a_file_of_other_bytes_is_a_calibration_error(tmp_path) -> None:
    path = tmp_path / "cameras.toml"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CalibrationError, match=str(path)):
        read_camera_calibration(path)


GOOD = camera_calibration_text(cameras(), BOARD, DATE)


@given(st.integers(0, len(GOOD)))
def test_a_file_cut_short_anywhere_reads_or_is_a_calibration_error(cut) -> None:
    try:
        models = parse_camera_calibration(GOOD[:cut], "cut.toml")
    except CalibrationError as error:
        assert str(error).startswith("cut.toml: ")
    else:
        assert [m.name for m in models.models] == ["left", "right"][:len(models.models)]


@given(st.data())
def test_a_file_with_any_line_mangled_reads_or_is_a_calibration_error(data) -> None:
    lines = GOOD.splitlines()
    at = data.draw(st.integers(0, len(lines) - 1))
    action = data.draw(st.sampled_from(["drop", "replace", "duplicate", "edit"]))
    if action == "drop":
        del lines[at]
    elif action == "duplicate":
        lines.insert(at, lines[at])
    elif action == "replace":
        key = lines[at].partition("=")[0]
        value = data.draw(st.sampled_from(['"x"', "-1", "0", "1e400", "nan", "true", "[]",
                                           "[1, 2]", "[[1, 2, 3], [4, 5, 6]]", "{}",
                                           "1979-05-27T07:32:00Z", '""']))
        lines[at] = f"{key}= {value}"
    else:
        position = data.draw(st.integers(0, max(0, len(lines[at]) - 1)))
        character = data.draw(st.characters(codec="ascii"))
        lines[at] = lines[at][:position] + character + lines[at][position + 1:]
    try:
        parse_camera_calibration("\n".join(lines), "mangled.toml")
    except CalibrationError as error:
        assert str(error).startswith("mangled.toml: ")
