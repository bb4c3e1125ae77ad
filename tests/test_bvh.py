"""Reading and writing BVH files (clonemotion.motion.bvh) on small files written here."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from clonemotion.errors import BVHError, CloneMotionError, FileWriteError, MotionError
from clonemotion.kinematics import Skeleton, game_skeleton
from clonemotion.motion import Motion, format_bvh, guess_unit, parse_bvh, read_bvh, write_bvh

ARM = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Arm
\t{
\t\tOFFSET 10 0 0
\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 20 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 100 0 0 0 0 0 0 0
50 100 0 90 0 0 0 0 90
"""


def parse(text: str, **options) -> object:
    return parse_bvh(text.encode(), source="test.bvh", **options)


def test_reads_hierarchy_channels_and_end_sites():
    bvh = parse(ARM, unit="cm")
    skeleton = bvh.motion.skeleton
    assert skeleton.names == ("Hips", "Arm", "Arm_end")
    assert list(skeleton.is_end) == [False, False, True]
    assert bvh.channels[1] == ("Xrotation", "Yrotation", "Zrotation")
    assert bvh.motion.fps == 30.0  # 0.0333333 is 1/30 printed to seven decimals
    np.testing.assert_allclose(skeleton.offsets_m[1], [0.1, 0, 0])


def test_fk_follows_the_channels_in_metres():
    positions = parse(ARM, unit="cm").motion.positions_m
    np.testing.assert_allclose(positions[0], [[0, 1, 0], [0.1, 1, 0], [0.1, 1.2, 0]],
                               atol=1e-12)
    # Frame 1: hips at x = 0.5 turned 90° about Z: the arm's +X offset points up (+Y); the
    # arm turned 90° about its Z as well, so its +Y end site points to -X of the hips...
    # which the hips' turn takes to -Y.
    np.testing.assert_allclose(positions[1], [[0.5, 1, 0], [0.5, 1.1, 0], [0.5, 0.9, 0]],
                               atol=1e-12)


def test_translation_channels_on_a_joint_replace_its_offset():
    text = ARM.replace("CHANNELS 3 Xrotation Yrotation Zrotation",
                       "CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation")
    text = text.replace("0 100 0 0 0 0 0 0 0\n", "0 100 0 0 0 0 0 0 0 0 0 0\n")
    text = text.replace("50 100 0 90 0 0 0 0 90\n", "0 100 0 0 0 0 30 0 0 0 0 0\n")
    motion = parse(text, unit="cm").motion
    positions = motion.positions_m
    np.testing.assert_allclose(positions[0, 1], [0, 1, 0])  # replaced by (0, 0, 0)
    np.testing.assert_allclose(positions[1, 1], [0.3, 1, 0])
    np.testing.assert_allclose(positions[1, 2], [0.3, 1.2, 0])


def test_each_joint_keeps_its_own_rotation_order():
    text = ARM.replace("50 100 0 90 0 0 0 0 90", "0 0 0 30 40 50 30 40 50")
    motion = parse(text, unit="cm").motion
    np.testing.assert_allclose(
        Rotation.from_quat(motion.local_quats[1, 0]).as_matrix(),
        Rotation.from_euler("ZXY", [30, 40, 50], degrees=True).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(
        Rotation.from_quat(motion.local_quats[1, 1]).as_matrix(),
        Rotation.from_euler("XYZ", [30, 40, 50], degrees=True).as_matrix(), atol=1e-12)


def test_crlf_tabs_and_names_with_spaces():
    text = ARM.replace("JOINT Arm", "JOINT Left Arm").replace("\n", "\r\n")
    bvh = parse(text, unit="cm")
    assert bvh.motion.skeleton.names == ("Hips", "Left Arm", "Left Arm_end")
    assert bvh.motion.frame_count == 2


@pytest.mark.parametrize("unit, metres", [("cm", 0.01), ("m", 1.0), ("inch", 0.0254),
                                          ("cmu", 0.0254 / 0.45), (0.5, 0.5)])
def test_units_scale_offsets_and_positions(unit, metres):
    motion = parse(ARM, unit=unit).motion
    assert motion.skeleton.offsets_m[1, 0] == pytest.approx(10 * metres)
    assert motion.root_positions_m[1, 0] == pytest.approx(50 * metres)


def test_unit_is_guessed_from_the_body_size():
    span_cm = Skeleton(("a", "b", "c"), np.array([-1, 0, 0]),
                       np.array([[0, 0, 0], [85.0, 0, 0], [-85.0, 0, 0]]))
    assert guess_unit(span_cm) == "cm"
    assert guess_unit(span_cm.scaled(0.01)) == "m"
    assert guess_unit(span_cm.scaled(1 / 5.644)) == "cmu"
    assert guess_unit(span_cm.scaled(10)) == "mm"


def test_bad_unit_names_the_choices():
    with pytest.raises(BVHError, match="cmu"):
        parse(ARM, unit="furlong")
    with pytest.raises(BVHError, match="positive"):
        parse(ARM, unit=-1.0)


def test_drop_first_frame_removes_frame_zero():
    motion = parse(ARM, unit="cm", drop_first_frame=True).motion
    assert motion.frame_count == 1
    assert motion.root_positions_m[0, 0] == pytest.approx(0.5)


@pytest.mark.parametrize("written, fps", [("0.0083333", 120.0), (".0166667", 60.0),
                                           ("0.04", 25.0), ("0.03", 1 / 0.03),
                                           ("0.0333", 1 / 0.0333)])
def test_frame_rate_comes_from_frame_time(written, fps):
    motion = parse(ARM.replace("0.0333333", written), unit="cm").motion
    assert motion.fps == pytest.approx(fps, rel=1e-12)


BROKEN = [
    ("", 1, "empty"),
    ("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0\n", 5, "OFFSET's z"),
    (ARM.replace("OFFSET 10 0 0", "OFFSET 10 zero 0"), 8, "found 'zero'"),
    (ARM.replace("CHANNELS 3 Xrotation", "CHANNELS 3 Wrotation"), 9, "channel name"),
    (ARM.replace("CHANNELS 3", "CHANNELS 9"), 9, "at most 6"),
    (ARM.replace("CHANNELS 3", "CHANNELS three"), 9, "whole number"),
    (ARM.replace("\t\tEnd Site", "\t\tEnd Sight"), 10, "'Site'"),
    (ARM.replace("JOINT Arm", "BONE Arm"), 6, "expected 'JOINT', 'End Site' or '}'"),
    (ARM.replace("MOTION\n", ""), 16, "expected 'MOTION'"),
    (ARM.split("MOTION")[0], 16, "no 'MOTION'"),
    (ARM.replace("Frames: 2", "Frames: two"), 17, "Frames: <count>"),
    (ARM.replace("Frames: 2", "Frames: 0"), 17, "no frames"),
    (ARM.replace("Frame Time: 0.0333333", "Frame Time: -1"), 18, "positive time"),
    (ARM.replace("Frame Time: 0.0333333", "Frame Time: nan"), 18, "positive time"),
    (ARM.replace("0 0 0 0 90\n", "0 0 0 0\n"), 20, "8 numbers"),
    (ARM.replace("Frames: 2", "Frames: 3"), 20, "truncated"),
    (ARM.replace("Frames: 2", "Frames: 1"), 20, "past the 1 frames"),
    (ARM.replace("50 100", "50 1O0"), 20, "'1O0'"),
    (ARM.replace("50 100", "50 nan"), 20, "'nan'"),
    (ARM.replace("ROOT Hips", "ROOT Hips\n{\nOFFSET 0 0 0\n}\nROOT Two"), 6, "second ROOT"),
    (ARM.replace("JOINT Arm", "JOINT Hips"), 6, "used twice"),
    (ARM.replace("Xrotation Yrotation Zrotation", "Xrotation Xrotation Zrotation"), 9,
     "appears twice"),
    (ARM[:ARM.index("\t\tEnd Site")], 10, "truncated"),
]


@pytest.mark.parametrize("text, line, phrase", BROKEN)
def test_malformed_files_name_the_file_line_and_what_was_expected(text, line, phrase):
    with pytest.raises(BVHError) as caught:
        parse(text)
    message = str(caught.value)
    assert message.startswith(f"test.bvh, line {line}: "), message
    assert phrase in message


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(BVHError, match="no such file"):
        read_bvh(tmp_path / "absent.bvh")
    with pytest.raises(BVHError, match="folder"):
        read_bvh(tmp_path)


@settings(max_examples=200, suppress_health_check=[HealthCheck.too_slow])
@given(cut=st.integers(0, len(ARM)))
def test_any_truncation_gives_only_our_error(cut):
    try:
        parse(ARM[:cut])
    except BVHError:
        pass


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow])
@given(position=st.integers(0, len(ARM) - 1), replacement=st.binary(min_size=0, max_size=3))
@example(position=46, replacement=b"\xb2")  # a count "²": a digit to str.isdigit, not to int
def test_mutated_files_give_only_our_error(position, replacement):
    data = ARM.encode()
    mutated = data[:position] + replacement + data[position + 1:]
    try:
        bvh = parse_bvh(mutated, source="mutated.bvh")
    except BVHError:
        return
    assert np.all(np.isfinite(bvh.motion.positions_m))


def random_skeleton(draw) -> Skeleton:
    count = draw(st.integers(1, 7))
    parents = [-1] + [draw(st.integers(0, j - 1)) for j in range(1, count)]
    offsets = draw(st.lists(st.tuples(*[st.floats(-50, 50)] * 3), min_size=count,
                            max_size=count))
    offsets[0] = (0.0, 0.0, 0.0)
    names = tuple(f"joint{j}" for j in range(count))
    return Skeleton(names, np.array(parents), np.array(offsets) * 0.01)


@st.composite
def motions(draw) -> Motion:
    skeleton = random_skeleton(draw)
    frames = draw(st.integers(1, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    quats = Rotation.random(frames * skeleton.joint_count, random_state=seed).as_quat()
    offsets = None
    if draw(st.booleans()):
        offsets = skeleton.offsets_m + rng.normal(0, 0.1, (frames, skeleton.joint_count, 3))
    return Motion(skeleton, draw(st.sampled_from([24.0, 30.0, 60.0, 120.0])),
                  rng.normal(0, 1, (frames, 3)),
                  quats.reshape(frames, skeleton.joint_count, 4), offsets)


@settings(max_examples=60, deadline=None)
@given(motion=motions(), order=st.sampled_from(["ZXY", "ZYX", "XYZ", "YXZ"]),
       unit=st.sampled_from(["cm", "m", "mm"]))
def test_write_then_read_gives_the_same_motion(motion, order, unit):
    text = format_bvh(motion, unit=unit, rotation_order=order)
    again = parse_bvh(text.encode(), unit=unit).motion
    # A file lists joints depth first; a skeleton need only list parents before children.
    order_in_file = [again.skeleton.index(name) for name in motion.skeleton.names]
    assert sorted(again.skeleton.names) == sorted(motion.skeleton.names)
    assert again.fps == pytest.approx(motion.fps, rel=1e-9)
    np.testing.assert_allclose(again.positions_m[:, order_in_file], motion.positions_m,
                               atol=1e-6)
    dots = np.abs(np.einsum("fji,fji->fj", again.local_quats[:, order_in_file],
                            motion.local_quats))
    assert np.all(dots > 1 - 1e-9)


def test_writing_keeps_the_layout_that_was_read():
    bvh = parse(ARM, unit="cm")
    text = format_bvh(bvh.motion, unit="cm", channels=bvh.channels)
    again = parse_bvh(text.encode(), unit="cm")
    assert again.channels == bvh.channels
    np.testing.assert_allclose(again.motion.positions_m, bvh.motion.positions_m, atol=1e-9)


def test_game_skeleton_round_trips_with_its_joint_names(tmp_path):
    skeleton = game_skeleton()
    motion = Motion(skeleton, 60.0, np.array([[0, 0.9, 0.0]]),
                    np.tile([0, 0, 0, 1.0], (1, skeleton.joint_count, 1)))
    write_bvh(tmp_path / "game.bvh", motion)
    again = read_bvh(tmp_path / "game.bvh", unit="cm").motion
    assert again.skeleton.same_as(skeleton, atol_m=1e-9)


def test_a_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "dance.bvh"
    target.write_text(ARM)
    motion = parse(ARM, unit="cm").motion

    def power_cut(*_args):
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", power_cut)
    with pytest.raises(FileWriteError, match="unchanged"):
        write_bvh(target, motion)
    assert target.read_text() == ARM
    assert [p.name for p in tmp_path.iterdir()] == ["dance.bvh"]  # no temporary left behind


def test_end_points_cannot_have_children():
    skeleton = Skeleton(("a", "b", "c"), np.array([-1, 0, 1]), np.zeros((3, 3)),
                        np.array([False, True, False]))
    motion = Motion(skeleton, 30.0, np.zeros((1, 3)), np.tile([0, 0, 0, 1.0], (1, 3, 1)))
    with pytest.raises(MotionError):
        format_bvh(motion)


def test_errors_are_the_projects_own():
    assert issubclass(BVHError, CloneMotionError)
