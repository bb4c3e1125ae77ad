"""C3D recordings (clonemotion.tracking.c3d): the five markers from real takes with a marker map,
units and up axis, a round trip through the writer, and clear errors for files it cannot use."""

from __future__ import annotations

import os

import numpy as np
import pytest

from clonemotion.errors import FileWriteError, MarkerFileError
from clonemotion.kinematics.markers import MARKERS
from clonemotion.tracking import MarkerFrame
from clonemotion.tracking.c3d import (
    parse_marker_map,
    read_c3d_points,
    read_marker_c3d,
    to_world,
    write_marker_c3d,
)

TENNIS_MAP = ("head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,left_foot=LANK,"
              "right_foot=RANK")


def corpus_file(corpus, name):
    path = corpus / "c3d" / name
    if not path.is_file():
        pytest.skip(f"{path} is not in this copy of the corpus")
    return path


def frames_of(positions, visible, rate_hz=100.0):
    return [MarkerFrame(k / rate_hz, positions[k], visible[k]) for k in range(len(positions))]


def test_a_marker_map_is_parsed_into_labels_per_marker():
    parsed = parse_marker_map(TENNIS_MAP)
    assert list(parsed) == list(MARKERS)
    assert parsed["head"] == ("LFHD", "RFHD", "LBHD", "RBHD") and parsed["left_foot"] == ("LANK",)
    assert parse_marker_map({**parsed, "head": "C7"})["head"] == ("C7",)
    partial = parse_marker_map({"head": "LFHD+RFHD"})  # as tracker.marker_map may give it
    assert partial["head"] == ("LFHD", "RFHD") and partial["right_foot"] == ("right_foot",)


@pytest.mark.parametrize(("text", "words"), [
    ("", "names no marker"),
    ("head=LFHD,nose=X", "unknown marker 'nose'"),
    ("head LFHD", "is not marker=LABEL"),
    ("head=LFHD+,left_hand=A,right_hand=B,left_foot=C,right_foot=D", "empty label"),
    ("head=A,head=B", "head is given twice"),
])
def test_a_bad_marker_map_says_what_is_wrong(text, words):
    with pytest.raises(MarkerFileError, match=words):
        parse_marker_map(text, "take.c3d")


def test_z_up_becomes_y_up_right_handed():
    point = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(to_world(point, "z"), [[1.0, 3.0, -2.0]])
    np.testing.assert_array_equal(to_world(point, "y"), point)
    x, y, z = np.eye(3)
    mapped = to_world(np.stack([x, y, z]), "z")
    assert np.dot(np.cross(mapped[0], mapped[1]), mapped[2]) == pytest.approx(1.0)


def test_written_frames_read_back_with_gaps_in_place(tmp_path):
    rng = np.random.default_rng(0)
    positions = rng.uniform(-1, 1, (40, 5, 3)) + [0, 1.0, 0]
    positions[:, 0, 1] += 1.0  # head above the feet, Y up
    visible = rng.random((40, 5)) > 0.1
    target = tmp_path / "take.c3d"
    write_marker_c3d(target, frames_of(positions, visible), 100.0)
    back = read_marker_c3d(target)
    assert back.up == "y" and back.rate_hz == 100.0 and back.frame_count == 40
    np.testing.assert_array_equal(back.visible, visible)
    np.testing.assert_allclose(back.positions_m[visible], positions[visible], atol=1e-6)
    assert np.isnan(back.positions_m[~visible]).all()
    np.testing.assert_allclose(back.t_s, np.arange(40) / 100.0)
    labels, points, rate = read_c3d_points(target)
    assert labels == MARKERS and rate == 100.0 and points.shape == (40, 5, 3)
    assert not [p for p in os.listdir(tmp_path) if p != "take.c3d"]  # no temporary left


def test_writing_replaces_an_old_file_whole_and_refuses_what_it_cannot_write(tmp_path):
    target = tmp_path / "take.c3d"
    positions = np.tile([[0, 1.7, 0], [-.3, 1, 0], [.3, 1, 0], [-.1, .1, 0], [.1, .1, 0]],
                        (10, 1, 1)).astype(float)
    write_marker_c3d(target, frames_of(positions, np.ones((10, 5), bool)), 50.0)
    write_marker_c3d(target, frames_of(positions[:3], np.ones((3, 5), bool)), 50.0)
    assert read_marker_c3d(target).frame_count == 3
    with pytest.raises(FileWriteError, match="no frames"):
        write_marker_c3d(target, [], 50.0)
    with pytest.raises(FileWriteError, match="does not exist"):
        write_marker_c3d(tmp_path / "missing" / "x.c3d", frames_of(positions, np.ones((10, 5),
                                                                                      bool)), 50.0)


def test_the_real_tennis_serve_gives_five_markers_y_up(corpus):
    path = corpus_file(corpus, "kinematics_tennis_serve.c3d")
    recording = read_marker_c3d(path, TENNIS_MAP)
    assert recording.up == "z" and recording.rate_hz == 50.0 and recording.frame_count == 1092
    assert recording.visible.all()
    assert recording.labels["head"] == ("Derrick:LFHD", "Derrick:RFHD", "Derrick:LBHD",
                                        "Derrick:RBHD")
    labels, points, _ = read_c3d_points(path)
    head = points[:, [labels.index(f"Derrick:{n}") for n in ("LFHD", "RFHD", "LBHD", "RBHD")]]
    np.testing.assert_allclose(recording.positions_m[:, 0], to_world(head.mean(axis=1), "z"))
    heights = recording.positions_m[..., 1]
    assert (heights[:, 0] > heights[:, 3:].max(axis=1) + 1.0).all()  # head a metre above the feet
    assert 0.0 < np.median(heights[:, 3:]) < 0.15  # ankles just above the floor
    forced = read_marker_c3d(path, TENNIS_MAP, up="z")
    np.testing.assert_array_equal(forced.positions_m, recording.positions_m)


def test_a_millimetre_file_is_read_in_metres(corpus):
    path = corpus_file(corpus, "pyomeca_markers_analogs.c3d")
    labels, points, rate = read_c3d_points(path)
    import ezc3d

    raw = ezc3d.c3d(str(path))["data"]["points"]
    assert rate == 100.0 and len(labels) == 51
    np.testing.assert_allclose(points[:, 0], raw[:3, 0].T / 1000.0)


def test_an_unknown_label_lists_the_labels_the_file_has(corpus):
    path = corpus_file(corpus, "kinematics_tennis_serve.c3d")
    with pytest.raises(MarkerFileError, match=r"has no label 'NOSE'.*Derrick:LFHD") as caught:
        read_marker_c3d(path, TENNIS_MAP.replace("LFIN", "NOSE"))
    assert str(path) in str(caught.value)
    with pytest.raises(MarkerFileError, match=r"has no label 'head' \(say which labels are "
                                              r"the five markers with a marker map"):
        read_marker_c3d(path)  # no map: the file must have the five labels


def test_a_label_two_subjects_share_is_ambiguous(corpus):
    path = corpus_file(corpus, "kinematics_tennis_serve_2players.c3d")
    with pytest.raises(MarkerFileError, match="ambiguous: Derrick:LFHD, Viktor:LFHD"):
        read_marker_c3d(path, TENNIS_MAP)
    viktor = ",".join(f"{name}=" + "+".join(f"Viktor:{label}" for label in labels)
                      for name, labels in parse_marker_map(TENNIS_MAP).items())
    assert read_marker_c3d(path, viktor).labels["left_hand"] == ("Viktor:LFIN",)


def test_a_file_ezc3d_cannot_read_gives_an_error_naming_it(corpus, tmp_path):
    path = corpus_file(corpus, "format-suite/sgi_int.c3d")
    with pytest.raises(MarkerFileError, match="sgi_int.c3d: cannot be read as C3D"):
        read_c3d_points(path)
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(b"not a c3d file at all")
    with pytest.raises(MarkerFileError, match="junk.c3d: cannot be read"):
        read_marker_c3d(junk, TENNIS_MAP)
    with pytest.raises(MarkerFileError, match="missing.c3d: no such file"):
        read_marker_c3d(tmp_path / "missing.c3d")


def test_unknown_units_and_empty_takes_are_refused(tmp_path):
    import ezc3d

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ["head"]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["furlong"]
    c3d["data"]["points"] = np.ones((4, 1, 3))
    odd = tmp_path / "odd.c3d"
    c3d.write(str(odd))
    with pytest.raises(MarkerFileError, match="odd.c3d: POINT:UNITS is 'furlong'"):
        read_c3d_points(odd)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ["head"]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    del c3d["data"]["meta_points"], c3d["data"]["rotations"]
    c3d["data"]["points"] = np.ones((4, 1, 0))
    empty = tmp_path / "empty.c3d"
    c3d.write(str(empty))
    assert ezc3d.c3d(str(empty))["data"]["points"].shape == (4, 1, 0)
    with pytest.raises(MarkerFileError, match="empty.c3d: holds no point frames"):
        read_c3d_points(empty)


def test_an_up_axis_that_cannot_be_detected_asks_for_it(tmp_path):
    flat = np.tile([[0, 0.1, 0], [-.3, 0.1, 0], [.3, 0.1, 0], [-.1, .1, 0], [.1, .1, 0]],
                   (5, 1, 1)).astype(float)  # everyone lying on the floor
    target = tmp_path / "flat.c3d"
    write_marker_c3d(target, frames_of(flat, np.ones((5, 5), bool)), 50.0)
    with pytest.raises(MarkerFileError, match="cannot tell which axis is up"):
        read_marker_c3d(target)
    assert read_marker_c3d(target, up="y").up == "y"
    with pytest.raises(MarkerFileError, match="neither 'y' nor 'z'"):
        read_marker_c3d(target, up="x")


def _damaged(data: bytes, name: bytes, after: int, replacement: bytes) -> bytes:
    """``data`` with the bytes ``after`` bytes past the record name ``name`` replaced."""
    at = data.index(name) + len(name) + after
    return data[:at] + replacement + data[at + len(replacement):]


# Each of these crashed the C3D library (a segmentation fault: the whole game gone) before the
# parameter section was checked; they were found by scripts/fuzz.py. Offsets count from the end
# of the record's name: 2 bytes of offset, then the type and the number of dimensions.
@pytest.mark.parametrize("name, after, replacement, words", [
    (b"UNITS", 3, b"\xd7", "dimensions"),  # 215 dimensions
    (b"DATA_START", 4, b"\xad\xff", "DATA_START is -83"),  # data before the file's start
    (b"DESCRIPTIONS", 3, b"\x00", "type -1 and 0 dimensions"),  # text without dimensions
    (b"RATE", 8, b"\xff", "description"),  # a description longer than its record
    (b"RATE", 0, b"\x00\x80", "points back"),  # an offset to the next record below zero
])
def test_a_damaged_parameter_section_is_refused_not_a_crash(tmp_path, name, after, replacement,
                                                            words):
    positions = np.random.default_rng(0).normal(size=(10, 5, 3))
    target = tmp_path / "take.c3d"
    write_marker_c3d(target, frames_of(positions, np.ones((10, 5), bool)), 50.0)
    target.write_bytes(_damaged(target.read_bytes(), name, after, replacement))
    with pytest.raises(MarkerFileError, match=words) as raised:
        read_c3d_points(target)
    assert str(target) in str(raised.value)
